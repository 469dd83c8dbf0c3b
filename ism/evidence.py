"""The evidence of a reading under a map: how well a map predicts held-out scans.

For a ray with cells ``1..n`` at occupancy ``p_k`` and a reading ``z``, the evidence is the
normaliser of Proposition 1: ``Z = sum_k b_k p_k f_k(z) + b_{n+1} f_{n+1}(z)`` with
``b_k = prod_{j<k} (1 - p_j)`` (docs: The model and its math, model.md): the probability density of a return (or the
probability of a max reading) that the map and the beam model predict, with every cell's
occupancy marginalised out. Maps built by different methods are compared by the mean ``log Z``
of readings they did not see, under one and the same beam model.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from ism.grid import OccupancyGrid
from ism.raycast import NO_STOP, ray_buffers, traverse
from ism.scan import Pose, prepare_scan
from ism.sensor import BeamModel, SensorParams, likelihood_into

__all__ = ["scan_log_evidence"]


@njit(cache=True)
def log_evidence_scan(
    prob_flat: np.ndarray,
    geometry: tuple,
    x_m: float,
    y_m: float,
    heading_rad: float,
    angles_rad: np.ndarray,
    ranges_m: np.ndarray,
    sensor_params: SensorParams,
    outside_prior: float,
    out: np.ndarray,
) -> None:
    """``out[r] = ln Z`` of ray ``r`` (NaN for a return closer than ``z_min``, ``-inf`` if impossible)."""
    z_min = sensor_params.z_min_m
    z_max = sensor_params.z_max_m
    outside = outside_prior > 0.0
    cells, entry, exit_ = ray_buffers(geometry, z_max, outside)
    m = cells.size
    lik = np.empty(m + 1, dtype=np.float64)
    for r in range(angles_rad.size):
        z = ranges_m[r]
        if z < z_min:
            out[r] = math.nan  # no beam-model density: the ray is left out, as in the updates
            continue
        n = traverse(
            x_m, y_m, heading_rad + angles_rad[r], z_max, geometry, NO_STOP, False, outside, cells, entry, exit_
        )
        likelihood_into(entry, n, z, sensor_params, lik)
        b = 1.0
        total = 0.0
        for k in range(n):
            c = cells[k]
            p = prob_flat[c] if c >= 0 else outside_prior
            total += b * p * lik[k]
            b *= 1.0 - p
        total += b * lik[n]
        out[r] = math.log(total) if total > 0.0 else -math.inf


def scan_log_evidence(
    grid: OccupancyGrid, pose: Pose, angles_rad: npt.ArrayLike, ranges_m: npt.ArrayLike, sensor: BeamModel
) -> np.ndarray:
    """Natural log of the evidence ``Z`` of every reading of one scan under ``grid`` (read only).

    A return's ``Z`` is a density (1/m), a max reading's a probability, as in the beam model.

    :param grid: the map; not modified.
    :param pose: sensor ``(x_m, y_m, heading_rad)``.
    :param angles_rad: ray angles relative to the heading.
    :param ranges_m: readings, interpreted as in :func:`ism.update_scan`.
    :param sensor: the beam model.
    :return: ``ln Z`` per ray; NaN for a return closer than ``z_min`` (not explained by the
        model, left out as the updates leave it out); ``-inf`` where the map makes the reading
        impossible. A ray that never meets the grid is scored as if nothing were in range, even
        with ``grid.outside_prior > 0`` (the updates skip such rays too); score scans taken from
        inside the grid.
    """
    inp = prepare_scan(grid, pose, angles_rad, ranges_m, sensor)
    out = np.empty(inp.angles_rad.size, dtype=np.float64)
    log_evidence_scan(*inp.scan_args(), sensor.kernel_params(), grid.outside_prior, out)
    return out
