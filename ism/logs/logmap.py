"""Mapping a recorded laser log (a CARMEN log or a ROS bag) with any scan-update method, and scoring
maps on held-out scans."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ism._checks import check_finite_scalar, check_positive_int
from ism.evidence import scan_log_evidence
from ism.grid import OccupancyGrid
from ism.logs.bags import is_bag, read_bag
from ism.logs.carmen import LaserLog, read_carmen
from ism.sensor import BeamModel, lidar
from ism.update import METHODS, update_scan

__all__ = [
    "LogMapResult",
    "grid_for_log",
    "heldout_log_likelihood",
    "log_sensor",
    "map_log",
    "read_log",
    "sensor_for_log",
    "z_max_for_log",
    "split_scans",
]


def read_log(path, no_return_m: float | None = 50.0, **bag_options) -> LaserLog:
    """A laser log: a ROS bag (:func:`ism.logs.bags.read_bag`, given ``bag_options``) or a CARMEN log
    (:func:`ism.logs.carmen.read_carmen`), told apart by the path (:func:`ism.logs.bags.is_bag`).

    :param no_return_m: a CARMEN log's no-return code (a bag's messages state their own limits).
    :param bag_options: ``scan_topic``, ``odom_topic``, ``base_frame``, ``laser_frame``,
        ``fixed_frame``; those that are None are left at :func:`~ism.logs.bags.read_bag`'s defaults.
    :raises ValueError: for a bad log, or bag options given with a CARMEN log.
    """
    given = {k: v for k, v in bag_options.items() if v is not None}
    if is_bag(path):
        return read_bag(path, **given)
    if given:
        raise ValueError(
            f"{', '.join(sorted(given))} apply to ROS bags only (a .bag, .db3 or .mcap file or a ROS 2 bag "
            f"folder); {str(path)!r} is read as a CARMEN log"
        )
    return read_carmen(path, no_return_m=no_return_m)


def log_sensor(bearings_rad: np.ndarray, max_range_m: float = 30.0, **overrides) -> BeamModel:
    """The beam model for the SICK scanners of the Radish logs, with GMapping-corrected poses.

    ``sigma`` is 5 cm: the scanner's own noise is about 1 cm, but the corrected poses are good to
    a few centimetres (Kuemmerle et al. 2009 report a median of 4.5 cm on Intel) and the cells
    are 5 cm. People and furniture legs give short readings (``w_short = 0.1``, rate 0.5 / m);
    dark or glass surfaces give no return in about 2 % of the beams that hit something. Returns
    beyond ``max_range_m`` (30 m; the Intel log has none above 26 m) count as max readings.
    """
    span = float(np.max(bearings_rad) - np.min(bearings_rad)) if len(bearings_rad) > 1 else 0.0
    params = dict(w_hit=0.8, sigma_a_m=0.05, w_short=0.1, lambda_short_per_m=0.5, w_max=0.02, q_max=0.98)
    return lidar(len(bearings_rad), max(span, 1e-6), max_range_m, **{**params, "name": "sick-lms", **overrides})


#: The z_max of a log that states no maximum range (a CARMEN log), as :func:`log_sensor` takes it.
LOG_Z_MAX_M = 30.0
#: A stated ``range_max`` beyond this many times a log's largest return is a no-return code, not the reach.
FAR_BEYOND_RETURNS = 1.5


def z_max_for_log(log: LaserLog, max_range_m: float | None = None) -> tuple[float, str]:
    """The ``z_max`` that :func:`sensor_for_log` maps ``log`` with, and where it comes from.

    ``max_range_m`` where given; else a log's default, :data:`LOG_Z_MAX_M`, where it states no
    maximum (a CARMEN log); else the bag's ``range_max``, unless that lies beyond
    :data:`FAR_BEYOND_RETURNS` times every return the bag holds. Such a ``range_max`` is a driver's
    no-return code, not the sensor's reach (a bag made from the Intel log states 81.83 m, where no
    return lies beyond 26 m); mapping with it would clear every no-return ray 80 m long. The bag
    is then mapped as a log is, with :data:`LOG_Z_MAX_M` (at most its ``range_max``), so a bag and
    the log it was made from give the same maps."""
    if max_range_m is not None:
        return float(max_range_m), "--max-range-m"
    if log.range_max_m is None:
        return LOG_Z_MAX_M, "a log's default"
    returns = log.ranges_m[np.isfinite(log.ranges_m)]
    largest = float(returns.max()) if returns.size else 0.0
    if log.range_max_m > FAR_BEYOND_RETURNS * largest:
        return min(LOG_Z_MAX_M, float(log.range_max_m)), (
            f"a log's default: the bag's range_max {log.range_max_m:g} m lies beyond {FAR_BEYOND_RETURNS:g} times "
            f"its largest return, {largest:.2f} m, so it is a no-return code (--max-range-m sets z_max)"
        )
    return float(log.range_max_m), "the bag's range_max"


def sensor_for_log(log: LaserLog, max_range_m: float | None = None, **overrides) -> BeamModel:
    """:func:`log_sensor` for ``log``: ``z_max`` from :func:`z_max_for_log`; ``z_min`` the log's
    ``range_min_m`` where it states one."""
    z_max, _ = z_max_for_log(log, max_range_m)
    if log.range_min_m is not None:
        overrides = {"z_min_m": log.range_min_m, **overrides}
    return log_sensor(log.bearings_rad, max_range_m=z_max, **overrides)


def grid_for_log(
    log: LaserLog, resolution_m: float, sensor: BeamModel, prior: float = 0.1, margin_m: float = 1.0
) -> OccupancyGrid:
    """A blank grid that holds every pose and every return endpoint, plus ``margin_m``."""
    resolution_m = check_finite_scalar(resolution_m, "resolution_m", positive=True)
    x, y, th = log.poses[:, 0:1], log.poses[:, 1:2], log.poses[:, 2:3]
    r = log.ranges_m
    ok = np.isfinite(r) & (r < sensor.z_max_m)
    a = th + log.bearings_rad[None, :]
    ex, ey = (x + r * np.cos(a))[ok], (y + r * np.sin(a))[ok]
    xs, ys = np.concatenate([log.poses[:, 0], ex]), np.concatenate([log.poses[:, 1], ey])
    x0, y0 = xs.min() - margin_m, ys.min() - margin_m
    cols = math.ceil((xs.max() + margin_m - x0) / resolution_m)
    rows = math.ceil((ys.max() + margin_m - y0) / resolution_m)
    return OccupancyGrid((rows, cols), resolution_m, (x0, y0), prior=prior)


def split_scans(n_scans: int, heldout_every: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the scans to map and to hold out: every ``heldout_every``-th scan (0-based k-1, 2k-1, ...)."""
    idx = np.arange(n_scans)
    if heldout_every is None:
        return idx, idx[:0]
    k = check_positive_int(heldout_every, "heldout_every")
    if k < 2:
        raise ValueError(f"heldout_every must be >= 2 (1 would hold out every scan), got {k}")
    held = (idx + 1) % k == 0
    return idx[~held], idx[held]


@dataclass(frozen=True)
class LogMapResult:
    """One method's map of a log.

    :param grid: the finished map.
    :param method: the scan-update method.
    :param n_scans_mapped: scans fused into the map.
    :param seconds: wall time of the updates alone.
    """

    grid: OccupancyGrid
    method: str
    n_scans_mapped: int
    seconds: float


def map_log(
    log: LaserLog,
    method: str,
    grid: OccupancyGrid,
    sensor: BeamModel,
    scans: np.ndarray | None = None,
    progress: Callable[[int], None] | None = None,
    **options,
) -> LogMapResult:
    """Fuse the scans ``scans`` (default all) of ``log`` into ``grid`` (in place) with ``method``.

    :param progress: called with 1 after each scan (e.g. a progress bar's ``update``).
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}, got {method!r}")
    scans = np.arange(len(log)) if scans is None else np.asarray(scans)
    seconds = 0.0
    for i in scans:
        t0 = time.perf_counter()
        update_scan(grid, log.poses[i], log.bearings_rad, log.ranges_m[i], sensor, method, **options)
        seconds += time.perf_counter() - t0
        if progress is not None:
            progress(1)
    return LogMapResult(grid, method, int(scans.size), seconds)


def heldout_log_likelihood(grid: OccupancyGrid, log: LaserLog, scans: np.ndarray, sensor: BeamModel) -> tuple:
    """Mean ``ln Z`` per ray of the scans ``scans`` under ``grid``, and the number of rays counted.

    Returns closer than ``z_min`` have no beam-model density and are left out (as the updates
    leave them out). A return's ``Z`` is a density per metre, a max reading's a probability, so
    the figure compares maps under one sensor model, not across sensor models.
    """
    total, count = 0.0, 0
    for i in np.asarray(scans):
        ll = scan_log_evidence(grid, log.poses[i], log.bearings_rad, log.ranges_m[i], sensor)
        ll = ll[~np.isnan(ll)]
        total += float(ll.sum())
        count += ll.size
    return (total / count if count else math.nan), count
