"""Torch's threads while PPO or DQN trains on the project's envs: fewer while the envs step beside
numba's threads, every CPU while the model learns (:class:`TorchThreadsByPhase`), chosen from the
vector env by :func:`phase_threads`. :func:`agents.rl.sb3.make_model` applies them by itself, so a
recipe built by hand trains as fast as ``scripts/train.py``."""

from __future__ import annotations

import os
from typing import Any

import numba
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

__all__ = ["TorchThreadsByPhase", "default_torch_threads", "phase_threads", "update_torch_threads", "vec_kind"]


def default_torch_threads(vec: str) -> int:
    """Torch threads that leave the cores of the batch's numba threads alone.

    A small convolution takes 100x longer when one of torch's OpenMP threads shares a core with
    another busy thread (its barrier waits for the descheduled thread; the performance page of the docs).
    The native batch (``vec="native"``) steps on ``numba.get_num_threads()`` threads: the main
    thread, which torch shares, and the pool's workers, which spin for a while after each step.
    Torch gets the main thread's core and the cores beyond the workers', at least one (one on two
    cores); with ``vec="dummy"`` numba starts no pool and torch gets every core. With ``vec="ray"``
    torch gets one thread: a local Ray instance's actors take a CPU each (two torch threads beside
    two busy actors ran PPO 5x slower here); on a cluster whose actors run elsewhere, set
    ``torch_threads`` (``--torch-threads``).
    """
    if vec == "ray":
        return 1
    workers = numba.get_num_threads() - 1 if vec == "native" else 0
    return max(1, (os.cpu_count() or 1) - workers)


def update_torch_threads() -> int:
    """Torch threads for SB3's gradient updates: every CPU. While the model trains on a rollout the
    envs wait (numba's pool, Ray's local actors and the single envs all idle), so nothing shares a
    core with torch then."""
    return os.cpu_count() or 1


class TorchThreadsByPhase(BaseCallback):
    """Torch's thread count by phase: ``rollout`` while the envs step, ``update`` while SB3 trains
    on what they collected (on-policy after each rollout, off-policy after each collection)."""

    def __init__(self, rollout: int, update: int) -> None:
        super().__init__()
        self.rollout, self.update = rollout, update

    def _on_rollout_start(self) -> None:
        torch.set_num_threads(self.rollout)

    def _on_rollout_end(self) -> None:
        torch.set_num_threads(self.update)

    def _on_step(self) -> bool:
        return True


def vec_kind(venv: VecEnv) -> str:
    """How ``venv`` steps its envs, for :func:`default_torch_threads`: ``"native"`` (a Gymnasium
    batch behind :class:`agents.rl.vec_env.SB3VecEnvAdapter`, numba's pool beside torch), ``"ray"``
    (:class:`agents.rl.ray_vec_env.RayVecEnv`'s actors) or ``"dummy"`` (anything else)."""
    inner: Any = venv
    while isinstance(inner, VecEnvWrapper):
        inner = inner.venv
    name = type(inner).__name__
    return {"SB3VecEnvAdapter": "native", "RayVecEnv": "ray"}.get(name, "dummy")


def phase_threads(venv: VecEnv) -> tuple[int, int]:
    """Torch's threads ``(while the envs step, while the model learns)`` for ``venv``."""
    return default_torch_threads(vec_kind(venv)), update_torch_threads()
