"""Train a Stable-Baselines3 baseline on an exactmap env.

Usage::

    python scripts/train.py [--env ID] [--algo ppo|dqn|maskable-ppo] [--steps N]
                            [--hyperparams YAML] [--n-envs N] [--seed S] [--out DIR] [--resume]
                            [--checkpoint-every N] [--eval-every N] [--eval-episodes N]
                            [--map FILE | --map-dir DIR] [--pixel-m M] [--env-kwargs JSON] [--crop-kwargs JSON]
                            [--tensorboard DIR] [--vec native|dummy] [--torch-threads N]
                            [--backend local|ray] [--env-workers A] [--envs-per-worker B] [--ray-address ADDR]
                            [--teacher-episodes N] [--teacher-workers W] [--teacher-epochs E]
                            [--teacher-noise {sampled,none}] [--teacher {rollout,lookahead}]

Every default is :class:`agents.rl.config.TrainConfig`'s (``--help`` shows them).

Writes the run folder described in :mod:`agents.rl.training` (config, checkpoints, evaluations,
learning curve, final model) and a plot of the learning curve. ``--resume`` continues an
interrupted run from its newest complete checkpoint (and says which; a damaged one is reported and
set aside); a total at or below what is trained is refused. Ctrl-C or SIGTERM saves a checkpoint,
prints the command that resumes and exits with 130 / 143 (:mod:`agents.common.interrupt`). The model
loads with ``agents.SB3Agent.load(out, env)`` and evaluates with
``scripts/evaluate.py --agents ppo --ppo-model OUT``. ``--map`` / ``--map-dir`` train on your own
maps (docs: maps.md). ``--backend ray --env-workers A --envs-per-worker B`` steps the
A x B envs in A Ray actors (:class:`agents.rl.ray_vec_env.RayVecEnv`), on this machine or a cluster
(``--ray-address auto``); the rollouts are those of the local batch.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

from agents.cli.arguments import (
    ArgumentParser,
    HelpFormatter,
    add_map_arguments,
    json_object,
    map_settings,
    nonnegative_int,
    output_folder,
    positive_int,
    say,
)
from agents.common.interrupt import interruptible
from agents.rl.config import ALGORITHM_NAMES, NOISE_KINDS, TEACHER_KINDS, VEC_KINDS, TrainConfig

__all__ = ["build_parser", "config_from_args", "main", "ray_layout", "run"]

#: The ways ``--vec`` batches the envs of ``--backend local`` (``ray`` is ``--backend ray``'s).
LOCAL_VEC_KINDS = tuple(kind for kind in VEC_KINDS if kind != "ray")


def ray_layout(parser: ArgumentParser, args: Any, n_envs: int | None) -> tuple[int, int]:
    """``(env workers, n_envs)`` of ``--backend ray``: A actors of B envs each, A * B envs in all."""
    if args.vec != "native":
        parser.error("--vec applies to --backend local; --backend ray steps native batches in its actors")
    workers = args.env_workers or os.cpu_count() or 1
    if args.envs_per_worker is not None:
        if n_envs is not None and n_envs != workers * args.envs_per_worker:
            parser.error(f"--n-envs {n_envs} is not --env-workers {workers} x --envs-per-worker {args.envs_per_worker}")
        return workers, workers * args.envs_per_worker
    n_envs = n_envs or TrainConfig.default("n_envs")
    if n_envs % workers:
        parser.error(f"--n-envs {n_envs} does not split over --env-workers {workers}: give --envs-per-worker")
    return workers, n_envs


def build_parser() -> ArgumentParser:
    """The parser of ``scripts/train.py``; its defaults are :class:`TrainConfig`'s."""
    default = TrainConfig.default
    parser = ArgumentParser(description=(__doc__ or "").split("\n\n")[0], formatter_class=HelpFormatter)
    parser.add_argument("--env", default=default("env_id"), help="a registered env id")
    parser.add_argument(
        "--algo",
        default=default("algo"),
        choices=sorted(ALGORITHM_NAMES),
        help="the SB3 algorithm (maskable-ppo: sb3-contrib's, for the view-level ids such as exactmap/ExploreViews-v0)",
    )
    parser.add_argument(
        "--hyperparams",
        type=Path,
        default=None,
        metavar="YAML",
        help="hyperparameters in the RL Zoo's format, the entry of --env (e.g. agents/hyperparams/maskable-ppo.yml); "
        "they override the built-in defaults",
    )
    parser.add_argument(
        "--steps",
        type=nonnegative_int,
        default=None,
        help=f"total env steps, over all envs (None: the --hyperparams entry's n_timesteps, else "
        f"{default('total_steps')}; 0 with --teacher-episodes: the fit to the teacher alone)",
    )
    parser.add_argument(
        "--n-envs",
        type=positive_int,
        default=None,
        help=f"envs stepped together (None: the entry's n_envs, else {default('n_envs')})",
    )
    parser.add_argument(
        "--seed", type=int, default=default("seed"), help="seeds the model and the envs (env i: SEED + i)"
    )
    parser.add_argument("--out", type=output_folder, default=default("out"), help="the run folder")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out from its newest complete checkpoint (or start it, if it has none yet)",
    )
    parser.add_argument(
        "--checkpoint-every",
        type=positive_int,
        default=default("checkpoint_every"),
        help="env steps between checkpoints",
    )
    parser.add_argument(
        "--eval-every", type=positive_int, default=default("eval_every"), help="env steps between evaluations"
    )
    parser.add_argument(
        "--eval-episodes", type=positive_int, default=default("eval_episodes"), help="episodes per evaluation"
    )
    parser.add_argument("--env-kwargs", type=json_object, default=None, help="JSON settings for gymnasium.make")
    parser.add_argument(
        "--crop-kwargs",
        type=json_object,
        default=default("crop_kwargs"),
        help="ppo and dqn: JSON settings of the crop the model sees, over the default "
        "(agents.rl.crop.CROP_KWARGS), e.g. '{\"overview\": 4}' adds coarse layers of 4 x 4 cells a "
        "pixel (envs.EgocentricCrop)",
    )
    parser.add_argument(
        "--tensorboard",
        type=output_folder,
        default=default("tensorboard_log"),
        help="TensorBoard log folder (pip install tensorboard)",
    )
    parser.add_argument(
        "--robots",
        type=positive_int,
        default=default("robots"),
        metavar="K",
        help="--n-envs teams of K robots on one shared map each (--env's settings), every robot an env of one "
        "shared ppo policy on its own crop (docs: teams.md)",
    )
    parser.add_argument(
        "--vec",
        default=default("vec"),
        choices=list(LOCAL_VEC_KINDS),
        help="native: the batched env (one numba call per step); dummy: SB3's DummyVecEnv of single envs; "
        "subproc (maskable-ppo on a view id): SB3's SubprocVecEnv, a process per view env",
    )
    parser.add_argument(
        "--torch-threads",
        type=positive_int,
        default=default("torch_threads"),
        help="torch threads in both phases (default: while the envs step, the CPUs numba's pool workers "
        "leave free with --vec native, at least 1, all CPUs with --vec dummy, 1 with --backend ray; all CPUs "
        "while the model trains on the rollout, when the envs wait)",
    )
    parser.add_argument("--no-progress", action="store_true", help="plain progress lines instead of a bar")
    teacher = parser.add_argument_group("the teacher (maskable-ppo on a view id; docs: view-agent.md)")
    teacher.add_argument(
        "--teacher-episodes",
        type=nonnegative_int,
        default=default("teacher_episodes"),
        help="before PPO, fit the policy to the rollout teacher on this many episodes (needs --env-kwargs "
        '\'{"reward": "auc"}\'; 0: PPO from scratch)',
    )
    teacher.add_argument(
        "--teacher-workers",
        type=positive_int,
        default=default("teacher_workers"),
        help="local processes that collect the teacher's episodes",
    )
    teacher.add_argument(
        "--teacher-epochs",
        type=positive_int,
        default=default("teacher_epochs"),
        help="passes of the fit over the teacher's decisions (the one best on the held-out episodes is kept)",
    )
    teacher.add_argument(
        "--teacher-noise",
        choices=list(NOISE_KINDS),
        default=default("teacher_noise"),
        help="the teacher's rollouts' readings: sampled from the sensor (the teacher's rollouts per slot, "
        "agents.rl.views_teacher.TEACHER_DEFAULTS) or none, the true ranges (1 rollout per slot); the episodes "
        "themselves stay noisy",
    )
    teacher.add_argument(
        "--teacher",
        choices=list(TEACHER_KINDS),
        default=default("teacher"),
        help="who the policy imitates: rollout (one step of policy improvement over the greedy slot, by "
        "rollouts) or lookahead (the lookahead planner's beam search over the env's slots, every decision)",
    )
    cluster = parser.add_argument_group("env workers on Ray (docs: parallel.md)")
    cluster.add_argument(
        "--backend",
        default="local",
        choices=["local", "ray"],
        help="local: the envs in this process (--vec); ray: in Ray actors (pip install -e '.[ray]')",
    )
    cluster.add_argument(
        "--env-workers", type=positive_int, default=None, help="with --backend ray: Ray actors (default: the CPUs)"
    )
    cluster.add_argument(
        "--envs-per-worker",
        type=positive_int,
        default=None,
        help="with --backend ray: envs in each actor's batch (default: --n-envs / --env-workers)",
    )
    cluster.add_argument(
        "--ray-address",
        default=default("ray_address"),
        help="with --backend ray: 'auto' or ray://HOST:PORT joins a cluster (default: a local Ray instance)",
    )
    add_map_arguments(parser)
    return parser


def config_from_args(parser: ArgumentParser, args: argparse.Namespace, command: str | None) -> TrainConfig:
    """The :class:`TrainConfig` of parsed arguments (a refusal ends the script through ``parser.error``)."""
    try:
        env_kwargs = map_settings(args, args.env, args.env_kwargs)
    except ValueError as err:
        parser.error(str(err))
    hyperparams, steps, n_envs = None, args.steps, args.n_envs
    if args.hyperparams is not None:
        # Deferred for start-up time: the algorithms' classes load torch and SB3.
        from agents.rl.sb3 import ALGORITHMS, POLICIES
        from agents.rl.zoo import load_zoo_hyperparams

        try:
            entry = load_zoo_hyperparams(args.hyperparams, args.env, ALGORITHMS[args.algo], POLICIES[args.algo])
        except (ValueError, FileNotFoundError) as err:
            parser.error(f"--hyperparams: {err}")
        hyperparams, steps, n_envs = (
            entry.hyperparams,
            entry.n_timesteps if steps is None else steps,
            n_envs or entry.n_envs,
        )
    vec, workers = args.vec, None
    if args.backend == "ray":
        vec, workers, n_envs = "ray", *ray_layout(parser, args, n_envs)
    elif (args.env_workers, args.envs_per_worker, args.ray_address) != (None, None, None):
        parser.error("--env-workers, --envs-per-worker and --ray-address need --backend ray")
    settings: dict[str, Any] = {"total_steps": steps, "n_envs": n_envs}
    try:
        return TrainConfig(
            out=args.out,
            env_id=args.env,
            algo=args.algo,
            seed=args.seed,
            env_kwargs=env_kwargs,
            hyperparams=hyperparams,
            checkpoint_every=args.checkpoint_every,
            eval_every=args.eval_every,
            eval_episodes=args.eval_episodes,
            resume=args.resume,
            tensorboard_log=None if args.tensorboard is None else str(args.tensorboard),
            command=command,
            vec=vec,
            torch_threads=args.torch_threads,
            env_workers=workers,
            ray_address=args.ray_address,
            teacher_episodes=args.teacher_episodes,
            teacher_workers=args.teacher_workers,
            teacher_epochs=args.teacher_epochs,
            teacher_noise=args.teacher_noise,
            teacher=args.teacher,
            crop_kwargs=args.crop_kwargs,
            robots=args.robots,
            **{k: v for k, v in settings.items() if v is not None},  # None: the config's default
        )
    except (ValueError, TypeError) as err:
        parser.error(str(err))


def run(
    config: TrainConfig,
    progress: bool = True,
    log: Callable[[str], None] | None = say,
    on_refusal: Callable[[str], NoReturn] | None = None,
) -> int:
    """Train ``config``, plot its learning curve (and the fit to the teacher), print where they are.

    :param on_refusal: called with the message of settings the training refuses (``ValueError``,
        ``TypeError``, ``FileExistsError``, ``FileNotFoundError``, a Gymnasium error); None: they are raised.
    """
    # Deferred for start-up time: training loads torch, SB3 and the envs' kernels, the plots matplotlib.
    import gymnasium as gym

    from agents.evaluation.report import plot_learning_curve, plot_teacher_fit
    from agents.rl.training import train

    try:
        model = train(config, progress=progress, log=log)
    except (ValueError, TypeError, FileExistsError, FileNotFoundError, gym.error.Error) as err:
        if on_refusal is None:
            raise
        on_refusal(str(err))
    plot, fit = plot_learning_curve(config.out), plot_teacher_fit(config.out)
    print(f"model: {model}")
    if plot is not None:
        print(f"learning curve: {plot}")
    if fit is not None:
        print(f"fit to the teacher: {fit}")
    return 0


@interruptible("train.py", "from the newest complete checkpoint", add=("--resume",))
def main(argv: list[str] | None = None) -> int:
    """``scripts/train.py``: parse ``argv`` into a :class:`TrainConfig` and :func:`run` it."""
    parser = build_parser()
    args = parser.parse_args(argv)
    command = "python scripts/train.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    config = config_from_args(parser, args, command)
    return run(config, progress=not args.no_progress, on_refusal=parser.error)


if __name__ == "__main__":
    raise SystemExit(main())
