"""Frontier exploration: nearest frontier (Yamauchi 1997) and the explore_lite utility.

Frontier cells are believed-free cells with an unknown 8-neighbour (thresholds in
:class:`envs.navigation.gridplan.PlanOptions`); they are grouped into 8-connected regions
(``scipy.ndimage.label``), and regions smaller than ``min_frontier_cells`` are ignored. A region
is a *target* when some reachable passable cell lies within ``target_reach_m`` of it (the robot
need not stand on the frontier: its sensor sees past it); the best such cell is the goal.

Cost of a region (lower is better), as in ROS explore_lite::

    cost = distance_weight * path_length_m - size_weight * region_cells * resolution_m

``distance_weight=1, size_weight=0`` is the nearest frontier; explore_lite's defaults are 3 and 1.
A goal is kept while a frontier cell still lies within ``target_reach_m`` of it. With a sensor that
does not see all around, the goal also has a heading: towards the region's centroid.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from agents.planning.planner import PlanningAgent
from envs.navigation.driver import Belief, Goal
from envs.navigation.frontiers import FrontierRegions, frontier_cells, frontier_regions, frontier_targets
from envs.navigation.gridplan import PlanOptions
from envs.unwrapped import RobotSeat
from ism._checks import check_finite_scalar

__all__ = ["FrontierAgent"]


class FrontierAgent(PlanningAgent):
    """Go to the frontier region of least cost (module docstring).

    :param env: the env (or a wrapper of it).
    :param distance_weight: weight of the path length (per metre).
    :param size_weight: weight of the region size (per metre of frontier, cells times resolution).
    :param options: planning settings (:class:`envs.navigation.gridplan.PlanOptions`).
    :param name: label for tables.
    """

    def __init__(
        self,
        env: gym.Env | RobotSeat,
        distance_weight: float = 1.0,
        size_weight: float = 0.0,
        options: PlanOptions | None = None,
        name: str | None = None,
    ) -> None:
        super().__init__(env, options)
        self.distance_weight = check_finite_scalar(distance_weight, "distance_weight", nonnegative=True)
        self.size_weight = check_finite_scalar(size_weight, "size_weight", nonnegative=True)
        self.name = name or ("frontier" if self.size_weight == 0.0 else "frontier-utility")
        self.regions: FrontierRegions | None = None

    @classmethod
    def explore_lite(cls, env: gym.Env, options: PlanOptions | None = None) -> FrontierAgent:
        """explore_lite's default weights: ``potential_scale`` 3, ``gain_scale`` 1."""
        return cls(env, distance_weight=3.0, size_weight=1.0, options=options, name="explore-lite")

    def _reach_cells(self) -> float:
        return self.options.target_reach_m / self.resolution_m

    def target_costs(self, belief: Belief, allowed: np.ndarray) -> tuple[np.ndarray, np.ndarray, FrontierRegions]:
        """Each frontier region's goal cell ``(k, 2)`` and cost (module docstring; inf where none is
        reachable), and the regions (also left in :attr:`regions`)."""
        self.regions = regions = frontier_regions(belief, self.options.min_frontier_cells)
        cells, dist = frontier_targets(belief, regions, allowed, self._reach_cells())
        cost = self.distance_weight * dist - self.size_weight * regions.sizes * self.resolution_m
        cost[~np.isfinite(dist)] = np.inf
        return cells, cost, regions

    def choose_goal(self, belief: Belief, allowed: np.ndarray) -> Goal | None:
        cells, cost, regions = self.target_costs(belief, allowed)
        if cost.size == 0 or not np.isfinite(cost.min()):
            return None
        i = int(np.argmin(cost))
        cell = (int(cells[i, 0]), int(cells[i, 1]))
        heading = None
        if not self.full_view:  # a narrow field of view must face the frontier on arrival
            cy, cx = regions.centroids[i]
            heading = math.atan2(cy - cell[0], cx - cell[1]) if (cy, cx) != cell else None
        return Goal(cell=cell, heading_rad=heading, value=float(-cost[i]))

    def goal_is_useful(self, belief: Belief, goal: Goal) -> bool:
        reach = self._reach_cells()
        r, (r0, c0) = int(np.ceil(reach)), goal.cell
        rows, cols = np.nonzero(frontier_cells(belief)[max(r0 - r, 0) : r0 + r + 1, max(c0 - r, 0) : c0 + r + 1])
        if rows.size == 0:
            return False
        d2 = (rows + max(r0 - r, 0) - r0) ** 2 + (cols + max(c0 - r, 0) - c0) ** 2
        return bool(d2.min() <= reach**2)
