"""The frontier of a belief: believed-free cells with an unknown 8-neighbour, grouped into regions.

Frontier cells are believed-free cells with an unknown 8-neighbour (thresholds in
:class:`envs.navigation.gridplan.PlanOptions`); they are grouped into 8-connected regions
(``scipy.ndimage.label``). A region is a *target* when some reachable passable cell lies within a
reach of it (the robot need not stand on the frontier: its sensor sees past it); the nearest such
cell is where the robot goes to see it. The frontier planners (:mod:`agents.planning`) and the view
candidates (:mod:`envs.navigation.candidates`) both start from these regions.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy import ndimage

from envs.navigation.driver import Belief

__all__ = ["FrontierRegions", "frontier_cells", "frontier_regions", "frontier_targets"]


def frontier_cells(belief: Belief) -> np.ndarray:
    """Believed-free cells with an unknown 8-neighbour (Yamauchi 1997)."""
    near_unknown = ndimage.binary_dilation(belief.unknown, structure=np.ones((3, 3), dtype=bool))
    return belief.free & near_unknown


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
