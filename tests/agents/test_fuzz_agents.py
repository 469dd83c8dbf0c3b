"""Stateful fuzzing of the agents: ``act`` after ``reset`` on random maps never raises and always
returns an action of the env's space; a malformed observation is refused by name and leaves the
agent able to go on. Budgets: tests/fuzzing.py (EXACTMAP_FUZZ for a long run).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, precondition, rule

from agents.planning.planner import PlanningAgent
from agents.registry import make_agent
from envs import ActiveMappingEnv
from envs.generators import hall_map, maze_map, rooms_map
from tests.fuzzing import fuzz_settings

SHAPE = (32, 32)
GENERATORS = {"rooms": rooms_map, "hall": hall_map, "maze": maze_map}
# Always a seed: the env and agent are reused between examples and an unseeded reset draws from the
# OS, so a failing example would not replay.
SEED = st.integers(0, 2**31 - 1)


def contains(space, action) -> bool:
    return space.contains(np.asarray(action, dtype=space.dtype) if space.shape else action)


@functools.cache
def env_and_agent(name: str, continuous: bool, camera: bool):
    """One env and agent per combination, made once (loading the PPO model takes a second); every
    episode of the machine resets both, as the agent's contract asks."""
    kwargs = {"map_source": "rooms", "map_kwargs": {"shape": SHAPE}, "continuous": continuous, "max_steps": 60}
    if camera:
        kwargs["sensor"] = "kinect"
    env = ActiveMappingEnv(**kwargs)
    agent = make_agent(name, env)
    if name == "infogain":
        agent.n_candidates = 10  # the same planner, fewer views: keeps a decision short
    return env, agent


class AgentMachine(RuleBasedStateMachine):
    """One agent on one env geometry; every episode on a freshly generated map."""

    @initialize(
        name=st.sampled_from(["random", "frontier", "explore-lite", "infogain", "ppo"]),
        continuous=st.booleans(),
        camera=st.booleans(),
    )
    def start(self, name, continuous, camera):
        continuous = continuous and name != "ppo"  # the shipped model acts in Discrete(3)
        self.env, self.agent = env_and_agent(name, continuous, camera)
        self.obs = self.info = None

    @rule(source=st.sampled_from(sorted(GENERATORS)), map_seed=st.integers(0, 2**31 - 1), seed=SEED)
    def new_episode(self, source, map_seed, seed):
        grid_map = GENERATORS[source](np.random.default_rng(map_seed), shape=SHAPE)
        self.agent.reset(seed=seed)
        self.obs, self.info = self.env.reset(seed=seed, options={"map": grid_map})

    @precondition(lambda self: self.obs is not None)
    @rule(with_info=st.booleans(), steps=st.integers(1, 8))
    def act(self, with_info, steps):
        for _ in range(steps):
            action = self.agent.act(self.obs, self.info if with_info else None)
            assert contains(self.env.action_space, action), action
            self.obs, _, terminated, truncated, self.info = self.env.step(action)
            if terminated or truncated:
                self.obs = None
                return

    @precondition(lambda self: self.obs is not None)
    @rule(seed=SEED)
    def reset_the_agent_mid_episode(self, seed):
        self.agent.reset(seed=seed)
        assert contains(self.env.action_space, self.agent.act(self.obs, self.info))

    @precondition(lambda self: self.obs is not None and isinstance(self.agent, PlanningAgent))
    @rule(kind=st.sampled_from(["shape", "missing"]))
    def a_malformed_observation_is_refused(self, kind):
        bad = (
            {"map": self.obs["map"][:, :-1], "pose": self.obs["pose"]}
            if kind == "shape"
            else {"pose": self.obs["pose"]}
        )
        with pytest.raises((ValueError, KeyError), match="map"):
            self.agent.act(bad, self.info)
        assert contains(self.env.action_space, self.agent.act(self.obs, self.info))


AgentMachine.TestCase.settings = fuzz_settings(max_examples=10, stateful_step_count=12)
TestAgentFuzz = AgentMachine.TestCase
