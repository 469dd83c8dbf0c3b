"""Expected information gain of a depth image before it is taken, on a voxel grid.

:mod:`ism.gain`'s gain is a sum over rays of a per-ray quantity, each ray's computed from its
cells in order (:func:`ism.gain.ray_gain_exact`, :func:`ism.gain.ray_gain_banded`); here the rays
are a camera's, listed by the voxel traversal (:func:`ism.raycast3d.traverse3d`), and the per-ray
kernels are the 2-D ones. A grid of one layer with level rays gives the 2-D gains (tested).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

from ism.gain import BAND_TOLERANCE, _band_m, _check_method, gain_work, traversed_ray_gain
from ism.grid3d import OccupancyGrid3D, check_voxel_grid
from ism.raycast3d import NO_STOP, check_directions, traverse3d, voxel_buffers
from ism.sensor import BeamModel, SensorParams

__all__ = ["scan_gains3d"]


@njit(cache=True)
def scan_gain3d_kernel(
    prob_flat: np.ndarray,
    geometry: tuple,
    starts: np.ndarray,
    directions: np.ndarray,
    params: SensorParams,
    outside_prior: float,
    banded: bool,
    band_m: float,
    tolerance: float,
    gains: np.ndarray,
    bounds: np.ndarray,
) -> None:
    """The gain of the rays ``directions[i]`` ``(R, 3)`` from ``starts[i]`` for every view ``i``."""
    outside = outside_prior > 0.0
    cells, entry, exit_ = voxel_buffers(geometry, params.z_max_m, outside)
    scratch = gain_work(cells.size)
    for i in range(starts.shape[0]):
        g_sum = 0.0
        b_sum = 0.0
        x, y, z = starts[i, 0], starts[i, 1], starts[i, 2]
        for r in range(directions.shape[1]):
            d = directions[i, r]
            n = traverse3d(x, y, z, d[0], d[1], d[2], params.z_max_m, geometry, NO_STOP, False, outside, cells,
                           entry, exit_)  # fmt: skip
            if n == 0:
                continue
            g, bnd = traversed_ray_gain(prob_flat, cells, entry, exit_, n, params, outside_prior, banded, band_m,
                                        tolerance, scratch)  # fmt: skip
            g_sum += g
            b_sum += bnd
        gains[i] = g_sum
        bounds[i] = b_sum


def scan_gains3d(
    grid: OccupancyGrid3D, starts_m: npt.ArrayLike, directions: npt.ArrayLike, sensor: BeamModel, method: str = "banded"
) -> tuple[np.ndarray, np.ndarray]:
    """Expected information gain of a depth image from each of several candidate views, on the map as it is.

    :param grid: the voxel map (read only).
    :param starts_m: ``(N, 3)`` camera positions.
    :param directions: ``(N, R, 3)`` each view's unit ray directions in the world
        (:meth:`ism.camera.DepthCamera.directions` of each pose).
    :param sensor: the beam model of every ray.
    :param method: ``"exact"`` or ``"banded"`` (:mod:`ism.gain`).
    :return: ``(gains_bits, bounds_bits)``, each ``(N,)``.
    """
    check_voxel_grid(grid)
    if not isinstance(sensor, BeamModel):
        raise TypeError(f"sensor must be an ism.BeamModel, got {type(sensor).__name__}")
    banded = _check_method(method, sensor)
    starts = np.ascontiguousarray(starts_m, dtype=np.float64)
    if starts.ndim != 2 or starts.shape[1] != 3 or not np.all(np.isfinite(starts)):
        raise ValueError(f"starts_m must be a finite (N, 3) array of positions, got shape {starts.shape}")
    dirs = np.ascontiguousarray(directions, dtype=np.float64)
    if dirs.ndim != 3 or dirs.shape[0] != starts.shape[0] or dirs.shape[2] != 3:
        raise ValueError(f"directions must be a finite (N, R, 3) array, N = {starts.shape[0]}, got shape {dirs.shape}")
    check_directions(dirs.reshape(-1, 3))  # every view's rays: finite unit vectors
    gains = np.empty(starts.shape[0])
    bounds = np.empty(starts.shape[0])
    scan_gain3d_kernel(grid.prob.reshape(-1), grid.geometry(), starts, dirs, sensor.kernel_params(),
                       grid.outside_prior, banded, _band_m(sensor), BAND_TOLERANCE, gains, bounds)  # fmt: skip
    return gains, bounds
