"""The interface every exploration policy follows, and the random baseline.

An agent is built for one env (it reads the map geometry, the sensor and the action settings from
``env.unwrapped``), then driven episode by episode::

    agent.reset(seed=episode_seed)
    obs, info = env.reset(seed=episode_seed)
    while True:
        obs, reward, terminated, truncated, info = env.step(agent.act(obs, info))
        if terminated or truncated:
            break

``act`` takes the env's default observation (the ``Dict`` of the belief map and the pose).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.unwrapped import RobotSeat, base_env, planning_env

__all__ = ["Agent", "FunctionAgent", "RandomAgent", "base_env"]


class Agent(ABC):
    """An exploration policy on :class:`envs.ActiveMappingEnv`'s ``Dict`` observation.

    :param env: the env (or a wrapper of it) the agent will act in, or one robot of a team
        (:meth:`envs.multi.TeamEnv.seat`), on whose observation it then acts.
    """

    #: Short name for tables and plots.
    name: str = "agent"

    def __init__(self, env: gym.Env | RobotSeat) -> None:
        self.env = planning_env(env)
        self.action_space = self.env.action_space
        self.rng = np.random.default_rng()

    def reset(self, seed: int | None = None) -> None:
        """Forget the last episode; ``seed`` makes the agent's own random choices repeatable."""
        self.rng = np.random.default_rng(seed)

    @abstractmethod
    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any] | None = None) -> Any:
        """The action for observation ``obs`` (``info`` is the env's last info dict, if any)."""

    @property
    def done(self) -> bool:
        """True when the agent believes there is nothing left to explore (planners say so)."""
        return False

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


class RandomAgent(Agent):
    """Uniformly random actions from the agent's own seeded generator (the env's RNG stays untouched)."""

    name = "random"

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any] | None = None) -> Any:
        space = self.action_space
        if isinstance(space, spaces.Discrete):
            return int(space.start + self.rng.integers(space.n))
        if isinstance(space, spaces.Box):
            return self.rng.uniform(space.low, space.high).astype(space.dtype)
        raise TypeError(f"RandomAgent supports Discrete and Box action spaces, got {space}")


class FunctionAgent(Agent):
    """A policy function as an agent: ``act(obs, info)`` calls ``policy(obs, info)``.

    The simplest agent of your own (``evaluate.py --agents my_policy.py:act``): the function gets the
    env's ``Dict`` observation and last info and returns an action. It keeps no state; a policy that
    needs some, or its own seeded randomness, is an :class:`Agent` subclass (``self.rng`` is
    reseeded with each episode's seed).

    :param env: the env (or a wrapper of it) the agent will act in.
    :param policy: ``policy(obs, info) -> action``.
    """

    def __init__(self, env: gym.Env, policy: Any) -> None:
        super().__init__(env)
        if not callable(policy):
            raise TypeError(f"policy must be a function policy(obs, info) -> action, got {policy!r}")
        self.policy = policy
        self.name = getattr(policy, "__name__", "function")

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any] | None = None) -> Any:
        return self.policy(obs, info)
