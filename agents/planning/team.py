"""Planners for a team of robots on one map (:mod:`envs.multi`): one single-robot planner per robot,
on the robot's own observation, uncoordinated or coordinated.

:class:`TeamPlanner` holds a planner per robot (made on :meth:`envs.multi.TeamEnv.seat`) and
turns the team's observations into the team's actions, robot by robot in robot order. Every
planner keeps its own body memory and livelock guard. A teammate is no wall: the navigation
keeps a body and its clearance from the teammates the robot knows where they are, for each plan
alone (:meth:`envs.navigation.driver.Navigator.read_belief`), and a move a teammate stopped
(``info["blocked_by_teammate"]``) is not remembered as a bump.

- ``frontier``, ``infogain`` (:func:`uncoordinated`): each robot runs the single-robot planner on
  its map as if it were alone.
- ``frontier-coord`` (:class:`CoordinatedFrontierAgent`): Burgard et al.'s utility discount. A
  robot choosing a frontier target sees each target's utility lowered near the targets its
  teammates are going to, by the chance that a teammate's view covers it, ``P(d) = max(0, 1 - d /
  z_max)`` summed over the teammates' goals (Burgard, Moors, Stachniss, Schneider, "Coordinated
  multi-robot exploration", IEEE T-RO 2005). The assignment rule is greedy sequential: robots
  choose in robot order, each against the goals the robots before it hold (and those kept from
  earlier steps). The discount enters the frontier cost in metres, ``overlap_weight_m`` per unit
  of lost utility (by default ``z_max``: a target a teammate will see whole costs as much as a
  detour of one sensor range).
- ``infogain-coord`` (:class:`CoordinatedInfoGainAgent`): robots choose in turn, each candidate's
  exact expected gain computed on the belief updated by the expected scans of the views the
  teammates are going to (:func:`envs.navigation.lookahead.scan_into`), against the same travel
  discount as the single planner.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from agents.base import Agent
from agents.planning.frontier import FrontierAgent
from agents.planning.infogain import InfoGainAgent
from envs.navigation.driver import Belief
from envs.navigation.lookahead import scan_into
from envs.unwrapped import RobotSeat
from ism._checks import check_finite_scalar

__all__ = ["TEAM_PLANNERS", "CoordinatedFrontierAgent", "CoordinatedInfoGainAgent", "TeamPlanner", "make_team_planner"]

#: A teammate's goal as a planner sees it: its cell ``(row, col)`` and its heading (None: any).
TeammateGoal = tuple[tuple[int, int], float | None]


class TeamPlanner:
    """A team's policy: one planner per robot, acting on each robot's observation in robot order.

    :param team: the team env (:class:`envs.multi.TeamEnv`, or a wrapper whose ``unwrapped`` is one).
    :param make: makes robot ``r``'s planner from its seat and a callable giving the goals of its
        teammates at the moment it is called (``make(seat, teammates_goals)``).
    :param name: label for tables.
    """

    def __init__(
        self, team: Any, make: Callable[[RobotSeat, Callable[[], list[TeammateGoal]]], Agent], name: str
    ) -> None:
        base = getattr(team, "unwrapped", team)
        if not hasattr(base, "seat") or not hasattr(base, "possible_agents"):
            raise TypeError(f"team must be an envs.multi.TeamEnv (parallel_env(...)), got {type(team).__name__}")
        self.name = name
        self.agents: list[str] = list(base.possible_agents)
        self.planners: list[Agent] = []
        for r, agent in enumerate(self.agents):
            self.planners.append(make(base.seat(agent), self._goals_but(r)))

    def _goals_but(self, r: int) -> Callable[[], list[TeammateGoal]]:
        def goals() -> list[TeammateGoal]:
            out = []
            for q, planner in enumerate(self.planners):
                goal = getattr(planner, "goal", None)
                if q != r and goal is not None:
                    out.append((goal.cell, goal.heading_rad))
            return out

        return goals

    def reset(self, seed: int | None = None) -> None:
        """Forget the last episode; robot 0's planner takes ``seed`` as a single agent would, the
        others seeds derived from it."""
        for r, planner in enumerate(self.planners):
            own = seed if seed is None or r == 0 else int(np.random.SeedSequence([seed, r]).generate_state(1)[0])
            planner.reset(seed=own)

    def act(
        self, observations: dict[str, dict[str, np.ndarray]], infos: dict[str, dict[str, Any]] | None = None
    ) -> dict:
        """Every live robot's action (the robots of ``observations``), chosen in robot order."""
        actions = {}
        for r, agent in enumerate(self.agents):
            if agent not in observations:
                continue
            info = None if infos is None else infos.get(agent)
            if info is not None and info.get("blocked_by_teammate"):
                info = {**info, "collided": False}  # a teammate moves on: not a wall to remember
            actions[agent] = self.planners[r].act(observations[agent], info)
        return actions

    @property
    def done(self) -> bool:
        """Whether every robot's planner has nothing left to do."""
        return all(planner.done for planner in self.planners)

    def __repr__(self) -> str:
        return f"TeamPlanner({self.name!r}, {len(self.planners)} robots)"


class CoordinatedFrontierAgent(FrontierAgent):
    """A frontier planner that discounts targets near its teammates' goals (the module's docstring).

    :param env: the robot's seat (:meth:`envs.multi.TeamEnv.seat`).
    :param teammates_goals: gives the teammates' current goals.
    :param overlap_weight_m: metres of cost per unit of utility lost to teammates; None: the
        sensor's ``z_max``.
    :param kwargs: :class:`agents.FrontierAgent`'s.
    """

    def __init__(
        self,
        env: Any,
        teammates_goals: Callable[[], list[TeammateGoal]],
        overlap_weight_m: float | None = None,
        **kwargs: Any,
    ) -> None:
        kwargs.setdefault("name", "frontier-coord")
        super().__init__(env, **kwargs)
        self.teammates_goals = teammates_goals
        self.view_range_m = self.env.config.sensor.z_max_m
        weight = self.view_range_m if overlap_weight_m is None else overlap_weight_m
        self.overlap_weight_m = check_finite_scalar(weight, "overlap_weight_m", nonnegative=True)

    def target_costs(self, belief: Belief, allowed: np.ndarray) -> tuple[np.ndarray, np.ndarray, Any]:
        cells, cost, regions = super().target_costs(belief, allowed)
        goals = self.teammates_goals()
        if goals and len(cells):
            taken = np.array([cell for cell, _ in goals], dtype=np.float64)
            d_m = np.hypot(*(cells[:, None, :] - taken[None, :, :]).transpose(2, 0, 1)) * self.resolution_m
            lost = np.clip(1.0 - d_m / self.view_range_m, 0.0, None).sum(axis=1)
            cost = cost + self.overlap_weight_m * lost
        return cells, cost, regions


class CoordinatedInfoGainAgent(InfoGainAgent):
    """An information-gain planner whose gains are those left after its teammates' views (the
    module's docstring).

    :param env: the robot's seat (:meth:`envs.multi.TeamEnv.seat`).
    :param teammates_goals: gives the teammates' current goals.
    :param kwargs: :class:`agents.InfoGainAgent`'s.
    """

    def __init__(self, env: Any, teammates_goals: Callable[[], list[TeammateGoal]], **kwargs: Any) -> None:
        kwargs.setdefault("name", "infogain-coord")
        super().__init__(env, **kwargs)
        self.teammates_goals = teammates_goals

    def view_gains(self, belief: Belief, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        goals = self.teammates_goals()
        if not goals:
            return super().view_gains(belief, cells)
        grid = self._load(belief)
        # The observation's float32 can round a clamped cell past the clamps the update demands.
        np.clip(grid.prob, grid.p_min, grid.p_max, out=grid.prob)
        for cell, heading in goals:
            scan_into(self, grid, np.asarray(cell), 0.0 if heading is None else heading)
        return self.gains_on(grid, cells)


def uncoordinated(kind: type[Agent]) -> Callable[[RobotSeat, Callable[[], list[TeammateGoal]]], Agent]:
    """A robot's planner that ignores its teammates' goals."""

    def make(seat: RobotSeat, _goals: Callable[[], list[TeammateGoal]]) -> Agent:
        return kind(seat)

    return make


#: The team planners by name, as ``make`` of :class:`TeamPlanner`.
TEAM_PLANNERS: dict[str, Callable[[RobotSeat, Callable[[], list[TeammateGoal]]], Agent]] = {
    "frontier": uncoordinated(FrontierAgent),
    "infogain": uncoordinated(InfoGainAgent),
    "frontier-coord": lambda seat, goals: CoordinatedFrontierAgent(seat, goals),
    "infogain-coord": lambda seat, goals: CoordinatedInfoGainAgent(seat, goals),
}


def make_team_planner(name: str, team: Any) -> TeamPlanner:
    """The team planner ``name`` (:data:`TEAM_PLANNERS`) for ``team``."""
    if name not in TEAM_PLANNERS:
        raise ValueError(f"name must be one of {sorted(TEAM_PLANNERS)}, got {name!r}")
    return TeamPlanner(team, TEAM_PLANNERS[name], name)
