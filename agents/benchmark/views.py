"""The view env's decisions per second: one env in SB3's ``DummyVecEnv`` against two in its
``SubprocVecEnv`` (``train.py --vec subproc``), stepped with the same seeded valid slots."""

from __future__ import annotations

import time

import numpy as np
from sb3_contrib.common.maskable.utils import get_action_masks

from agents.rl.views_agent import make_views_vec_env

__all__ = ["time_view_decisions"]


def time_view_decisions(n_envs: int, subproc: bool, decisions: int, env_id: str = "exactmap/ExploreViews-v0") -> float:
    """Decisions per second (over all envs) of ``n_envs`` view envs stepped ``decisions`` times in
    all, each step a valid slot drawn by a seeded stream; the first step is not timed (it compiles
    and warms the processes up)."""
    venv = make_views_vec_env(env_id, n_envs, seed=0, subproc=subproc)
    rng = np.random.default_rng(0)
    try:
        venv.reset()

        def step() -> None:
            masks = get_action_masks(venv)
            venv.step(np.array([rng.choice(np.flatnonzero(row)) for row in masks]))

        step()
        rounds = max(1, decisions // n_envs)
        t0 = time.perf_counter()
        for _ in range(rounds):
            step()
        return rounds * n_envs / (time.perf_counter() - t0)
    finally:
        venv.close()
