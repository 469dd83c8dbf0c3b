"""One seeded episode of a team planner in a team env (:mod:`envs.multi`), measured as
:func:`agents.rollout.run_episode` measures a single robot's, per team.

The row holds :data:`agents.rollout.COLUMNS` for the team (``steps`` the team's, ``t90_steps``
the team steps to 90 % coverage, ``path_length_m`` and ``collisions`` summed over the robots,
``decision_ms`` the mean time of the team's ``act`` per team step) and :data:`TEAM_COLUMNS`:
``robots``, ``overlap`` (Explore-Bench's overlap ratio at the end), and each robot's path and
collisions, ``;``-separated in robot order.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from agents.rollout import Curves, EpisodeResult, measure_episode

__all__ = ["TEAM_COLUMNS", "run_team_episode"]

#: The columns a team's episode adds to :data:`agents.rollout.COLUMNS`.
TEAM_COLUMNS = ["robots", "overlap", "robot_path_m", "robot_collisions"]


def run_team_episode(
    team: Any,
    planner: Any,
    seed: int,
    options: dict | None = None,
    env_id: str = "",
    episode: int = 0,
    render: bool = True,
) -> EpisodeResult:
    """Run one seeded episode of ``planner`` (:class:`agents.planning.team.TeamPlanner`, or anything
    with ``reset(seed)``, ``act(observations, infos)`` and a ``name``) in ``team``
    (:class:`envs.multi.TeamEnv`) and measure it (the module's docstring); ``render``: keep the
    final frame when the team renders ``rgb_array``."""
    base = getattr(team, "unwrapped", team)
    budget = base.sim.config.max_steps
    planner.reset(seed=seed)
    t_start = time.perf_counter()
    obs, infos = team.reset(seed=seed, options=options)
    first = base.possible_agents[0]
    info = infos[first]
    curves = Curves([info["region_entropy_bits"]], [info["coverage"]], [info["path_length_m"]], 0.0)
    curves.prior_entropy_bits = float(base.sim.state.prior_region_entropy_bits[0])
    xy = [base.poses[:, :2].copy()]
    think = 0.0
    terminated = False
    while team.agents:
        t0 = time.perf_counter()
        actions = planner.act(obs, infos)
        think += time.perf_counter() - t0
        obs, _, terms, _, infos = team.step(actions)
        info = infos[first]
        terminated = bool(terms[first])
        curves.entropy.append(info["region_entropy_bits"])
        curves.coverage.append(info["coverage"])
        curves.path.append(info["path_length_m"])
        xy.append(base.poses[:, :2].copy())
    wall = time.perf_counter() - t_start
    frame = team.render() if render and getattr(team, "render_mode", None) == "rgb_array" else None
    row, trace = measure_episode(curves, info, budget, terminated, wall, think)
    row = {
        "agent": planner.name,
        "env_id": env_id,
        "map_name": info["map_name"],
        "episode": episode,
        "seed": seed,
        **row,
        "robots": base.n_robots,
        "overlap": float(info["overlap"]),
        "robot_path_m": ";".join(f"{v:.3f}" for v in base.robot_path_length_m),
        "robot_collisions": ";".join(str(int(v)) for v in base.robot_collisions),
    }
    trace["xy_m"] = np.asarray(xy, dtype=np.float32)  # (steps + 1, robots, 2)
    return EpisodeResult(row, trace, frame)
