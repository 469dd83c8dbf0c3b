"""Train an SB3 baseline into a run folder that can be resumed, evaluated and loaded by :class:`agents.SB3Agent`.

A run folder holds:

- ``config.json``: env id and settings, algorithm, hyperparameters, crop, seed, total steps;
- ``checkpoints/model_<steps>_steps.zip``: periodic checkpoints and one at the end of every session,
  even one shorter than a rollout (``resume=True`` continues from the last; DQN's replay buffer is
  saved beside it). A PPO checkpoint can fall inside a rollout: a run resumed from it has counted,
  but not trained on, that partial rollout (at most ``n_steps * n_envs`` steps);
- ``eval/evaluations.npz`` and ``best_model.zip``: SB3's evaluation callback on a separately seeded env;
- ``learning_curve.csv``: every evaluation (timesteps, mean and std of the episode return);
- ``model.zip``: the final model (and, for DQN, ``replay_buffer.pkl``).
"""

from __future__ import annotations

import csv
import json
import os
import re
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numba
import numpy as np
import stable_baselines3
import torch
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback, EvalCallback
from tqdm import tqdm

from agents.files import write_atomic, write_text_atomic
from agents.records import comparable, describe_settings
from agents.sb3 import ALGORITHMS, CROP_KWARGS, DEFAULT_HYPERPARAMS, VEC_KINDS, make_model, make_training_vec_env
from envs.mapfiles import describe_map_source

__all__ = ["default_torch_threads", "latest_checkpoint", "read_learning_curve", "train"]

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
        episodes = self.model.ep_info_buffer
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

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()
        if self.log is not None:
            self.log(f"trained to {self.model.num_timesteps} steps: {self._status()}")


def default_torch_threads(vec: str) -> int:
    """Torch threads that leave the cores of the batch's numba threads alone.

    A small convolution takes 100x longer when one of torch's OpenMP threads shares a core with
    another busy thread (its barrier waits for the descheduled thread; ``../shared/docs/design.md``).
    The native batch (``vec="native"``) steps on ``numba.get_num_threads()`` threads: the main
    thread, which torch shares, and the pool's workers, which spin for a while after each step.
    Torch gets the main thread's core and the cores beyond the workers', at least one (one on two
    cores); with ``vec="dummy"`` numba starts no pool and torch gets every core.
    """
    workers = numba.get_num_threads() - 1 if vec == "native" else 0
    return max(1, (os.cpu_count() or 1) - workers)


def latest_checkpoint(run_dir: str | Path) -> tuple[Path, int] | None:
    """The newest ``checkpoints/model_<steps>_steps.zip`` of a run and its step count, or None."""
    found = []
    for path in (Path(run_dir) / "checkpoints").glob("model_*_steps.zip"):
        match = _CHECKPOINT.search(path.name)
        if match:
            found.append((int(match.group(1)), path))
    if not found:
        return None
    steps, path = max(found)
    return path, steps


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


def _restore_evaluations(callback: EvalCallback, npz: Path, up_to: int) -> None:
    """Give a resumed run's evaluation callback the evaluations made up to its checkpoint."""
    if not npz.is_file():
        return
    data = np.load(npz, allow_pickle=False)
    keep = data["timesteps"] <= up_to
    callback.evaluations_timesteps = [int(t) for t in data["timesteps"][keep]]
    callback.evaluations_results = [list(r) for r in data["results"][keep]]
    callback.evaluations_length = [list(n) for n in data["ep_lengths"][keep]]
    if callback.evaluations_results:
        callback.best_mean_reward = float(max(np.mean(r) for r in callback.evaluations_results))


def _final_checkpoint(model: Any, run: Path, algo: str) -> None:
    """A checkpoint of the model as training left it (the periodic ones fall where they fall, and a
    session shorter than the checkpoint interval has none), so that any finished session resumes."""
    n = model.num_timesteps
    folder = run / "checkpoints"
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / f"model_{n}_steps.zip").is_file():
        write_atomic(folder / f"model_{n}_steps.zip", model.save)
    if algo == "dqn" and not (folder / f"model_replay_buffer_{n}_steps.pkl").is_file():
        write_atomic(folder / f"model_replay_buffer_{n}_steps.pkl", model.save_replay_buffer)


def read_learning_curve(run_dir: str | Path) -> dict[str, np.ndarray]:
    """``learning_curve.csv`` of a run as arrays (``timesteps``, ``mean_return``, ``std_return``, ``mean_length``)."""
    with open(Path(run_dir) / "learning_curve.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {key: np.array([float(r[key]) for r in rows]) for key in rows[0]} if rows else {}


def train(
    out: str | Path,
    env_id: str = "exactmap/Explore-v0",
    algo: str = "ppo",
    total_steps: int = 300_000,
    n_envs: int = 8,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    hyperparams: dict[str, Any] | None = None,
    checkpoint_every: int = 50_000,
    eval_every: int = 20_000,
    eval_episodes: int = 8,
    resume: bool = False,
    tensorboard_log: str | None = None,
    progress: bool = True,
    command: str | None = None,
    vec: str = "native",
    torch_threads: int | None = None,
    log: Callable[[str], None] | None = lambda message: print(message, file=sys.stderr),
) -> Path:
    """Train ``algo`` on ``env_id`` (through the crop of :data:`agents.sb3.CROP_KWARGS`) into ``out``.

    :param out: the run folder (created).
    :param total_steps: env steps over all envs, including the steps of a resumed run.
    :param n_envs: envs trained on at once.
    :param seed: seeds the model and the envs (env ``i`` with ``seed + i``; the evaluation env with
        ``seed + 10_000``).
    :param checkpoint_every: env steps between checkpoints.
    :param eval_every: env steps between evaluations (``eval_episodes`` episodes each).
    :param resume: continue from the newest checkpoint of ``out``; its ``config.json`` must agree
        with these arguments, and ``total_steps`` must exceed the steps it has trained.
    :param tensorboard_log: a folder for TensorBoard logs (needs ``pip install tensorboard``).
    :param command: the command line, stored in ``config.json``.
    :param vec: ``"native"`` (the batched env) or ``"dummy"`` (SB3's ``DummyVecEnv`` of single
        envs); see :func:`agents.sb3.make_training_vec_env`. Both give the same episodes.
    :param torch_threads: torch's thread count; None: :func:`default_torch_threads`.
    :param progress: a progress bar; without it, plain progress lines go to ``log``.
    :param log: where the checkpoint a resume loads and the progress lines go (None: nowhere).
    :return: the path of the final ``model.zip``.
    """
    if algo not in ALGORITHMS:
        raise ValueError(f"algo must be one of {sorted(ALGORITHMS)}, got {algo!r}")
    if vec not in VEC_KINDS:
        raise ValueError(f"vec must be one of {list(VEC_KINDS)}, got {vec!r}")
    for name, value in (
        ("total_steps", total_steps),
        ("checkpoint_every", checkpoint_every),
        ("eval_every", eval_every),
        ("eval_episodes", eval_episodes),
        ("n_envs", n_envs),
        ("torch_threads", 1 if torch_threads is None else torch_threads),
    ):
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    if tensorboard_log is not None:
        try:
            import tensorboard  # noqa: F401
        except ImportError:
            raise ValueError("tensorboard_log needs the tensorboard package: pip install tensorboard") from None
    # Bad env settings fail here, before anything is written (a config.json would block the corrected command).
    probe = gym.make(env_id, **(env_kwargs or {}))
    if log is not None:
        log(f"maps: {describe_map_source(probe.unwrapped.config, probe.unwrapped.folder)}")
    probe.close()
    run = Path(out)
    config = {
        "env_id": env_id,
        "env_kwargs": describe_settings(env_kwargs),
        "algo": algo,
        "hyperparams": {**DEFAULT_HYPERPARAMS[algo], **(hyperparams or {})},
        "crop_kwargs": CROP_KWARGS,
        "n_envs": n_envs,
        "seed": seed,
    }
    cfg_path = run / "config.json"
    checkpoint = latest_checkpoint(run) if resume else None
    if resume:
        if not cfg_path.is_file() or checkpoint is None:
            raise FileNotFoundError(f"resume=True needs {cfg_path} and a checkpoint in {run / 'checkpoints'}")
        saved = json.loads(cfg_path.read_text())
        differ = sorted(k for k in config if comparable(saved.get(k)) != comparable(json.loads(json.dumps(config[k]))))
        if differ:
            raise ValueError(f"cannot resume {run}: its config differs in {differ}; use the same arguments")
        if total_steps <= checkpoint[1]:
            raise ValueError(
                f"cannot resume {run} to {total_steps} steps: it has trained {checkpoint[1]} steps already "
                f"({checkpoint[0].name}); pass a larger total (--steps) to train on"
            )
    elif cfg_path.is_file():
        raise FileExistsError(f"{run} already holds a run; pass resume=True (--resume) or choose another folder")
    run.mkdir(parents=True, exist_ok=True)
    record = {
        **config,
        "total_steps": total_steps,
        "command": command,
        "checkpoint_every": checkpoint_every,
        "eval_every": eval_every,
        "eval_episodes": eval_episodes,
        "vec": vec,
        "torch_threads": default_torch_threads(vec) if torch_threads is None else torch_threads,
        "versions": {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__},
    }
    write_text_atomic(cfg_path, json.dumps(record, indent=2) + "\n")

    torch.set_num_threads(record["torch_threads"])
    venv = make_training_vec_env(env_id, n_envs, seed, env_kwargs, vec=vec)
    eval_env = make_training_vec_env(env_id, 1, seed + 10_000, env_kwargs, vec=vec)
    if checkpoint is None:
        model = make_model(algo, venv, seed, tensorboard_log, **config["hyperparams"])
        done = 0
    else:
        path, done = checkpoint
        if log is not None:
            log(f"resuming {run} from {path} ({done} steps trained)")
        model = ALGORITHMS[algo].load(path, env=venv, device="cpu", tensorboard_log=tensorboard_log)
        model.set_random_seed(seed + done)
        buffer = path.with_name(f"model_replay_buffer_{done}_steps.pkl")
        if algo == "dqn" and buffer.is_file():
            model.load_replay_buffer(buffer)
    callbacks = [
        CheckpointCallback(
            max(checkpoint_every // n_envs, 1),
            str(run / "checkpoints"),
            name_prefix="model",
            save_replay_buffer=algo == "dqn",  # DQN resumes with the experience it had
        ),
        EvalCallback(
            eval_env,
            n_eval_episodes=eval_episodes,
            eval_freq=max(eval_every // n_envs, 1),
            log_path=str(run / "eval"),
            best_model_save_path=str(run),
            deterministic=False,
            verbose=0,
        ),
    ]
    if checkpoint is not None:
        _restore_evaluations(callbacks[1], run / "eval" / "evaluations.npz", done)
    callbacks.append(_Progress(total_steps, done, progress, log))
    try:
        model.learn(total_steps - done, callback=CallbackList(callbacks), reset_num_timesteps=checkpoint is None)
    except KeyboardInterrupt:  # keep what was trained: the interrupted session resumes from here
        _final_checkpoint(model, run, algo)
        raise
    finally:
        _write_learning_curve(run)
        venv.close()
        eval_env.close()
    _final_checkpoint(model, run, algo)
    final = write_atomic(run / "model.zip", model.save)
    if algo == "dqn":  # for fine-tuning from the final model with the experience it had
        write_atomic(run / "replay_buffer.pkl", model.save_replay_buffer)
    return final
