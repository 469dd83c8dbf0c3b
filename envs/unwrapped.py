"""The :class:`envs.ActiveMappingEnv` under any wrappers: what planners, drivers and agents are built on;
and :class:`RobotSeat`, one robot of a team as a planner sees it."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym

from envs.core.simulator import ShellAttributes, Simulator
from envs.env import ActiveMappingEnv
from envs.maps import MapFrame

__all__ = ["RobotSeat", "base_env", "planning_env"]


def base_env(env: object) -> ActiveMappingEnv:
    """The :class:`envs.ActiveMappingEnv` under any wrappers, or a TypeError naming what was given."""
    base = getattr(env, "unwrapped", env)
    if not isinstance(base, ActiveMappingEnv):
        raise TypeError(f"env must be an envs.ActiveMappingEnv or a wrapper of one, got {type(base).__name__}")
    return base


class RobotSeat(ShellAttributes):
    """One robot of a team (:class:`envs.multi.TeamEnv`) as a planner sees it: the team's settings
    and geometry (:class:`envs.core.ShellAttributes`), the robot's observation and action spaces and
    the map's frame. A planner made on a seat acts on that robot's observation
    (:meth:`envs.multi.TeamEnv.seat`).

    :param sim: the team's simulator.
    :param observation_space: the robot's observation space (a ``Dict`` with the single env's keys).
    :param action_space: the robot's action space.
    :param frame: where the current episode's map lies (called at each use).
    :param robot: the robot's index in the team.
    """

    def __init__(
        self,
        sim: Simulator,
        observation_space: gym.Space,
        action_space: gym.Space,
        frame: Callable[[], MapFrame],
        robot: int,
    ) -> None:
        self.sim, self.observation_space, self.action_space = sim, observation_space, action_space
        self._frame, self.robot = frame, robot

    @property
    def frame(self) -> MapFrame:
        """Where the episode's map lies in the observation and the world."""
        return self._frame()

    @property
    def unwrapped(self) -> RobotSeat:
        return self


def planning_env(env: object) -> ActiveMappingEnv | RobotSeat:
    """What a planner is built on: :func:`base_env`'s env, or a team's :class:`RobotSeat`."""
    if isinstance(env, RobotSeat):
        return env
    return base_env(env)  # refuses anything else, naming it
