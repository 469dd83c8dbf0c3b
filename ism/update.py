"""One entry point for every scan-update method, so envs and scripts switch models by name."""

from __future__ import annotations

from collections.abc import Callable

import numpy.typing as npt

from ism.approx import approx_update, logodds_update
from ism.exact import sequential_update, synergistic_update
from ism.grid import OccupancyGrid
from ism.scan import Pose, ScanUpdate
from ism.sensor import BeamModel

__all__ = ["METHODS", "update_scan", "update_scan_cells"]

#: Method name -> update function; "exact" is the synergistic scan ISM (eqs. 10-15).
METHODS: dict[str, Callable[..., ScanUpdate]] = {
    "exact": synergistic_update,
    "sequential": sequential_update,
    "logodds": logodds_update,
    "approx": approx_update,
}


def update_scan_cells(
    grid: OccupancyGrid,
    pose: Pose,
    angles_rad: npt.ArrayLike,
    ranges_m: npt.ArrayLike,
    sensor: BeamModel,
    method: str = "exact",
    **options,
) -> ScanUpdate:
    """Like :func:`update_scan`, returning the entropy change and the flat indices of the touched cells."""
    try:
        fn = METHODS[method]
    except (KeyError, TypeError):
        raise ValueError(f"method must be one of {sorted(METHODS)}, got {method!r}") from None
    return fn(grid, pose, angles_rad, ranges_m, sensor, **options)


def update_scan(
    grid: OccupancyGrid,
    pose: Pose,
    angles_rad: npt.ArrayLike,
    ranges_m: npt.ArrayLike,
    sensor: BeamModel,
    method: str = "exact",
    **options,
) -> float:
    """Update ``grid`` in place with one scan; return the entropy change in bits.

    :param grid: the occupancy grid.
    :param pose: sensor pose ``(x_m, y_m, heading_rad)`` in world coordinates.
    :param angles_rad: ray angles relative to the heading, shape ``(n_rays,)``.
    :param ranges_m: one reading per ray; NaN, inf, readings ``>= z_max`` and the sensor's
        ``no_return`` code are max readings; negative readings are rejected.
    :param sensor: the beam model that interprets the readings.
    :param method: ``"exact"`` (synergistic exact ISM, default), ``"sequential"`` (exact, ray by
        ray), ``"logodds"`` (Thrun et al. Table 9.2) or ``"approx"`` (the paper's baseline).
    :param options: method parameters, e.g. ``p_hit`` for ``"logodds"`` or ``k, s`` for ``"approx"``.
    :return: entropy after minus entropy before, in bits (negative when information is gained).
    """
    return update_scan_cells(grid, pose, angles_rad, ranges_m, sensor, method, **options).entropy_change_bits
