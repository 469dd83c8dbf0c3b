"""Train an SB3 baseline into a run folder that can be resumed, evaluated and loaded by :class:`agents.SB3Agent`.

A run folder holds:

- ``config.json``: env id and settings, algorithm, hyperparameters, crop, seed, total steps, and
  under ``"config"`` the :class:`~agents.rl.config.TrainConfig` of the session (read back by
  :meth:`~agents.rl.config.TrainConfig.from_run`);
- ``checkpoints/model_<steps>_steps.zip``: periodic checkpoints and one at the end of every session,
  even one shorter than a rollout or stopped by Ctrl-C or SIGTERM (``resume=True`` continues from
  the newest complete one; DQN's replay buffer is saved beside it, before the model). A PPO
  checkpoint can fall inside a rollout: a run resumed from it has counted, but not trained on, that
  partial rollout (at most ``n_steps * n_envs`` steps);
- ``eval/evaluations.npz`` and ``best_model.zip``: SB3's evaluation callback on a separately seeded env;
- ``learning_curve.csv``: every evaluation (timesteps, mean and std of the episode return);
- ``model.zip``: the final model (and, for DQN, ``replay_buffer.pkl``);
- ``teacher/`` (a view-level run with ``teacher_episodes``): the rollout teacher's episodes
  (``episode_<seed>.npz``, :mod:`agents.rl.views_teacher`), ``fit.csv`` (every epoch of the fit to
  them), ``fit.json`` (the epoch kept) and the fitted policy as ``checkpoints/model_0_steps.zip``.

Checkpoints and run files are written atomically (:mod:`ism.files`), and SIGINT and SIGTERM are
held while SB3's callbacks save (:func:`agents.common.interrupt.deferred`), so an interrupted session
leaves complete files. A checkpoint cut short all the same (a power loss, a full disk) is found on
resume: it is reported, renamed ``<name>.damaged``, and the one before it is used; a damaged
``eval/evaluations.npz`` is set aside likewise (the learning curve restarts with the session).
"""

from __future__ import annotations

import json
import os
import pickle
import re
import sys
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch
from sb3_contrib.common.maskable.callbacks import MaskableEvalCallback
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from tqdm import tqdm

from agents.common.configs import check_count
from agents.common.files import write_atomic, write_csv_atomic, write_text_atomic
from agents.common.interrupt import deferred, interruption_point
from agents.common.records import comparable, describe_settings
from agents.rl.config import TrainConfig, check_noise
from agents.rl.curves import read_learning_curve
from agents.rl.modelfiles import check_model_archive, moved_modules
from agents.rl.sb3 import (
    ALGORITHMS,
    DEFAULT_HYPERPARAMS,
    crop_settings,
    make_model,
    make_training_vec_env,
    ray_env_workers,
)
from agents.rl.team_vec_env import make_team_vec_env
from agents.rl.torch_threads import TorchThreadsByPhase, default_torch_threads, update_torch_threads
from agents.rl.views_agent import VIEW_ALGORITHMS, make_views_model, make_views_vec_env
from agents.rl.views_teacher import (
    LOOKAHEAD_TEACHER_DEFAULTS,
    TEACHER_DEFAULTS,
    VALUE_COEF,
    check_teacher,
    collect_teacher_episodes,
    fit_to_teacher,
    teacher_seeds,
)
from envs import ENV3D_IDS
from envs.mapfiles import describe_map_source, map_geometry
from envs.navigation.lookahead import SequenceSearch
from envs.views import ExploreViewsEnv

__all__ = [
    "TorchThreadsByPhase",
    "TrainConfig",
    "default_torch_threads",
    "latest_checkpoint",
    "read_learning_curve",
    "train",
    "update_torch_threads",
]

_CHECKPOINT = re.compile(r"model_(\d+)_steps\.zip$")


class _Progress(BaseCallback):
    """Progress over the run's total steps, with the mean episode return and the env steps per
    second: a tqdm bar (SB3's own needs ``rich``), or without one a plain line every twentieth of
    the run (logs and CI have no terminal for a bar)."""

    def __init__(self, total: int, done: int, bar: bool, log: Callable[[str], None] | None) -> None:
        super().__init__()
        self.total, self.start, self.use_bar, self.log = total, done, bar, log
        self.every = max((total - done) // 20, 1)
        self.bar: tqdm | None = None

    def _on_training_start(self) -> None:
        self.t0, self.n0 = time.perf_counter(), self.model.num_timesteps
        self.next_mark = self.n0 + self.every
        if self.use_bar:
            self.bar = tqdm(total=self.total, initial=self.start, unit="step", desc="training", dynamic_ncols=True)

    def _status(self) -> str:
        episodes = list(self.model.ep_info_buffer or ())
        ret = f"return {np.mean([e['r'] for e in episodes]):.2f}" if episodes else "no episode finished yet"
        fps = (self.model.num_timesteps - self.n0) / max(time.perf_counter() - self.t0, 1e-9)
        return f"{ret} (last {len(episodes)} episodes), {fps:.0f} steps/s"

    def _on_step(self) -> bool:
        n = self.model.num_timesteps
        if self.bar is not None:
            self.bar.update(n - self.bar.n)
        if n >= self.next_mark:
            self.next_mark += self.every
            if self.bar is not None:
                self.bar.set_postfix_str(self._status())
            elif self.log is not None:
                self.log(f"steps {n}/{self.total}: {self._status()}")
        return True

    def close(self) -> None:
        """Close the bar (also when the session stops early)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def _on_training_end(self) -> None:
        self.close()
        if self.log is not None:
            self.log(f"trained to {self.model.num_timesteps} steps: {self._status()}")


class _Checkpoints(BaseCallback):
    """A checkpoint every ``every`` calls (``every * n_envs`` env steps), written atomically
    (SB3's ``CheckpointCallback`` writes in place, so a stop in the middle leaves half a file)."""

    def __init__(self, every: int, run: Path, algo: str) -> None:
        super().__init__()
        self.every, self.run, self.algo = every, run, algo

    def _on_step(self) -> bool:
        if self.n_calls % self.every == 0:
            _save_checkpoint(self.model, self.run, self.algo)
        return True


class _Evaluations(EvalCallback):
    """SB3's evaluation callback that a signal may stop between the steps of an evaluation (it runs
    with signals held, :class:`_Guarded`, because it saves ``evaluations.npz`` and ``best_model.zip``
    in place afterwards)."""

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        interruption_point()
        super()._log_success_callback(locals_, globals_)


class _MaskableEvaluations(_Evaluations, MaskableEvalCallback):
    """:class:`_Evaluations` with sb3-contrib's masked evaluation (for ``maskable-ppo``)."""


class _Guarded(CallbackList):
    """The callbacks, with SIGINT and SIGTERM held while they run: they save files."""

    def _on_step(self) -> bool:
        with deferred():
            return super()._on_step()


def _checkpoints(run_dir: str | Path) -> list[tuple[int, Path]]:
    """``(steps, path)`` of every ``checkpoints/model_<steps>_steps.zip`` of a run, newest first."""
    found = []
    for path in (Path(run_dir) / "checkpoints").glob("model_*_steps.zip"):
        match = _CHECKPOINT.search(path.name)
        if match:
            found.append((int(match.group(1)), path))
    return sorted(found, reverse=True)


def checkpoint_problem(path: str | Path) -> str | None:
    """Why a checkpoint cannot be resumed from (a truncated or damaged archive), or None if it is complete."""
    try:
        check_model_archive(Path(path))
        with zipfile.ZipFile(path) as archive:
            bad = archive.testzip()  # reads every member: a cut or corrupted one fails its CRC
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as err:
        return str(err)
    return None if bad is None else f"{path}: member {bad!r} fails its checksum"


def latest_checkpoint(run_dir: str | Path) -> tuple[Path, int] | None:
    """The newest complete ``checkpoints/model_<steps>_steps.zip`` of a run and its step count, or None."""
    for steps, path in _checkpoints(run_dir):
        if checkpoint_problem(path) is None:
            return path, steps
    return None


def _set_aside(path: Path, problem: str, log: Callable[[str], None] | None, instead: str) -> None:
    """Rename a damaged file ``<name>.damaged`` (kept for a look, out of the way of the next save) and say so."""
    aside = path.with_name(path.name + ".damaged")
    os.replace(path, aside)
    if log is not None:
        log(f"damaged: {problem}; renamed it {aside.name}, {instead}")


def _write_learning_curve(run_dir: Path) -> Path | None:
    npz = run_dir / "eval" / "evaluations.npz"
    if not npz.is_file():
        return None
    data = np.load(npz, allow_pickle=False)
    rows = ["timesteps,mean_return,std_return,mean_length"]
    for t, r, n in zip(data["timesteps"], data["results"], data["ep_lengths"]):
        rows.append(f"{int(t)},{float(np.mean(r)):.6g},{float(np.std(r)):.6g},{float(np.mean(n)):.6g}")
    path = run_dir / "learning_curve.csv"
    write_text_atomic(path, "\n".join(rows) + "\n")
    return path


def _restore_evaluations(callback: EvalCallback, npz: Path, up_to: int, log: Callable[[str], None] | None) -> None:
    """Give a resumed run's evaluation callback the evaluations made up to its checkpoint."""
    if not npz.is_file():
        return
    try:
        with np.load(npz, allow_pickle=False) as stored:
            data = {k: stored[k] for k in ("timesteps", "results", "ep_lengths")}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
        _set_aside(npz, f"{npz}: {err}", log, "the learning curve restarts with this session")
        return
    keep = data["timesteps"] <= up_to
    callback.evaluations_timesteps = [int(t) for t in data["timesteps"][keep]]
    callback.evaluations_results = [list(r) for r in data["results"][keep]]
    callback.evaluations_length = [list(n) for n in data["ep_lengths"][keep]]
    if callback.evaluations_results:
        callback.best_mean_reward = float(max(np.mean(r) for r in callback.evaluations_results))


def _save_checkpoint(model: Any, run: Path, algo: str) -> Path:
    """``checkpoints/model_<steps>_steps.zip`` of the model as it is (DQN's replay buffer first, so
    that a complete model file means a complete checkpoint); kept if that step count has one."""
    n = model.num_timesteps
    folder = run / "checkpoints"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"model_{n}_steps.zip"
    if path.is_file():
        return path
    if algo == "dqn":
        write_atomic(folder / f"model_replay_buffer_{n}_steps.pkl", model.save_replay_buffer)
    return write_atomic(path, model.save)


def _check_resume(
    run: Path, config: dict[str, Any], total_steps: int, log: Callable[[str], None] | None
) -> tuple[Path, int] | None:
    """The checkpoint a resumed run continues from, None to start it (it has none yet); refuses a
    run of other settings or one already trained to ``total_steps``."""
    cfg_path = run / "config.json"
    if not cfg_path.is_file():
        if _checkpoints(run):
            raise FileNotFoundError(f"cannot resume {run}: it has checkpoints but no config.json")
        if log is not None:
            log(f"nothing to resume in {run} (stopped before it was recorded): starting the run")
        return None
    try:
        saved = json.loads(cfg_path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"cannot resume {run}: {cfg_path} is not valid JSON ({err})") from None
    if isinstance(saved.get("teacher"), dict) and saved["teacher"].get("kind", "rollout") == "rollout":
        saved["teacher"].setdefault("noise", "sampled")  # a run of a release before the setting
    differ = sorted(k for k in config if comparable(saved.get(k)) != comparable(json.loads(json.dumps(config[k]))))
    if differ:
        raise ValueError(f"cannot resume {run}: its config differs in {differ}; use the same arguments")
    checkpoint = latest_checkpoint(run)
    if checkpoint is not None and total_steps <= checkpoint[1]:
        raise ValueError(
            f"cannot resume {run} to {total_steps} steps: it has trained {checkpoint[1]} steps already "
            f"({checkpoint[0].name}); pass a larger total (--steps) to train on"
        )
    for steps, path in _checkpoints(run):  # the damaged ones newer than it, out of the way of the next saves
        if checkpoint is not None and steps <= checkpoint[1]:
            break
        _set_aside(path, checkpoint_problem(path) or f"{path} unreadable", log, "resuming from an earlier checkpoint")
    if checkpoint is None and log is not None:
        log(f"{run} has no complete checkpoint (stopped before its first): training from the start")
    return checkpoint


def _teacher_settings(
    algo: str,
    env_kwargs: dict[str, Any] | None,
    episodes: int,
    workers: int,
    epochs: int,
    noise: str = "sampled",
    kind: str = "rollout",
) -> dict[str, Any] | None:
    """The teacher's part of ``config.json`` (None without a teacher); refuses settings it cannot use.
    ``noise="none"`` (noise-free rollouts) runs one rollout per slot, the only distinct one. The
    lookahead teacher (``kind="lookahead"``) takes the search's settings and makes every decision."""
    check_count(episodes, "teacher_episodes", 0)
    check_count(workers, "teacher_workers", 1)
    check_count(epochs, "teacher_epochs", 1)
    check_noise(noise, name="teacher_noise")
    check_teacher(kind, "teacher")
    if episodes == 0:
        return None
    if algo not in VIEW_ALGORITHMS:
        raise ValueError(f"teacher_episodes needs algo 'maskable-ppo' on a view-level id, got algo {algo!r}")
    if kind == "lookahead":
        return {"kind": kind, "episodes": episodes, "epochs": epochs, **LOOKAHEAD_TEACHER_DEFAULTS}
    if (env_kwargs or {}).get("reward") != "auc":
        raise ValueError("the rollout teacher needs the view env's reward='auc' (--env-kwargs '{\"reward\": \"auc\"}')")
    rollouts = 1 if noise == "none" else TEACHER_DEFAULTS["rollouts"]
    return {"episodes": episodes, "epochs": epochs, **TEACHER_DEFAULTS, "rollouts": rollouts, "noise": noise}


def _imitate(
    model: Any,
    run: Path,
    env_id: str,
    env_kwargs: dict[str, Any] | None,
    seed: int,
    teacher: dict[str, Any],
    workers: int,
    progress: bool,
    log: Callable[[str], None] | None,
) -> None:
    """Collect the teacher's episodes into ``run/teacher`` and fit ``model``'s policy to them."""
    kind = teacher.get("kind", "rollout")
    if kind == "lookahead":
        search = SequenceSearch(teacher["depth"], teacher["branch"], teacher["beam"], teacher["budget"])
        how: dict[str, Any] = {"decisions": teacher["decisions"], "kind": kind, "search": search}
    else:
        how = {key: teacher[key] for key in ("top", "horizon", "rollouts", "decisions", "noise")}
    data = collect_teacher_episodes(
        run / "teacher",
        env_id,
        teacher_seeds(seed, teacher["episodes"]),
        env_kwargs,
        workers=workers,
        progress=progress,
        log=log,
        **how,
    )
    history: list[dict[str, float]] = []
    stats = fit_to_teacher(
        model,
        data,
        epochs=teacher["epochs"],
        tau=teacher["tau"],
        seed=seed,
        learning_rate=teacher["learning_rate"],
        on_epoch=lambda _, s: history.append(s),
        value_coef=0.0 if kind == "lookahead" else VALUE_COEF,
    )
    write_csv_atomic(run / "teacher" / "fit.csv", list(history[0]), history)
    record = {key: None if np.isnan(value) else value for key, value in stats.items()}  # NaN: nothing held out
    write_text_atomic(run / "teacher" / "fit.json", json.dumps(record, indent=2) + "\n")
    if log is not None:
        log(
            f"fitted to the teacher's {int(stats['decisions'])} decisions (epoch {int(stats['epoch'])} kept): "
            f"over the greedy choice, {stats['holdout_gain']:+.3f} per held-out decision "
            f"(the teacher's own {stats['teacher_gain']:+.3f}), {stats['train_gain']:+.3f} per training decision"
        )


def _load_replay_buffer(model: Any, path: Path, log: Callable[[str], None] | None) -> None:
    """DQN's experience at its checkpoint; without it (missing, or cut short) the buffer refills, as said."""
    try:
        model.load_replay_buffer(path)
    except (OSError, EOFError, pickle.UnpicklingError, ValueError, AttributeError) as err:
        if log is not None:
            log(f"replay buffer {path} unusable ({type(err).__name__}: {err}): resuming with an empty buffer")


def train(
    config: TrainConfig | str | Path,
    /,
    *,
    progress: bool = True,
    log: Callable[[str], None] | None = lambda message: print(message, file=sys.stderr),
    **settings: Any,
) -> Path:
    """Train the run ``config`` describes (:class:`agents.rl.config.TrainConfig`) into its folder.

    ``train(TrainConfig(out="runs/ppo", total_steps=100_000))`` and the keyword form
    ``train("runs/ppo", total_steps=100_000)`` are the same call: a path and keywords are read into a
    :class:`~agents.rl.config.TrainConfig` (a misspelt keyword is refused with the closest field), and
    keywords given beside a config replace its fields. The config's fields are the settings of the
    run (documented on :class:`~agents.rl.config.TrainConfig`); ``config.json`` records them under
    ``"config"``, so :meth:`~agents.rl.config.TrainConfig.from_run` reads a run folder back.

    :param config: the run's settings, or its folder (with the settings as keywords).
    :param progress: a progress bar; without it, plain progress lines go to ``log``.
    :param log: where the checkpoint a resume loads and the progress lines go (None: nowhere).
    :return: the path of the final ``model.zip``.
    """
    if isinstance(config, TrainConfig):
        cfg = config.replace(**settings) if settings else config
    else:
        cfg = TrainConfig.from_dict({"out": config, **settings})
    return _train(cfg, progress, log)


def _train(cfg: TrainConfig, progress: bool, log: Callable[[str], None] | None) -> Path:
    """:func:`train` of a checked config."""
    env_id, algo, total_steps, n_envs, seed = cfg.env_id, cfg.algo, cfg.total_steps, cfg.n_envs, cfg.seed
    env_kwargs, hyperparams, vec, env_workers = cfg.env_kwargs, cfg.hyperparams, cfg.vec, cfg.env_workers
    tensorboard_log, torch_threads, crop_kwargs = cfg.tensorboard_log, cfg.torch_threads, cfg.crop_kwargs
    teacher_episodes, teacher_workers = cfg.teacher_episodes, cfg.teacher_workers
    checkpoint_every, eval_every, eval_episodes = cfg.checkpoint_every, cfg.eval_every, cfg.eval_episodes
    if eval_every > total_steps:  # no evaluation would ever run, and nothing would say so
        if log is not None:
            log(f"eval_every {eval_every} is more than the run's {total_steps} steps: evaluating once, at the end")
        eval_every = total_steps
    if algo in VIEW_ALGORITHMS:
        # A view-step runs one slot's planner in Python: there is no native batch of them, but
        # processes step them in parallel.
        vec = "subproc" if vec == "subproc" else "dummy"
        if crop_kwargs is not None:
            raise ValueError(f"crop_kwargs is for the crop of ppo and dqn; {algo} sees the view-level observation")
    if env_id in ENV3D_IDS and vec == "native":  # as make_training_vec_env steps them, so recorded
        vec = "dummy"
        if log is not None:
            log(f"{env_id} trains on single envs in SB3's DummyVecEnv, each in its 2.5-D crop (vec 'dummy')")
    crop = crop_settings(crop_kwargs, env_id)
    if vec == "ray":
        env_workers = ray_env_workers(n_envs, env_workers)  # refused here, before any file
    teacher = _teacher_settings(
        algo, env_kwargs, teacher_episodes, teacher_workers, cfg.teacher_epochs, cfg.teacher_noise, cfg.teacher
    )
    if tensorboard_log is not None:
        try:
            import tensorboard  # noqa: F401
        except ImportError:
            raise ValueError("tensorboard_log needs the tensorboard package: pip install tensorboard") from None
    # Bad env settings fail here, before anything is written (a config.json would block the corrected command).
    probe = gym.make(env_id, **(env_kwargs or {}))
    geometry = map_geometry(probe)  # the maps' source, shape, resolution and origin, for config.json
    if log is not None:
        base: Any = probe.unwrapped  # an ActiveMappingEnv, a 3-D env, or the view-level env over one or two
        if isinstance(base, ExploreViewsEnv):
            maps = base.describe_maps()
        elif env_id in ENV3D_IDS:
            maps = base.describe_worlds()
        else:
            maps = describe_map_source(base.config, base.folder, base.episodes.sources)
        log(f"maps: {maps}")
    probe.close()
    run = cfg.out
    config: dict[str, Any] = {
        "env_id": env_id,
        "env_kwargs": describe_settings(env_kwargs),
        "algo": algo,
        "hyperparams": {**DEFAULT_HYPERPARAMS[algo], **(hyperparams or {})},
        "crop_kwargs": crop,
        "n_envs": n_envs,
        "seed": seed,
        **({"teacher": teacher} if teacher else {}),
        **({"robots": cfg.robots} if cfg.robots is not None else {}),
    }
    cfg_path = run / "config.json"
    if cfg.resume:
        checkpoint = _check_resume(run, config, total_steps, log)
    elif cfg_path.is_file():
        raise FileExistsError(f"{run} already holds a run; pass resume=True (--resume) or choose another folder")
    else:
        checkpoint = None
    run.mkdir(parents=True, exist_ok=True)
    record: dict[str, Any] = {
        **config,
        "total_steps": total_steps,
        "command": cfg.command,
        "checkpoint_every": checkpoint_every,
        "eval_every": eval_every,
        "eval_episodes": eval_episodes,
        "vec": vec,
        **({"env_workers": env_workers} if vec == "ray" else {}),
        "torch_threads": default_torch_threads(vec) if torch_threads is None else torch_threads,
        "torch_threads_update": update_torch_threads() if torch_threads is None else torch_threads,
        "versions": {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__},
        "config": cfg.record(),  # the settings as given, read back by TrainConfig.from_run
        "map_geometry": geometry,
    }
    write_text_atomic(cfg_path, json.dumps(record, indent=2) + "\n")

    torch.set_num_threads(record["torch_threads"])
    views = algo in VIEW_ALGORITHMS  # the view-level env: DummyVecEnv of view envs, masked (agents.rl.views_agent)
    if views:
        venv = make_views_vec_env(env_id, n_envs, seed, env_kwargs, subproc=vec == "subproc")
        eval_env = make_views_vec_env(env_id, 1, seed + 10_000, env_kwargs, subproc=vec == "subproc")
    elif cfg.robots is not None:  # every robot of n_envs teams an env of the shared policy
        venv = make_team_vec_env(env_id, n_envs, cfg.robots, seed, env_kwargs, crop)
        eval_env = make_team_vec_env(env_id, 1, cfg.robots, seed + 10_000, env_kwargs, crop)
    else:
        venv = make_training_vec_env(
            env_id, n_envs, seed, env_kwargs, crop, vec=vec, env_workers=env_workers, ray_address=cfg.ray_address
        )
        eval_vec = "native" if vec == "ray" else vec
        eval_env = make_training_vec_env(env_id, 1, seed + 10_000, env_kwargs, crop, vec=eval_vec)
    if checkpoint is None:
        # train.py sets torch's threads itself (its own counts, and a resumed model too).
        build = make_views_model if views else lambda *args, **kw: make_model(algo, *args, torch_threads=None, **kw)
        model = build(venv, seed, tensorboard_log, **config["hyperparams"])
        done = 0
        if teacher:
            _imitate(model, run, env_id, env_kwargs, seed, teacher, teacher_workers, progress, log)
            _save_checkpoint(model, run, algo)  # step 0: a resume starts PPO from the fitted policy
            if total_steps == 0:  # the fit alone: the fitted policy is the model
                venv.close()
                eval_env.close()
                return write_atomic(run / "model.zip", model.save)
    else:
        path, done = checkpoint
        if log is not None:
            log(f"resuming {run} from {path} ({done} steps trained)")
        with moved_modules():
            model = ALGORITHMS[algo].load(path, env=venv, device="cpu", tensorboard_log=tensorboard_log)
        model.set_random_seed(seed + done)
        if algo == "dqn":
            _load_replay_buffer(model, path.with_name(f"model_replay_buffer_{done}_steps.pkl"), log)
    evaluations = (_MaskableEvaluations if views else _Evaluations)(
        eval_env,
        n_eval_episodes=eval_episodes,
        eval_freq=max(eval_every // n_envs, 1),
        log_path=str(run / "eval"),
        best_model_save_path=str(run),
        deterministic=views,  # as each agent acts: the view agent takes its most likely slot
        verbose=0,
    )
    if checkpoint is not None:
        _restore_evaluations(evaluations, run / "eval" / "evaluations.npz", done, log)
    progress_bar = _Progress(total_steps, done, progress and sys.stderr.isatty(), log)  # elsewhere: status lines
    threads = TorchThreadsByPhase(record["torch_threads"], record["torch_threads_update"])
    callbacks = _Guarded(
        [threads, _Checkpoints(max(checkpoint_every // n_envs, 1), run, algo), evaluations, progress_bar]
    )
    try:
        model.learn(total_steps - done, callback=callbacks, reset_num_timesteps=checkpoint is None)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM (agents.common.interrupt): keep what was trained, resume from here
        progress_bar.close()
        with deferred():
            kept = _save_checkpoint(model, run, algo)
        if log is not None:
            log(f"stopped at {model.num_timesteps} of {total_steps} steps; saved {kept}")
        raise
    finally:
        progress_bar.close()
        _write_learning_curve(run)
        venv.close()
        eval_env.close()
    _save_checkpoint(model, run, algo)
    final = write_atomic(run / "model.zip", model.save)
    if algo == "dqn":  # for fine-tuning from the final model with the experience it had
        write_atomic(run / "replay_buffer.pkl", cast(OffPolicyAlgorithm, model).save_replay_buffer)
    return final
