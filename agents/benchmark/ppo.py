"""The training figures: frames per second of PPO with the shipped configuration through the SB3
adapter over the native batch, through SB3's ``DummyVecEnv`` and on Ray actors, and on a frozen env
that costs nothing (PPO's own cost per frame)."""

from __future__ import annotations

import multiprocessing as mp
import queue
import time
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnvWrapper

from agents.rl.sb3 import DEFAULT_HYPERPARAMS, make_model, make_training_vec_env
from agents.rl.torch_threads import TorchThreadsByPhase

__all__ = ["FrozenVecEnv", "ppo_key", "time_ppo", "time_ppo_fresh", "time_recipe", "time_recipe_fresh"]


class FrozenVecEnv(VecEnvWrapper):
    """The wrapped VecEnv's first observations returned at every step without stepping it (reward
    0, no episode end): PPO's own cost per frame, the ceiling of every env path's fps."""

    def reset(self) -> Any:
        self._obs = self.venv.reset()
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        pass

    def step_wait(self) -> Any:
        n = self.num_envs
        return self._obs, np.zeros(n, dtype=np.float32), np.zeros(n, dtype=np.bool_), [{} for _ in range(n)]


def time_ppo(
    vec: str,
    torch_threads: int,
    steps: int,
    n_steps: int | None = None,
    frozen: bool = False,
    update_threads: int | None = None,
) -> float:
    """Frames per second of PPO with the shipped configuration (8 envs, :data:`DEFAULT_HYPERPARAMS`)
    on Explore-v0, after one rollout of warm-up; ``frozen``: on :class:`FrozenVecEnv` over ``vec``.
    Torch runs ``torch_threads`` threads while the envs step and ``update_threads`` (default: the
    same) while PPO trains, as ``scripts/train.py`` does (:class:`agents.rl.training.TorchThreadsByPhase`)."""
    saved = torch.get_num_threads()
    torch.set_num_threads(torch_threads)
    phases = TorchThreadsByPhase(torch_threads, torch_threads if update_threads is None else update_threads)
    try:
        venv = make_training_vec_env("exactmap/Explore-v0", 8, 0, vec=vec)
        if frozen:
            venv = FrozenVecEnv(venv)
        hyper: dict[str, Any] = {} if n_steps is None else {"n_steps": n_steps, "batch_size": n_steps * 2}
        model = make_model("ppo", venv, 0, **hyper)
        rollout = (n_steps or DEFAULT_HYPERPARAMS["ppo"]["n_steps"]) * 8
        model.learn(rollout, callback=phases)
        t0 = time.perf_counter()
        model.learn(steps, reset_num_timesteps=False, callback=phases)
        fps = steps / (time.perf_counter() - t0)
        venv.close()
    finally:
        torch.set_num_threads(saved)
    return fps


def time_recipe(steps: int, n_steps: int | None = None) -> float:
    """Frames per second of the docs' recipe built by hand (docs/examples/sb3_vector.py, with the
    shipped configuration's 8 envs): ``VecMonitor(SB3VecEnvAdapter(EgocentricCropVector(
    gym.make_vec(...))))`` and ``make_model("ppo", venv)`` with no thread setting and no callback,
    after one rollout of warm-up; torch starts at its own default thread count."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecMonitor

    from agents.rl.vec_env import SB3VecEnvAdapter
    from envs import EgocentricCropVector

    venv = VecMonitor(SB3VecEnvAdapter(EgocentricCropVector(gym.make_vec("exactmap/Explore-v0", num_envs=8))))
    venv.seed(0)
    hyper: dict[str, Any] = {} if n_steps is None else {"n_steps": n_steps, "batch_size": n_steps * 2}
    model = make_model("ppo", venv, 0, **hyper)
    model.learn((n_steps or DEFAULT_HYPERPARAMS["ppo"]["n_steps"]) * 8)
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    fps = steps / (time.perf_counter() - t0)
    venv.close()
    return fps


def _ppo_in_process(args: tuple, out: Any) -> None:
    out.put(time_ppo(*args))


def _recipe_in_process(args: tuple, out: Any) -> None:
    out.put(time_recipe(*args))


def time_recipe_fresh(steps: int) -> float:
    """:func:`time_recipe` in a fresh process (:func:`time_ppo_fresh` says why)."""
    return _fresh(_recipe_in_process, (steps,), "the recipe")


def time_ppo_fresh(
    vec: str,
    torch_threads: int,
    steps: int,
    n_steps: int | None = None,
    update_threads: int | None = None,
    frozen: bool = False,
) -> float:
    """:func:`time_ppo` in a fresh process, as a training run has one.

    Once numba's OpenMP pool has started in a process (the native batch starts it), its idle
    worker spins at 100 % of a core whenever torch computes, even on one torch thread (measured
    here: 1.95 s of CPU in 2 s of convolutions): a path timed after the native batch in the same
    process would share the cores with that thread.
    """
    return _fresh(_ppo_in_process, (vec, torch_threads, steps, n_steps, frozen, update_threads), f"vec={vec!r}")


def _fresh(target: Any, args: tuple, what: str) -> float:
    """``target(args, queue)`` in a new spawned process; the figure it puts on the queue."""
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    proc = ctx.Process(target=target, args=(args, out))
    proc.start()
    try:
        while True:
            try:
                return out.get(timeout=1.0)
            except queue.Empty:
                if not proc.is_alive():
                    code = proc.exitcode
                    raise RuntimeError(f"the PPO timing process ({what}) died, exit code {code}") from None
    finally:
        proc.join()


def ppo_key(vec: str, rollout: int, update: int) -> str:
    """The results' key of a PPO figure: ``native_torch1_update2`` (``native_torch2`` when both agree)."""
    return f"{vec}_torch{rollout}" + ("" if rollout == update else f"_update{update}")
