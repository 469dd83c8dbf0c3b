"""The team env's figures: team steps per second for teams of 1, 2 and 4 robots (every robot
moving and scanning once a team step), and their ratio to one robot's."""

from __future__ import annotations

import math
import time

import numpy as np

from envs.multi import parallel_env

__all__ = ["TEAM_SIZES", "team_figures", "time_team"]

#: The team sizes the benchmark times.
TEAM_SIZES = (1, 2, 4)


def time_team(n_robots: int, steps: int, passes: int) -> float:
    """Team steps per second of ``envs.multi.parallel_env(n_robots)`` (Explore-v0's settings) under
    seeded random actions (resets included), the best of ``passes``; the first pass warms up."""
    team = parallel_env(n_robots)
    rng = np.random.default_rng(0)
    team.reset(seed=0)
    best = math.inf
    for k in range(passes + 1):
        t0 = time.perf_counter()
        for _ in range(steps):
            if not team.agents:
                team.reset()
            team.step({agent: int(rng.integers(3)) for agent in team.agents})
        if k:
            best = min(best, time.perf_counter() - t0)
    return steps / best


def team_figures(results: dict) -> dict:
    """The team part's ratios, from ``multi_steps_per_s_k<k>``: each team size's team steps per
    second over one robot's (the goal: k = 4 at least 0.2)."""
    one = results["multi_steps_per_s_k1"]
    return {f"multi_k{k}_over_k1": results[f"multi_steps_per_s_k{k}"] / one for k in TEAM_SIZES if k > 1}
