"""The voxel update's figures: a depth image's exact update in a seeded room of voxels, per scan
and per ray-voxel, beside the 2-D exact update's ns per ray-cell of the same run
(:func:`scan3d_figures`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

import ism
from ism.paper1d import best_time

__all__ = ["IMAGE", "room_truth3d", "scan3d_figures", "scan_case3d", "time_scan3d"]

#: The depth image the figures are measured on: the issue's 64 x 48 Kinect image.
IMAGE = (64, 48)


def room_truth3d(cells: int, layers: int, res: float, seed: int) -> np.ndarray:
    """A room of ``layers`` x ``cells`` x ``cells`` voxels of side ``res``: walls, floor and
    ceiling, and a table (a top on four legs) and a shelf drawn from ``seed``, as a bool array."""
    rng = np.random.default_rng(seed)
    occ = np.zeros((layers, cells, cells), dtype=bool)
    occ[[0, -1]] = True
    occ[:, [0, -1], :] = True
    occ[:, :, [0, -1]] = True
    top = max(2, round(0.75 / res))  # a table top at 75 cm
    r0, c0 = (int(v) for v in rng.integers(cells // 5, cells // 2, 2))
    side = max(3, cells // 4)
    occ[top, r0 : r0 + side, c0 : c0 + side] = True
    for r, c in ((r0, c0), (r0, c0 + side - 1), (r0 + side - 1, c0), (r0 + side - 1, c0 + side - 1)):
        occ[1:top, r, c] = True
    shelf = int(rng.integers(cells // 2, cells - 3))
    occ[1 : layers - 2, shelf : shelf + 2, 1 : cells // 3] = True
    return occ


def scan_case3d(
    cells: int = 64, layers: int = 48, width: int = IMAGE[0], height: int = IMAGE[1], seed: int = 0
) -> dict[str, Any]:
    """A voxel grid at the prior, a Kinect looking down into the room from its middle, and one
    sampled depth image.

    :return: ``grid``, ``camera``, ``start`` (the camera's position), ``directions``, ``readings``
        and ``ray_cells`` (the voxels the rays cross beyond the camera's minimum range).
    """
    res = 0.05
    grid = ism.OccupancyGrid3D((layers, cells, cells), res, prior=0.1)
    truth = room_truth3d(cells, layers, res, seed)
    camera = ism.kinect_depth(width, height)
    rng = np.random.default_rng(seed)
    side = cells * res
    pose = (0.5 * side, 0.5 * side, 1.2, 0.0, 0.35, float(rng.uniform(-math.pi, math.pi)))
    directions = camera.directions(pose)
    first = ism.cast_ranges3d(truth, grid, pose[:3], directions, camera.beam.z_max_m)
    readings = camera.beam.sample(first, rng)
    ray_cells = 0
    for d in directions:
        ray = ism.traverse_ray3d(grid, pose[:3], d, camera.beam.z_max_m)
        ray_cells += int(np.count_nonzero(ray.entry_m >= camera.beam.z_min_m))
    return dict(grid=grid, camera=camera, start=pose[:3], directions=directions, readings=readings, ray_cells=ray_cells)


def time_scan3d(case: dict, min_seconds: float, repeats: int) -> float:
    """Seconds per exact update of the case's depth image; every call starts from the same map."""
    grid = case["grid"].copy()
    start = grid.prob.copy()
    args = (case["start"], case["directions"], case["readings"], case["camera"].beam)

    def restore() -> None:
        np.copyto(grid.prob, start)

    def update() -> None:
        restore()
        ism.update_scan3d(grid, *args)

    return best_time(update, min_seconds, repeats) - best_time(restore, min_seconds, repeats)


def scan3d_figures(results: dict) -> dict:
    """The voxel figures from ``scan3d`` (``seconds`` per depth image, its ``ray_cells``) and the
    2-D ``exact_ns_per_ray_cell_128``: ns per ray-voxel, its ratio to the 2-D figure (the issue's
    goal: at most 1.5) and milliseconds per depth image."""
    seconds, ray_cells = results["scan3d"]["seconds"], results["scan3d"]["ray_cells"]
    ns = seconds * 1e9 / ray_cells
    return {
        "exact3d_ns_per_ray_cell": ns,
        "exact3d_over_2d": ns / results["exact_ns_per_ray_cell_128"],
        "depth_image_update_ms_64x48": seconds * 1e3,
    }
