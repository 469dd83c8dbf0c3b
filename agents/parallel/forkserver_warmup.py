"""Imported by the forkserver of the local evaluation workers only (:mod:`agents.parallel.processes`):
one short episode of the random, frontier and information-gain agents loads the modules and the
numba kernels of a single env's episode once, so that every worker forked from the server starts
with them instead of loading them itself (about a second per worker here).

Only single-env kernels run here (none of them is ``parallel=True``), so numba's threading layer,
which is not fork-safe once started, stays unlaunched; :func:`warm_up` checks that it did.
"""

from __future__ import annotations

import gymnasium as gym
from numba.np.ufunc import parallel as numba_parallel

import envs  # noqa: F401  (registers the ids)
from agents.registry import make_agent
from agents.rollout import run_episode

__all__ = ["warm_up"]


def warm_up() -> None:
    """Run the short episodes; raise if numba's thread pool started (forking would then be unsafe)."""
    env = gym.make("exactmap/Explore-v0", max_steps=4, render_mode="rgb_array")
    try:
        for name in ("random", "frontier", "infogain"):
            run_episode(env, make_agent(name, env), seed=0)
    finally:
        env.close()
    if numba_parallel._is_initialized:
        raise RuntimeError("numba's thread pool started in the forkserver: its workers would not be fork-safe")


warm_up()
