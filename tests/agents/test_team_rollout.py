"""A team's episode (agents.team_rollout) is measured as a single robot's: one robot's row is the
single env's, and a team's measures follow from its curves."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from agents.planning.frontier import FrontierAgent
from agents.planning.team import make_team_planner
from agents.rollout import COLUMNS, run_episode
from agents.team_rollout import TEAM_COLUMNS, run_team_episode
from envs.multi import parallel_env

TIMED = {"wall_time_s", "decision_ms"}


def test_one_robots_team_episode_is_measured_as_the_single_envs():
    single = gym.make("exactmap/Explore-v0", max_steps=150)
    alone = run_episode(single, FrontierAgent(single), seed=5, env_id="exactmap/Explore-v0")
    team = parallel_env(1, max_steps=150)
    mine = run_team_episode(team, make_team_planner("frontier", team), seed=5, env_id="exactmap/Explore-v0")
    assert list(mine.row) == [*COLUMNS, *TEAM_COLUMNS]
    assert {k: v for k, v in mine.row.items() if k in COLUMNS and k not in TIMED} == {
        k: v for k, v in alone.row.items() if k not in TIMED
    }
    for key in ("region_entropy_bits", "coverage", "path_length_m"):
        np.testing.assert_array_equal(mine.trace[key], alone.trace[key])
    np.testing.assert_array_equal(mine.trace["xy_m"][:, 0], alone.trace["xy_m"])
    assert mine.row["robots"] == 1 and mine.row["overlap"] == 0.0


def test_a_teams_measures_follow_from_its_curves():
    team = parallel_env(2, max_steps=200)
    result = run_team_episode(team, make_team_planner("infogain-coord", team), seed=2)
    row, trace = result.row, result.trace
    coverage = trace["coverage"]
    assert row["t90_steps"] == int(np.flatnonzero(coverage >= 0.9)[0])
    assert row["t90_path_m"] == trace["path_length_m"][row["t90_steps"]]
    entropy, budget = trace["region_entropy_bits"], 200
    held = np.concatenate([entropy, np.full(budget + 1 - len(entropy), entropy[-1])])
    assert row["terminated"] and row["entropy_auc"] == pytest.approx(
        np.trapezoid(held) / (budget * float(trace["prior_entropy_bits"])), rel=1e-12
    )
    paths = [float(v) for v in row["robot_path_m"].split(";")]
    assert len(paths) == 2 and math.isclose(sum(paths), row["path_length_m"], abs_tol=2e-3)
    assert sum(int(v) for v in row["robot_collisions"].split(";")) == row["collisions"]
    assert trace["xy_m"].shape == (row["steps"] + 1, 2, 2) and 0.0 < row["overlap"] < 1.0
