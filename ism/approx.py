"""Baselines the exact model is compared with, behind the same scan interface.

* :func:`logodds_update`: the textbook inverse sensor model of Thrun, Burgard & Fox (2005),
  Table 9.2, as nearly every exploration environment uses it.
* :func:`approx_update`: the paper's approximate depth-camera model (ACC 2016, Sec. IV, after
  Andert 2009 / Pirker et al. 2011), with the conditions as in the JINT 2017 paper.

Both use the range of a cell as Table 9.2 does: the distance from the sensor to the cell's
centre. Cells entered before ``z_min`` (the blind zone) are left unchanged, as in the exact model.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from ism._checks import check_finite_scalar, check_fraction
from ism.grid import OccupancyGrid, cell_centre_world
from ism.raycast import NO_STOP, ray_buffers, traverse
from ism.scan import Pose, ScanUpdate, ScratchGuard, finish_odds, finish_weighted_logodds, prepare_scan, result, touch
from ism.sensor import _INV_SQRT_2PI, BeamModel

__all__ = ["logodds_update", "approx_update"]

# exp(-x2 / 2) underflows to exactly 0.0 in double beyond this (exp(-745.2) is the last subnormal).
_EXP_UNDERFLOW_X2 = 1500.0
_LOGIT_FRONT = math.log(0.3 / 0.7)  # the model far in front of a return; far behind it is 0.5


@njit(cache=True, inline="always")
def _centre_ranges(cells: np.ndarray, n: int, geometry: tuple, x_m: float, y_m: float, out: np.ndarray) -> None:
    """Distance from the sensor to the centre of each of ``cells[:n]`` (the range of Table 9.2)."""
    rows, cols, ox, oy, res = geometry
    for k in range(n):
        c = cells[k]
        cx, cy = cell_centre_world(c // cols, c % cols, ox, oy, res)
        out[k] = math.hypot(cx - x_m, cy - y_m)


@njit(cache=True, inline="always")
def logodds_ray(
    cells: np.ndarray,
    entry: np.ndarray,
    centre: np.ndarray,
    n: int,
    z: float,
    z_min: float,
    z_max: float,
    alpha_m: float,
    odds_hit: float,
    odds_miss: float,
    ratio: np.ndarray,
    mark: np.ndarray,
    touched: np.ndarray,
    nt: int,
) -> int:
    """One ray of :func:`logodds_scan` on its traversed cells and their centre ranges, whatever
    traversal listed them (a 2-D grid's or a voxel grid's); returns the touched count after it."""
    is_return = z < z_max
    reach = min(z_max, z + 0.5 * alpha_m)
    for k in range(n):
        if entry[k] < z_min:
            continue
        c = cells[k]
        dist = centre[k]
        if dist > reach:
            continue
        if is_return and abs(dist - z) < 0.5 * alpha_m:
            nt = touch(c, nt, mark, touched)
            mark[c] = 2  # occupied wins over free within one scan
            ratio[c] = odds_hit
        elif dist <= z:
            nt = touch(c, nt, mark, touched)
            if mark[c] == 1:
                ratio[c] = odds_miss
    return nt


@njit(cache=True, error_model="numpy")
def logodds_scan(
    prob_flat: np.ndarray,
    geometry: tuple,
    x_m: float,
    y_m: float,
    heading_rad: float,
    angles_rad: np.ndarray,
    ranges_m: np.ndarray,
    z_min: float,
    z_max: float,
    odds_hit: float,
    odds_miss: float,
    alpha_m: float,
    p_min: float,
    p_max: float,
    ratio: np.ndarray,
    expo: np.ndarray,
    mark: np.ndarray,
    touched: np.ndarray,
) -> tuple:
    """Table 9.2 along the rays of one scan; every touched cell gets one increment per scan,
    ``l_occ`` if any ray finds it within ``alpha/2`` of its return, else ``l_free`` (applied as
    the odds ratios ``odds_hit``, ``odds_miss``)."""
    cells, entry, exit_ = ray_buffers(geometry, z_max, False)
    centre = np.empty(cells.size, dtype=np.float64)
    nt = 0
    for r in range(angles_rad.size):
        z = ranges_m[r]
        if z < z_min:
            continue
        nc = traverse(
            x_m, y_m, heading_rad + angles_rad[r], z_max, geometry, NO_STOP, False, False, cells, entry, exit_
        )
        _centre_ranges(cells, nc, geometry, x_m, y_m, centre)
        nt = logodds_ray(cells, entry, centre, nc, z, z_min, z_max, alpha_m, odds_hit, odds_miss, ratio, mark,
                         touched, nt)  # fmt: skip
    dh = finish_odds(prob_flat, ratio, expo, mark, touched, nt, p_min, p_max)
    return nt, dh


@njit(cache=True, inline="always")
def approx_cell_logit(zh: float, z: float, is_return: bool, s_m: float, peak: float) -> float:
    """Log-odds of the approximate model for a cell at range ``zh`` and a reading ``z`` (NaN: not observed).

    ``peak = k / (s sqrt(2 pi))``; see :func:`approx_update` for the model.
    """
    x2 = ((zh - z) / s_m) ** 2 if is_return else math.inf
    if x2 > _EXP_UNDERFLOW_X2:  # exp(-x2/2) is exactly 0: the constants, without exp and log
        if zh >= z:
            return math.nan  # far behind the return the model says 0.5: not observed
        return _LOGIT_FRONT
    g = math.exp(-0.5 * x2)
    p = 0.3 + (peak + 0.2) * g if zh < z else 0.5 + peak * g
    return math.log(p / (1.0 - p))


@njit(cache=True, error_model="numpy")
def approx_ray(centre_range_m: np.ndarray, z: float, is_return: bool, k_m: float, s_m: float, out: np.ndarray) -> None:
    """The approximate model's log-odds for the cells of one ray, by their centre ranges (NaN: not observed)."""
    peak = k_m * _INV_SQRT_2PI / s_m
    for i in range(centre_range_m.size):
        out[i] = approx_cell_logit(centre_range_m[i], z, is_return, s_m, peak)


@njit(cache=True, inline="always")
def approx_ray_fuse(
    cells: np.ndarray,
    entry: np.ndarray,
    exit_: np.ndarray,
    centre: np.ndarray,
    n: int,
    z: float,
    z_min: float,
    z_max: float,
    s_m: float,
    peak: float,
    delta: np.ndarray,
    weight: np.ndarray,
    mark: np.ndarray,
    touched: np.ndarray,
    nt: int,
) -> int:
    """One ray of :func:`approx_scan` on its traversed cells and their centre ranges, whatever
    traversal listed them; returns the touched count after it."""
    is_return = z < z_max
    for k in range(n):
        if entry[k] < z_min:
            continue
        c = cells[k]
        logit = approx_cell_logit(centre[k], z, is_return, s_m, peak)
        if math.isnan(logit):
            continue
        nt = touch(c, nt, mark, touched)
        length = exit_[k] - entry[k]
        delta[c] += length * logit
        weight[c] += length
    return nt


@njit(cache=True, error_model="numpy")
def approx_scan(
    prob_flat: np.ndarray,
    geometry: tuple,
    x_m: float,
    y_m: float,
    heading_rad: float,
    angles_rad: np.ndarray,
    ranges_m: np.ndarray,
    z_min: float,
    z_max: float,
    k_m: float,
    s_m: float,
    p_min: float,
    p_max: float,
    delta: np.ndarray,
    weight: np.ndarray,
    mark: np.ndarray,
    touched: np.ndarray,
) -> tuple:
    """The paper's approximate model; rays are fused into a cell by the mean of their log-odds
    weighted by the length of each ray inside the cell, then added to the map's log-odds."""
    peak = k_m * _INV_SQRT_2PI / s_m
    cells, entry, exit_ = ray_buffers(geometry, z_max, False)
    centre = np.empty(cells.size, dtype=np.float64)
    nt = 0
    for r in range(angles_rad.size):
        z = ranges_m[r]
        if z < z_min:
            continue
        nc = traverse(
            x_m, y_m, heading_rad + angles_rad[r], z_max, geometry, NO_STOP, False, False, cells, entry, exit_
        )
        _centre_ranges(cells, nc, geometry, x_m, y_m, centre)
        nt = approx_ray_fuse(cells, entry, exit_, centre, nc, z, z_min, z_max, s_m, peak, delta, weight, mark,
                             touched, nt)  # fmt: skip
    dh = finish_weighted_logodds(prob_flat, delta, weight, mark, touched, nt, p_min, p_max)
    return nt, dh


def logodds_params(
    resolution_m: float, p_hit: float = 0.7, p_miss: float = 0.4, alpha_m: float | None = None
) -> tuple[float, float, float]:
    """The checked options of :func:`logodds_update` as its kernel takes them:
    ``(odds_hit, odds_miss, alpha_m)``."""
    p_hit = check_fraction(p_hit, "p_hit", open_low=True, open_high=True)
    p_miss = check_fraction(p_miss, "p_miss", open_low=True, open_high=True)
    if not p_miss < 0.5 < p_hit:
        raise ValueError(f"p_hit must be > 0.5 and p_miss < 0.5, got p_hit={p_hit}, p_miss={p_miss}")
    alpha = 2.0 * resolution_m if alpha_m is None else check_finite_scalar(alpha_m, "alpha_m", positive=True)
    return p_hit / (1.0 - p_hit), p_miss / (1.0 - p_miss), alpha


def approx_params(
    resolution_m: float, k: float = 0.6, s: float = 0.6, length_unit: str = "cell"
) -> tuple[float, float]:
    """The checked options of :func:`approx_update` as its kernel takes them: ``(k_m, s_m)``."""
    k = check_finite_scalar(k, "k", positive=True)
    s = check_finite_scalar(s, "s", positive=True)
    if length_unit not in ("cell", "m"):
        raise ValueError(f"length_unit must be 'cell' or 'm', got {length_unit!r}")
    if k * _INV_SQRT_2PI / s + 0.5 >= 1.0:
        raise ValueError(f"k / (s sqrt(2 pi)) must be < 0.5 so that P < 1, got k={k}, s={s}")
    scale = resolution_m if length_unit == "cell" else 1.0
    return k * scale, s * scale


def logodds_update(
    grid: OccupancyGrid,
    pose: Pose,
    angles_rad: npt.ArrayLike,
    ranges_m: npt.ArrayLike,
    sensor: BeamModel,
    p_hit: float = 0.7,
    p_miss: float = 0.4,
    alpha_m: float | None = None,
) -> ScanUpdate:
    """Update ``grid`` with one scan by the textbook log-odds model (Thrun et al. 2005, Table 9.2).

    A cell whose centre lies within ``alpha/2`` of a ray's return gets ``logit(p_hit)``; a cell
    before it gets ``logit(p_miss)``; a max reading frees every observable cell up to ``z_max``.
    Each cell takes one increment per scan (occupied wins), added to its log-odds as in OctoMap,
    so the increments do not depend on the map's prior; then it is clamped to the grid's limits.

    :param p_hit: inverse-model probability of a hit cell, in (0.5, 1) (OctoMap's default 0.7).
    :param p_miss: inverse-model probability of a traversed cell, in (0, 0.5) (OctoMap's 0.4).
    :param alpha_m: obstacle thickness ``alpha`` of Table 9.2; default two cells, so that the cell
        holding the return is always within ``alpha/2`` of it.
    Other parameters as :func:`ism.exact.synergistic_update`.
    """
    odds_hit, odds_miss, alpha = logodds_params(grid.resolution_m, p_hit, p_miss, alpha_m)
    inp = prepare_scan(grid, pose, angles_rad, ranges_m, sensor)
    with ScratchGuard(grid):
        nt, dh = logodds_scan(
            *inp.scan_args(),
            float(sensor.z_min_m),
            float(sensor.z_max_m),
            odds_hit,
            odds_miss,
            alpha,
            grid.p_min,
            grid.p_max,
            grid._scratch("ratio"),
            grid._scratch("expo"),
            grid._scratch("mark"),
            inp.touched,
        )
    return result(inp, nt, dh)


def approx_update(
    grid: OccupancyGrid,
    pose: Pose,
    angles_rad: npt.ArrayLike,
    ranges_m: npt.ArrayLike,
    sensor: BeamModel,
    k: float = 0.6,
    s: float = 0.6,
    length_unit: str = "cell",
) -> ScanUpdate:
    """Update ``grid`` with one scan by the paper's approximate model (Sec. IV; docs: The model and its math, model.md).

    For a cell at range ``zh`` and a reading ``z``::

        zh <  z:  P = 0.3 + (k / (s sqrt(2 pi)) + 0.2) exp(-((zh - z) / s)^2 / 2)
        zh >= z:  P = 0.5 +  k / (s sqrt(2 pi))        exp(-((zh - z) / s)^2 / 2)

    The paper gives ``k = s = 0.6`` without units. ``k / s`` is unit-free, so the unit only sets
    the width of the peak; the default reads them in cells (``length_unit="cell"``), which keeps
    the peak as sharp as the grid, and ``"m"`` reads them in metres. A max reading puts every
    cell up to ``z_max`` "in front" with no peak (0.3: the paper does not say, and a peak at
    ``z_max`` would draw an obstacle where nothing returned). Cells so far behind a return that
    the model gives exactly 0.5 are not observed and stay out of the fusion. The rays through a
    cell are fused by the mean of their log-odds, weighted by the length of each ray inside the
    cell, and added to the cell's log-odds.

    Other parameters as :func:`ism.exact.synergistic_update`.
    """
    k_m, s_m = approx_params(grid.resolution_m, k, s, length_unit)
    inp = prepare_scan(grid, pose, angles_rad, ranges_m, sensor)
    with ScratchGuard(grid):
        nt, dh = approx_scan(
            *inp.scan_args(),
            float(sensor.z_min_m),
            float(sensor.z_max_m),
            k_m,
            s_m,
            grid.p_min,
            grid.p_max,
            grid._scratch("delta"),
            grid._scratch("weight"),
            grid._scratch("mark"),
            inp.touched,
        )
    return result(inp, nt, dh)
