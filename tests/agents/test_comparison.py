"""Over 20 seeded episodes of the default id, the planners and the learned view agent (the shipped
model, agents.rl.views_agent) beat random at the same step budget.

A paired one-sided Wilcoxon signed-rank test per metric (the same maps, starts and noise seeds for
every agent), at the 0.1 % level; the budget is cut to 100 steps to keep the test short.
"""

from __future__ import annotations

import gymnasium as gym
import pytest
from scipy import stats

import envs  # noqa: F401
from agents import RandomAgent
from agents.planning.frontier import FrontierAgent
from agents.planning.infogain import InfoGainAgent
from agents.registry import make_agent
from agents.rollout import run_episode

EPISODES = 20
BUDGET = 100


def results(make_agent) -> list[dict]:
    env = gym.make("exactmap/Explore-v0", max_steps=BUDGET)
    agent = make_agent(env)
    return [run_episode(env, agent, seed=1000 + i).row for i in range(EPISODES)]


@pytest.fixture(scope="module")
def random_rows() -> list[dict]:
    return results(RandomAgent)


@pytest.mark.parametrize(
    "build",
    [FrontierAgent, lambda env: InfoGainAgent(env, n_candidates=25), lambda env: make_agent("ppo-views", env)],
    ids=["frontier", "infogain", "ppo-views"],
)
@pytest.mark.slow
def test_planners_and_the_view_agent_beat_random(random_rows, build):
    rows = results(build)
    coverage = [a["coverage"] - b["coverage"] for a, b in zip(rows, random_rows)]
    entropy = [b["final_entropy_bits"] - a["final_entropy_bits"] for a, b in zip(rows, random_rows)]
    assert stats.wilcoxon(coverage, alternative="greater").pvalue < 1e-3
    assert stats.wilcoxon(entropy, alternative="greater").pvalue < 1e-3
    assert sum(r["collisions"] for r in rows) < sum(r["collisions"] for r in random_rows)
