"""The 3-D planners (frontier, information gain): they explore the generated worlds further than
random actions on the same seeded episodes, remember what they bump into, and refuse envs they
cannot drive."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from agents.planning.frontier3d import Frontier3DAgent
from agents.planning.infogain3d import InfoGain3DAgent


def coverage(env_id: str, seed: int, planner: type | None) -> float:
    env = gym.make(env_id, max_steps=300)
    agent = planner(env) if planner is not None else None
    if agent is not None:
        agent.reset(seed)
    env.action_space.seed(seed)
    obs, info = env.reset(seed=seed)
    done = False
    while not done:
        action = agent.act(obs, info) if agent is not None else env.action_space.sample()
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return info["coverage"]


@pytest.mark.parametrize(
    ("planner", "env_id"), [(Frontier3DAgent, "exactmap/Explore3D-v0"), (InfoGain3DAgent, "exactmap/ExploreDrone-v0")]
)
def test_it_covers_more_of_the_worlds_than_random_actions(planner, env_id):
    seeds = range(4)
    planned = [coverage(env_id, s, planner) for s in seeds]
    random = [coverage(env_id, s, None) for s in seeds]
    assert np.mean(planned) > np.mean(random) + 0.05, (planned, random)


def test_a_bump_is_remembered_as_a_wall(tmp_path):
    occ = np.zeros((12, 10, 30), dtype=bool)
    occ[0] = occ[-1] = True
    occ[:, [0, -1], :] = True
    occ[:, :, [0, -1]] = True
    np.savez(tmp_path / "w.npz", occupied=occ, resolution_m=0.1)
    env = gym.make("exactmap/Explore3D-v0", world_path=str(tmp_path / "w.npz")).unwrapped
    agent = Frontier3DAgent(env)
    obs, info = env.reset(seed=0)
    agent.act(obs, info)
    x, y = obs["pose"][:2]
    ahead = agent._cell(x + env.config.step_m * obs["pose"][3], y + env.config.step_m * obs["pose"][4])
    agent.act(obs, {**info, "collided": True})
    assert agent.bumped[ahead]


def test_envs_it_cannot_drive_are_refused():
    with pytest.raises(TypeError, match="Explore3DEnv"):
        Frontier3DAgent(gym.make("exactmap/Explore-v0"))
    with pytest.raises(ValueError, match="discrete"):
        Frontier3DAgent(gym.make("exactmap/Explore3D-v0", continuous=True))
