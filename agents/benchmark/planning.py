"""The planning figures: time per decision of the frontier, information-gain and lookahead agents
(``lookahead_ms_per_decision`` at its default depth and budget) and of the view agent of the
mixed-source model (``views_mixed_over_lookahead``), and candidate views evaluated per second
(exact and banded information gain)."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import Any, cast

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the exactmap/ ids)
from agents.base import Agent
from agents.planning.frontier import FrontierAgent
from agents.planning.infogain import InfoGainAgent
from agents.planning.lookahead import LookaheadAgent
from agents.registry import MIXED_MODELS
from envs.unwrapped import base_env
from ism.gain import scan_gains

__all__ = ["planning_figures", "time_planning"]


def _view_agent(env: gym.Env) -> Agent:
    from agents.rl.views_agent import ViewAgent  # torch, for this agent alone

    return ViewAgent.load(MIXED_MODELS["ppo-views-mixed"], env, name="ppo-views-mixed")


def planning_figures(out: dict) -> dict:
    """The planning part's derived figures, from each agent's median ms per decision in ``out``:
    the lookahead planner's (the issue's ``lookahead_ms_per_decision``), its ratio to the
    information-gain planner's, and the mixed-source view agent's ratio to it."""
    lookahead = out["lookahead"]["decision_ms_median"]
    return {
        "lookahead_ms_per_decision": lookahead,
        "lookahead_over_infogain": lookahead / out["infogain"]["decision_ms_median"],
        "views_mixed_over_lookahead": out["ppo-views-mixed"]["decision_ms_median"] / lookahead,
    }


def time_planning(quick: bool) -> dict:
    """Planning on the default id: time per decision of the frontier, information-gain (100
    candidates) and lookahead (its defaults) agents and of the view agent ``ppo-views-mixed`` (an
    ``act`` call that makes a decision: its candidates, the view observation and the policy), the
    time of a whole ``act`` call, and candidate views evaluated per second. The agents run one
    after another in this process, on the same episodes."""
    env = gym.make("exactmap/Explore-v0")
    out: dict = {}
    episodes = 1 if quick else 4
    makers: dict[str, Callable[[gym.Env], Agent]] = {
        "frontier": FrontierAgent,
        "infogain": lambda e: InfoGainAgent(e, n_candidates=100),
        "lookahead": LookaheadAgent,
        "ppo-views-mixed": _view_agent,
    }
    for name, make in makers.items():
        agent = make(env)
        decisions, acts = [], []
        for episode in range(episodes + 1):  # the first episode compiles and warms up
            agent.reset(seed=episode)
            obs, info = env.reset(seed=episode)
            step_times = []
            while True:
                t0 = time.perf_counter()
                action = agent.act(obs, info)
                step_times.append(time.perf_counter() - t0)
                obs, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break
            if episode:
                decisions += cast(Any, agent).decision_times_s  # the planners' and the view agent's
                acts += step_times
        out[name] = {
            "decision_ms_median": 1e3 * float(np.median(decisions)),
            "decision_ms_p90": 1e3 * float(np.percentile(decisions, 90)),
            "act_ms_mean": 1e3 * float(np.mean(acts)),
            "decisions": len(decisions),
        }
        print(f"  {name:<10} {out[name]['decision_ms_median']:>8.2f} ms per decision (median)", file=sys.stderr)
    out.update(planning_figures(out))
    # Candidate views per second, on a map half explored by the frontier agent.
    agent = FrontierAgent(env)
    agent.reset(seed=0)
    obs, info = env.reset(seed=0)
    for _ in range(60):
        obs, *_, info = env.step(agent.act(obs, info))
    u = base_env(env)
    grid = u.grid
    assert grid is not None  # set by the reset above
    free = np.argwhere(grid.prob < u.config.free_threshold)
    rng = np.random.default_rng(0)
    cells = free[rng.choice(len(free), 100, replace=False)]
    x, y = grid.cell_to_world(cells[:, 0], cells[:, 1])
    poses = np.stack([x, y, rng.uniform(-math.pi, math.pi, 100)], axis=1)
    passes = 2 if quick else 5
    for method in ("exact", "banded"):
        scan_gains(grid, poses[:1], u.angles_rad, u.config.sensor, method)
        best = math.inf
        for _ in range(passes):
            t0 = time.perf_counter()
            scan_gains(grid, poses, u.angles_rad, u.config.sensor, method)
            best = min(best, time.perf_counter() - t0)
        out[f"candidates_per_s_{method}"] = len(poses) / best
        print(f"  gain {method:<7} {len(poses) / best:>8.0f} candidate views/s", file=sys.stderr)
    gains, bounds = scan_gains(grid, poses, u.angles_rad, u.config.sensor, "banded")
    exact, _ = scan_gains(grid, poses, u.angles_rad, u.config.sensor, "exact")
    out["banded_max_rel_error"] = float(np.max(np.abs(gains - exact) / exact))
    out["banded_max_rel_bound"] = float(np.max(bounds / exact))
    return out
