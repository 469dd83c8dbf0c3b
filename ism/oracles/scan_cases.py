"""The benchmark's scan cases in plain NumPy: a square map of rooms and one sampled lidar scan
from inside it, with its count of ray-cells (what ``scripts/benchmark.py`` times every update
method on, :mod:`agents.benchmark.scans`, beside the plain-NumPy update of :mod:`~ism.oracles.reference`).

Seeded and deterministic: the same ``(cells, n_rays, seed)`` gives the same map, pose and readings.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ism.grid import OccupancyGrid
from ism.raycast import cast_ranges, traverse_ray
from ism.sensor import lidar

__all__ = ["rooms_truth", "scan_case"]


def rooms_truth(cells: int, seed: int) -> np.ndarray:
    """A square map with outer walls and a few inner walls with doors, as a boolean array."""
    rng = np.random.default_rng(seed)
    occ = np.zeros((cells, cells), dtype=bool)
    occ[[0, -1], :] = True
    occ[:, [0, -1]] = True
    for _ in range(4):
        k = int(rng.integers(cells // 8, cells - cells // 8))
        door = int(rng.integers(2, cells - cells // 6))
        if rng.random() < 0.5:
            occ[k, :] = True
            occ[k, door : door + cells // 8] = False
        else:
            occ[:, k] = True
            occ[door : door + cells // 8, k] = False
    return occ


def scan_case(cells: int, n_rays: int, seed: int = 0) -> dict[str, Any]:
    """A grid, a sensor at its centre whose rays reach the walls, and one sampled scan.

    :return: ``grid`` (at the prior), ``sensor``, ``pose``, ``angles``, ``readings`` and ``ray_cells``
        (the cells the rays cross beyond the sensor's minimum range).
    """
    res = 0.05
    side = cells * res
    sensor = lidar(n_rays=n_rays, max_range_m=0.5 * side * math.sqrt(2.0))
    # The first author's map prior; the outer walls close the world, so nothing lies outside the grid.
    grid = OccupancyGrid((cells, cells), res, prior=0.1, outside_prior=0.0)
    truth = rooms_truth(cells, seed)
    rng = np.random.default_rng(seed)
    free = np.argwhere(~truth[cells // 4 : -cells // 4, cells // 4 : -cells // 4]) + cells // 4
    r, c = free[rng.integers(len(free))]
    pose = ((c + 0.37) * res, (r + 0.61) * res, 0.3)
    angles = sensor.angles()
    readings = sensor.sample(cast_ranges(truth, grid, pose, angles, sensor.z_max_m), rng)
    ray_cells = 0
    for a in angles:
        ray = traverse_ray(grid, pose[0], pose[1], pose[2] + a, sensor.z_max_m)
        ray_cells += int(np.count_nonzero(ray.entry_m >= sensor.z_min_m))
    return dict(grid=grid, sensor=sensor, pose=pose, angles=angles, readings=readings, ray_cells=ray_cells)
