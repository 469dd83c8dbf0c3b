"""Frontier exploration: nearest frontier (Yamauchi 1997) and the explore_lite utility.

Frontier cells are believed-free cells with an unknown 8-neighbour (thresholds in
:class:`agents.gridplan.PlanOptions`); they are grouped into 8-connected regions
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
from typing import NamedTuple

import gymnasium as gym
import numpy as np
from scipy import ndimage

from agents.gridplan import PlanOptions
from agents.planner import Belief, Goal, PlanningAgent, frontier_cells
from ism._checks import check_finite_scalar

__all__ = ["FrontierAgent", "FrontierRegions", "frontier_regions", "frontier_targets"]

_EIGHT = np.ones((3, 3), dtype=bool)


class FrontierRegions(NamedTuple):
    """Frontier cells grouped into regions.

    :param labels: int ``(rows, cols)``, 0 off the frontier, region ``i`` labelled ``i``.
    :param sizes: cells per region (``sizes[i - 1]`` for label ``i``).
    :param centroids: ``(row, col)`` mean cell of each region, float, shape ``(n, 2)``.
    """

    labels: np.ndarray
    sizes: np.ndarray
    centroids: np.ndarray


def frontier_regions(belief: Belief, min_cells: int = 1) -> FrontierRegions:
    """The frontier of ``belief`` grouped into 8-connected regions of at least ``min_cells`` cells."""
    labels, n = ndimage.label(frontier_cells(belief), structure=_EIGHT)
    if n == 0:
        return FrontierRegions(labels, np.zeros(0, dtype=np.int64), np.zeros((0, 2)))
    sizes = np.bincount(labels.ravel(), minlength=n + 1)[1:]
    keep = np.flatnonzero(sizes >= min_cells) + 1
    relabel = np.zeros(n + 1, dtype=labels.dtype)
    relabel[keep] = np.arange(1, keep.size + 1)
    labels = relabel[labels]
    if keep.size == 0:
        return FrontierRegions(labels, np.zeros(0, dtype=np.int64), np.zeros((0, 2)))
    index = np.arange(1, keep.size + 1)
    centroids = np.array(ndimage.center_of_mass(np.ones_like(labels), labels, index), dtype=np.float64)
    return FrontierRegions(labels, sizes[keep - 1].astype(np.int64), centroids.reshape(-1, 2))


def frontier_targets(
    belief: Belief, regions: FrontierRegions, allowed: np.ndarray, reach_cells: float
) -> tuple[np.ndarray, np.ndarray]:
    """For each region, the allowed cell within ``reach_cells`` of it with the shortest path.

    :return: ``(cells, dist_m)``: ``cells`` int ``(n, 2)`` (``-1`` rows for regions no allowed cell
        can see), ``dist_m`` the path lengths (``inf`` for those).
    """
    n = regions.sizes.size
    cells = np.full((n, 2), -1, dtype=np.int64)
    dist = np.full(n, np.inf)
    if n == 0:
        return cells, dist
    # The nearest frontier cell of every cell, and how far it is.
    gap, (near_r, near_c) = ndimage.distance_transform_edt(regions.labels == 0, return_indices=True)
    owner = regions.labels[near_r, near_c]
    ok = allowed & (gap <= reach_cells) & (owner > 0)
    if not ok.any():
        return cells, dist
    flat = np.flatnonzero(ok)
    d = belief.dist_m.ravel()[flat]
    lab = owner.ravel()[flat]
    order = np.lexsort((d, lab))  # by region, then by path length
    first = np.ones(order.size, dtype=bool)
    first[1:] = lab[order][1:] != lab[order][:-1]
    best = order[first]
    regions_hit = lab[best] - 1
    cells[regions_hit] = np.stack(np.unravel_index(flat[best], belief.dist_m.shape), axis=1)
    dist[regions_hit] = d[best]
    return cells, dist


class FrontierAgent(PlanningAgent):
    """Go to the frontier region of least cost (module docstring).

    :param env: the env (or a wrapper of it).
    :param distance_weight: weight of the path length (per metre).
    :param size_weight: weight of the region size (per metre of frontier, cells times resolution).
    :param options: planning settings (:class:`agents.gridplan.PlanOptions`).
    :param name: label for tables.
    """

    def __init__(
        self,
        env: gym.Env,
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

    def choose_goal(self, belief: Belief, allowed: np.ndarray) -> Goal | None:
        self.regions = regions = frontier_regions(belief, self.options.min_frontier_cells)
        cells, dist = frontier_targets(belief, regions, allowed, self._reach_cells())
        cost = self.distance_weight * dist - self.size_weight * regions.sizes * self.resolution_m
        cost[~np.isfinite(dist)] = np.inf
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
