"""One scan of rays in 3-D into a voxel grid, by every method the 2-D grid has.

Proposition 1 is a statement about one ray: the cells it crosses, in order, and its reading.
So the voxel update is the 2-D update with the 3-D traversal (:func:`ism.raycast3d.traverse3d`)
listing each ray's voxels; the per-ray kernels are the 2-D ones (:func:`ism.exact.exact_ray`,
:func:`ism.approx.logodds_ray`, :func:`ism.approx.approx_ray_fuse`), and so are the fusion,
the clamps and the entropy count (:mod:`ism.scan`). A ray is a start and a unit direction
(a depth camera's pixel rays: :class:`ism.camera.DepthCamera`).

A grid of one layer with rays in its plane is the 2-D update bit for bit (tested).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
from numba import njit

from ism.approx import _INV_SQRT_2PI, approx_params, approx_ray_fuse, logodds_params, logodds_ray
from ism.exact import exact_ray, exact_work
from ism.grid import cell_centre_world
from ism.grid3d import OccupancyGrid3D, check_voxel_grid
from ism.raycast3d import NO_STOP, check_directions, check_point, traverse3d, voxel_buffers
from ism.scan import ScanUpdate, ScratchGuard, check_scan_map, finish_in_place, finish_odds, finish_weighted_logodds
from ism.sensor import BeamModel, SensorParams, return_terms

__all__ = ["METHODS3D", "scan_slot3d", "update_scan3d", "update_scan3d_cells"]


@njit(cache=True, nogil=True, error_model="numpy")
def exact_scan3d(
    prob_flat: np.ndarray,
    geometry: tuple,
    x_m: float,
    y_m: float,
    z_m: float,
    directions: np.ndarray,
    ranges_m: np.ndarray,
    sensor_params: SensorParams,
    p_min: float,
    p_max: float,
    outside_prior: float,
    sequential: bool,
    ratio: np.ndarray,
    expo: np.ndarray,
    mark: np.ndarray,
    touched: np.ndarray,
    before: np.ndarray,
    keep_before: bool,
) -> tuple:
    """:func:`ism.exact.exact_scan` on a voxel grid; returns ``(voxels touched, entropy change in bits)``.
    With ``keep_before`` (or ``sequential``), ``before[j]`` is left holding voxel ``touched[j]``'s
    probability before the scan."""
    z_min = sensor_params.z_min_m
    z_max = sensor_params.z_max_m
    outside = outside_prior > 0.0
    cells, entry, exit_ = voxel_buffers(geometry, z_max, outside)
    prior, a_, bf, lo, hi = exact_work(cells.size, sequential, p_min, p_max)
    terms = return_terms(sensor_params)
    nt = 0
    for r in range(directions.shape[0]):
        z = ranges_m[r]
        if z < z_min:
            continue
        d = directions[r]
        n = traverse3d(x_m, y_m, z_m, d[0], d[1], d[2], z_max, geometry, NO_STOP, False, outside, cells, entry, exit_)
        if n == 0:
            continue
        nt = exact_ray(
            prob_flat, cells, entry, n, z, sensor_params, terms, p_min, p_max, outside_prior, sequential, lo, hi,
            prior, a_, bf, ratio, expo, mark, touched, before, nt,
        )  # fmt: skip
    if sequential:
        return nt, finish_in_place(prob_flat, mark, touched, before, nt)
    if keep_before:
        _keep(prob_flat, touched, nt, before)
    return nt, finish_odds(prob_flat, ratio, expo, mark, touched, nt, p_min, p_max)


@njit(cache=True, inline="always")
def _keep(prob_flat: np.ndarray, touched: np.ndarray, nt: int, before: np.ndarray) -> None:
    """The touched voxels' probabilities, still as before the scan, into ``before`` in touched order."""
    for j in range(nt):
        before[j] = prob_flat[touched[j]]


@njit(cache=True, inline="always")
def _centre_ranges3d(
    cells: np.ndarray, n: int, geometry: tuple, x_m: float, y_m: float, z_m: float, out: np.ndarray
) -> None:
    """Distance from the sensor to the centre of each of ``cells[:n]`` (the baselines' range of a voxel)."""
    _, rows, cols, ox, oy, oz, res = geometry
    for k in range(n):
        c = cells[k]
        cx, cy = cell_centre_world((c // cols) % rows, c % cols, ox, oy, res)
        cz = oz + (c // (rows * cols) + 0.5) * res
        # hypot of the 2-D range and the height: a voxel level with the sensor gets the 2-D range, bit for bit
        out[k] = math.hypot(math.hypot(cx - x_m, cy - y_m), cz - z_m)


@njit(cache=True, nogil=True, error_model="numpy")
def baseline_scan3d(
    prob_flat: np.ndarray,
    geometry: tuple,
    x_m: float,
    y_m: float,
    z_m: float,
    directions: np.ndarray,
    ranges_m: np.ndarray,
    z_min: float,
    z_max: float,
    approx: bool,
    a: float,
    b: float,
    c: float,
    p_min: float,
    p_max: float,
    ratio: np.ndarray,
    expo: np.ndarray,
    delta: np.ndarray,
    weight: np.ndarray,
    mark: np.ndarray,
    touched: np.ndarray,
    before: np.ndarray,
    keep_before: bool,
) -> tuple:
    """The baselines on a voxel grid: :func:`ism.approx.approx_scan` with ``approx`` (``a, b`` =
    ``k_m, s_m``), else :func:`ism.approx.logodds_scan` (``a, b, c`` = ``odds_hit, odds_miss, alpha_m``).
    ``keep_before`` as :func:`exact_scan3d`'s."""
    cells, entry, exit_ = voxel_buffers(geometry, z_max, False)
    centre = np.empty(cells.size, dtype=np.float64)
    peak = a * _INV_SQRT_2PI / b if approx else 0.0
    nt = 0
    for r in range(directions.shape[0]):
        z = ranges_m[r]
        if z < z_min:
            continue
        d = directions[r]
        n = traverse3d(x_m, y_m, z_m, d[0], d[1], d[2], z_max, geometry, NO_STOP, False, False, cells, entry, exit_)
        _centre_ranges3d(cells, n, geometry, x_m, y_m, z_m, centre)
        if approx:
            nt = approx_ray_fuse(cells, entry, exit_, centre, n, z, z_min, z_max, b, peak, delta, weight, mark,
                                 touched, nt)  # fmt: skip
        else:
            nt = logodds_ray(cells, entry, centre, n, z, z_min, z_max, c, a, b, ratio, mark, touched, nt)
    if keep_before:
        _keep(prob_flat, touched, nt, before)
    if approx:
        return nt, finish_weighted_logodds(prob_flat, delta, weight, mark, touched, nt, p_min, p_max)
    return nt, finish_odds(prob_flat, ratio, expo, mark, touched, nt, p_min, p_max)


@njit(cache=True, nogil=True, error_model="numpy")
def scan_slot3d(
    code: int,
    mparams: np.ndarray,
    prob_flat: np.ndarray,
    geometry: tuple,
    x_m: float,
    y_m: float,
    z_m: float,
    directions: np.ndarray,
    ranges_m: np.ndarray,
    sensor_params: SensorParams,
    p_min: float,
    p_max: float,
    outside_prior: float,
    ratio: np.ndarray,
    expo: np.ndarray,
    delta: np.ndarray,
    weight: np.ndarray,
    mark: np.ndarray,
    touched: np.ndarray,
    before: np.ndarray,
) -> tuple:
    """One voxel grid's scan by the method ``code`` (:data:`ism.batch.METHOD_CODES`, its parameters
    ``mparams`` from :func:`ism.batch.method_kernel_args`), through the very kernels of
    :func:`update_scan3d`; the readings already normalised (max readings ``inf``), nothing checked.
    Returns ``(voxels touched, entropy change in bits)``; the touched voxels are ``touched[:n]`` and
    ``before[:n]`` their probabilities before the scan, whatever the method. The 3-D envs' steps
    call it (:mod:`envs.step3d`), one slot at a time or over threads."""
    if code == 0 or code == 1:
        return exact_scan3d(
            prob_flat, geometry, x_m, y_m, z_m, directions, ranges_m, sensor_params, p_min, p_max, outside_prior,
            code == 1, ratio, expo, mark, touched, before, True,
        )  # fmt: skip
    return baseline_scan3d(
        prob_flat, geometry, x_m, y_m, z_m, directions, ranges_m, sensor_params.z_min_m, sensor_params.z_max_m,
        code == 3, mparams[0], mparams[1], mparams[2], p_min, p_max, ratio, expo, delta, weight, mark, touched,
        before, True,
    )  # fmt: skip


def _prepare(
    grid: OccupancyGrid3D, start_m: object, directions: npt.ArrayLike, ranges_m: npt.ArrayLike, sensor: BeamModel
) -> tuple:
    """Check one scan's input once, at the boundary (:func:`ism.scan.prepare_scan`'s rules); nothing
    is modified on failure. Returns ``(prob_flat, geometry, x, y, z, directions, ranges)``."""
    prob_flat = check_scan_map(check_voxel_grid(grid), sensor)
    x, y, z = check_point(start_m, "start_m")
    dirs = check_directions(directions)
    ranges = sensor.normalize_readings(ranges_m, dirs.shape[0])
    return prob_flat, grid.geometry(), x, y, z, dirs, ranges


def _exact(sequential: bool) -> Callable[..., ScanUpdate]:
    def update(
        grid: OccupancyGrid3D, start_m: object, directions: npt.ArrayLike, ranges_m: npt.ArrayLike, sensor: BeamModel
    ) -> ScanUpdate:
        args = _prepare(grid, start_m, directions, ranges_m, sensor)
        touched = grid._scratch("touched")
        with ScratchGuard(grid):  # type: ignore[arg-type]  # any grid with _work
            nt, dh = exact_scan3d(
                *args, sensor.kernel_params(), grid.p_min, grid.p_max, grid.outside_prior, sequential,
                grid._scratch("ratio"), grid._scratch("expo"), grid._scratch("mark"), touched,
                grid._scratch("before") if sequential else np.empty(0), False,
            )  # fmt: skip
        return ScanUpdate(float(dh), touched[:nt].copy())

    return update


def _baseline(
    grid: OccupancyGrid3D,
    start_m: object,
    directions: npt.ArrayLike,
    ranges_m: npt.ArrayLike,
    sensor: BeamModel,
    approx: bool,
    params: tuple[float, ...],
) -> ScanUpdate:
    args = _prepare(grid, start_m, directions, ranges_m, sensor)
    a, b, c = (*params, 0.0)[:3]
    touched = grid._scratch("touched")
    # Each method makes only the scratch arrays it uses; the other's are empty stand-ins of their types.
    none_f, none_i = np.empty(0), np.empty(0, dtype=np.int64)
    ratio, expo = (none_f, none_i) if approx else (grid._scratch("ratio"), grid._scratch("expo"))
    delta, weight = (grid._scratch("delta"), grid._scratch("weight")) if approx else (none_f, none_f)
    with ScratchGuard(grid):  # type: ignore[arg-type]
        nt, dh = baseline_scan3d(
            *args, float(sensor.z_min_m), float(sensor.z_max_m), approx, a, b, c, grid.p_min, grid.p_max,
            ratio, expo, delta, weight, grid._scratch("mark"), touched, none_f, False,
        )  # fmt: skip
    return ScanUpdate(float(dh), touched[:nt].copy())


def _logodds(
    grid: OccupancyGrid3D,
    start_m: object,
    directions: npt.ArrayLike,
    ranges_m: npt.ArrayLike,
    sensor: BeamModel,
    p_hit: float = 0.7,
    p_miss: float = 0.4,
    alpha_m: float | None = None,
) -> ScanUpdate:
    params = logodds_params(grid.resolution_m, p_hit, p_miss, alpha_m)
    return _baseline(grid, start_m, directions, ranges_m, sensor, False, params)


def _approx(
    grid: OccupancyGrid3D,
    start_m: object,
    directions: npt.ArrayLike,
    ranges_m: npt.ArrayLike,
    sensor: BeamModel,
    k: float = 0.6,
    s: float = 0.6,
    length_unit: str = "cell",
) -> ScanUpdate:
    params = approx_params(grid.resolution_m, k, s, length_unit)
    return _baseline(grid, start_m, directions, ranges_m, sensor, True, params)


#: Method name -> voxel update, the names and options of :data:`ism.METHODS`.
METHODS3D: dict[str, Callable[..., ScanUpdate]] = {
    "exact": _exact(sequential=False),
    "sequential": _exact(sequential=True),
    "logodds": _logodds,
    "approx": _approx,
}


def update_scan3d_cells(
    grid: OccupancyGrid3D,
    start_m: object,
    directions: npt.ArrayLike,
    ranges_m: npt.ArrayLike,
    sensor: BeamModel,
    method: str = "exact",
    **options: float | str | None,
) -> ScanUpdate:
    """Like :func:`update_scan3d`, returning the entropy change and the flat indices of the touched voxels."""
    try:
        fn = METHODS3D[method]
    except (KeyError, TypeError):
        raise ValueError(f"method must be one of {sorted(METHODS3D)}, got {method!r}") from None
    return fn(grid, start_m, directions, ranges_m, sensor, **options)


def update_scan3d(
    grid: OccupancyGrid3D,
    start_m: object,
    directions: npt.ArrayLike,
    ranges_m: npt.ArrayLike,
    sensor: BeamModel,
    method: str = "exact",
    **options: float | str | None,
) -> float:
    """Update the voxel grid ``grid`` in place with one scan of rays; return the entropy change in bits.

    :param grid: the voxel grid.
    :param start_m: the sensor's position ``(x, y, z)`` in world metres; every ray starts there.
    :param directions: each ray's unit direction in world coordinates, ``(n_rays, 3)``.
    :param ranges_m: one reading per ray, the range along it (:func:`ism.update_scan`'s rules
        for max readings, the ``no_return`` code and returns closer than ``z_min``).
    :param sensor: the beam model that interprets the readings (its ray layout is not used:
        the directions are the rays).
    :param method: ``"exact"`` (synergistic, default), ``"sequential"``, ``"logodds"`` or ``"approx"``.
    :param options: the method's parameters, as :func:`ism.update_scan` takes them.
    :return: entropy after minus entropy before, in bits.
    """
    return update_scan3d_cells(grid, start_m, directions, ranges_m, sensor, method, **options).entropy_change_bits
