"""The settings of a training run (:class:`TrainConfig`, what :func:`agents.rl.training.train` takes) and
the names its checks allow: the algorithms, the ways to batch the envs, the teacher's noise kinds.

Light on purpose: ``scripts/train.py``'s parser reads its defaults and choices from here, so this
module loads no torch, SB3, numba or envs. A run folder's ``config.json`` holds the config under
``"config"`` (:meth:`TrainConfig.to_dict`), and :meth:`TrainConfig.from_run` reads it back.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.common.configs import RunConfig, as_path, check_choice, check_count, check_optional_mapping, check_positive

__all__ = ["ALGORITHM_NAMES", "NOISE_KINDS", "TEACHER_KINDS", "VEC_KINDS", "TrainConfig", "check_noise"]

#: The algorithms a run folder may name (:data:`agents.rl.sb3.ALGORITHMS` maps them to SB3's classes).
#: ``maskable-ppo`` (sb3-contrib) trains the view-level env (:mod:`envs.views`).
ALGORITHM_NAMES: tuple[str, ...] = ("ppo", "dqn", "maskable-ppo")

#: How :func:`agents.rl.sb3.make_training_vec_env` batches the envs.
#: ``"subproc"`` is SB3's ``SubprocVecEnv``, one process per env.
VEC_KINDS: tuple[str, ...] = ("native", "dummy", "ray", "subproc")

#: What the teacher's rollouts read (:func:`agents.rl.views_teacher.rollout_values`).
NOISE_KINDS: tuple[str, ...] = ("sampled", "none")

#: The view agent's teachers (:mod:`agents.rl.views_teacher`): ``"rollout"``, one step of policy
#: improvement over the greedy choice by rollouts; ``"lookahead"``, the lookahead planner's beam
#: search over the env's own slots (:class:`agents.planning.lookahead.SequenceSearch`).
TEACHER_KINDS: tuple[str, ...] = ("rollout", "lookahead")


def check_noise(noise: Any, rollouts: int = 1, name: str = "noise") -> str:
    """``noise`` if it is one of :data:`NOISE_KINDS` and fits ``rollouts``, else a ValueError naming ``name``."""
    if noise not in NOISE_KINDS:
        raise ValueError(f"{name} must be one of {list(NOISE_KINDS)}, got {noise!r}")
    if noise == "none" and rollouts != 1:
        raise ValueError(f"noise 'none' makes every rollout the same: rollouts must be 1, got {rollouts}")
    return str(noise)


@dataclass(frozen=True)
class TrainConfig(RunConfig):
    """A training run: what :func:`agents.rl.training.train` trains, where, and how.

    Every default is defined here once (``scripts/train.py`` shows these). Misspelt keys of
    :meth:`from_dict` are refused with the closest field; bad values are refused at construction,
    naming the field and what it allows.

    :param out: the run folder (created).
    :param env_id: a registered env id.
    :param algo: one of :data:`ALGORITHM_NAMES`: ``"ppo"`` or ``"dqn"`` on the crop, or
        ``"maskable-ppo"`` on a view-level id (``exactmap/ExploreViews-v0``; always on SB3's ``DummyVecEnv``).
    :param total_steps: env steps over all envs, including the steps of a resumed run (0 with
        ``teacher_episodes``: the fit to the teacher alone).
    :param n_envs: envs trained on at once.
    :param seed: seeds the model and the envs (env ``i`` with ``seed + i``; the evaluation env with
        ``seed + 10_000``).
    :param env_kwargs: settings for ``gymnasium.make`` (None: the id's own).
    :param hyperparams: hyperparameters over :data:`agents.rl.sb3.DEFAULT_HYPERPARAMS` of ``algo``.
    :param checkpoint_every: env steps between checkpoints.
    :param eval_every: env steps between evaluations (``eval_episodes`` episodes each).
    :param eval_episodes: episodes per evaluation.
    :param resume: continue from the newest checkpoint of ``out``; its ``config.json`` must agree
        with these settings, and ``total_steps`` must exceed the steps it has trained.
    :param tensorboard_log: a folder for TensorBoard logs (needs ``pip install tensorboard``).
    :param command: the command line, stored in ``config.json``.
    :param vec: one of :data:`VEC_KINDS`: ``"native"`` (the batched env), ``"dummy"`` (SB3's
        ``DummyVecEnv`` of single envs), ``"ray"`` (the batch split over Ray actors) or ``"subproc"``
        (SB3's ``SubprocVecEnv``, a process per env, one thread each); a view-level
        algorithm runs ``"dummy"`` (whatever is given, but ``"subproc"``) or ``"subproc"`` (SB3's
        ``SubprocVecEnv``: each view env in its own process, the view-steps in parallel).
    :param torch_threads: torch's thread count in both phases; None: the defaults of
        :func:`agents.rl.training.default_torch_threads` and :func:`~agents.rl.training.update_torch_threads`.
    :param env_workers: ``vec="ray"``: Ray actors, each with ``n_envs / env_workers`` envs.
    :param ray_address: ``vec="ray"``: None starts a local Ray instance; ``"auto"`` /
        ``"ray://host:port"`` joins a cluster.
    :param teacher_episodes: ``maskable-ppo`` (the rollout teacher with ``reward="auc"``): fit the policy to the
        teacher on this many episodes before PPO (0: PPO from scratch).
    :param teacher_workers: local processes that collect the teacher's episodes.
    :param teacher_epochs: passes of the fit over the teacher's decisions.
    :param teacher_noise: one of :data:`NOISE_KINDS`: the teacher's rollouts' readings.
    :param teacher: one of :data:`TEACHER_KINDS`: who the policy imitates.
    :param crop_kwargs: ``ppo``/``dqn``: settings of the crop over :data:`agents.rl.crop.CROP_KWARGS`.
    :param robots: None: one robot per env. A number ``k``: ``n_envs`` teams of ``k`` robots on one
        shared map each (``env_id``'s settings), every robot an env of one shared ``ppo`` policy
        on its own crop (:class:`agents.rl.team_vec_env.TeamVecEnv`).
    """

    out: Path = Path("runs/ppo")
    env_id: str = "exactmap/Explore-v0"
    algo: str = "ppo"
    total_steps: int = 300_000
    n_envs: int = 8
    seed: int = 0
    env_kwargs: dict[str, Any] | None = None
    hyperparams: dict[str, Any] | None = None
    checkpoint_every: int = 50_000
    eval_every: int = 20_000
    eval_episodes: int = 8
    resume: bool = False
    tensorboard_log: str | None = None
    command: str | None = None
    vec: str = "native"
    torch_threads: int | None = None
    env_workers: int | None = None
    ray_address: str | None = None
    teacher_episodes: int = 0
    teacher_workers: int = 1
    teacher_epochs: int = 100
    teacher_noise: str = "sampled"
    teacher: str = "rollout"
    crop_kwargs: dict[str, Any] | None = None
    robots: int | None = None

    WHAT = "train setting(s)"

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: the normalised values are set once, here
        set_(self, "out", as_path(self.out, "out"))
        if not isinstance(self.env_id, str) or not self.env_id:
            raise ValueError(f"env_id must be a registered env id (a non-empty str), got {self.env_id!r}")
        check_choice(self.algo, "algo", sorted(ALGORITHM_NAMES))
        check_choice(self.vec, "vec", VEC_KINDS)

        for name in ("env_kwargs", "hyperparams", "crop_kwargs"):
            check_optional_mapping(getattr(self, name), name)
            if getattr(self, name) is not None:
                set_(self, name, dict(getattr(self, name)))  # a copy: the caller's dict may change later
        least = 0 if self.teacher_episodes else 1
        if not isinstance(self.total_steps, int) or isinstance(self.total_steps, bool) or self.total_steps < least:
            raise ValueError(
                "total_steps must be a positive integer (0 with teacher_episodes: the fit alone), "
                f"got {self.total_steps!r}"
            )
        for name in ("checkpoint_every", "eval_every", "eval_episodes", "n_envs"):
            check_positive(getattr(self, name), name)
        check_positive(self.torch_threads, "torch_threads", optional=True)
        check_positive(self.robots, "robots", optional=True)
        if self.robots is not None and (
            self.algo != "ppo" or self.teacher_episodes or self.vec not in ("native", "dummy")
        ):
            raise ValueError(
                f"robots trains a shared ppo policy of the team's robots on their crops: algo 'ppo', no teacher, "
                f"vec native (the team adapter); got algo {self.algo!r}, teacher_episodes {self.teacher_episodes}, "
                f"vec {self.vec!r}"
            )
        # env_workers is checked with n_envs where vec="ray" uses it (agents.rl.sb3.ray_env_workers).
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")
        if not isinstance(self.resume, bool):
            raise ValueError(f"resume must be True or False, got {self.resume!r}")
        for name in ("tensorboard_log", "command", "ray_address"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, str):
                if name == "tensorboard_log" and isinstance(value, Path):
                    set_(self, name, str(value))
                else:
                    raise TypeError(f"{name} must be a str or None, got {type(value).__name__}")
        check_count(self.teacher_episodes, "teacher_episodes", 0)
        check_count(self.teacher_workers, "teacher_workers", 1)
        check_count(self.teacher_epochs, "teacher_epochs", 1)
        check_noise(self.teacher_noise, name="teacher_noise")
        check_choice(self.teacher, "teacher", TEACHER_KINDS)

    @classmethod
    def from_run(cls, run_dir: str | Path) -> TrainConfig:
        """The config a run folder was trained with (its ``config.json``'s ``"config"``), ``out`` set to the folder.

        :raises FileNotFoundError: without ``config.json``.
        :raises ValueError: for a ``config.json`` without a config record (a run of a release before it).
        """
        return cls._from_record(run_dir, "config.json", "train()")
