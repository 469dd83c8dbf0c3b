"""What every scan update shares: checked input, the result type and the final fusion pass.

Each method's kernel walks the rays of one scan, records every cell it touches once (``mark``,
``touched``; ``before`` too where it writes the map ray by ray) and leaves per-cell evidence in
the grid's scratch arrays: a product of odds ratios (``ratio``, ``expo``), or a weighted sum of
log-odds (``delta``, ``weight``). The finishing kernels here turn that evidence into clamped
probabilities, reset the scratch arrays and return the entropy change, so that all methods
clamp, fuse and count entropy the same way.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

from ism._checks import check_pose, check_vector, first_outside
from ism.grid import OccupancyGrid, binary_entropy_bits
from ism.sensor import BeamModel

__all__ = ["Pose", "ScanUpdate", "ScanInput", "prepare_scan"]

#: Longest ray, in cells, that may run on past the grid (its buffers are that long).
MAX_OUTSIDE_RAY_CELLS = 1e7

#: A sensor pose ``(x_m, y_m, heading_rad)``: any sequence of three finite numbers.
Pose = tuple[float, float, float] | Sequence[float] | np.ndarray


class ScanUpdate(NamedTuple):
    """Result of one scan update.

    :param entropy_change_bits: map entropy after minus before (negative when information is gained).
    :param flat_cells: flat indices (``row * cols + col``, as in ``grid.prob.ravel()``) of the cells
        the scan observed, each once.
    """

    entropy_change_bits: float
    flat_cells: np.ndarray


class ScanInput(NamedTuple):
    """A scan after the boundary checks, ready for a kernel, with the list of touched cells."""

    prob_flat: np.ndarray
    geometry: tuple[int, int, float, float, float]
    x_m: float
    y_m: float
    heading_rad: float
    angles_rad: np.ndarray
    ranges_m: np.ndarray
    touched: np.ndarray

    def scan_args(self) -> tuple:
        """The arguments every scan kernel starts with: map, geometry, pose, angles, readings."""
        return self.prob_flat, self.geometry, self.x_m, self.y_m, self.heading_rad, self.angles_rad, self.ranges_m


def prepare_scan(
    grid: OccupancyGrid, pose: Pose, angles_rad: npt.ArrayLike, ranges_m: npt.ArrayLike, sensor: BeamModel
) -> ScanInput:
    """Check one scan's input once, at the boundary; nothing is modified on failure.

    :param grid: the map, updated in place by the kernels; every probability must lie in
        ``[grid.p_min, grid.p_max]`` (a map edited by hand is checked here, not repaired).
    :param pose: sensor ``(x_m, y_m, heading_rad)`` in world coordinates.
    :param angles_rad: ray angles relative to the heading, finite, shape ``(n_rays,)``.
    :param ranges_m: readings, shape ``(n_rays,)``; NaN, inf, values ``>= z_max`` and the sensor's
        ``no_return`` code are max readings; negative values are rejected; returns closer than
        ``z_min`` cannot come from the beam model and leave their ray out of the update.
    :param sensor: the forward model used to interpret the readings.
    """
    if not isinstance(grid, OccupancyGrid):
        raise TypeError(f"grid must be an ism.OccupancyGrid, got {type(grid).__name__}")
    prob_flat = check_scan_map(grid, sensor)
    x, y, heading = check_pose(pose)
    angles = check_vector(angles_rad, "angles_rad")
    ranges = sensor.normalize_readings(ranges_m, angles.size)
    return ScanInput(prob_flat, grid.geometry(), x, y, heading, angles, ranges, grid._scratch("touched"))


def check_scan_map(grid: Any, sensor: BeamModel) -> np.ndarray:
    """The flat view of ``grid.prob`` (a 2-D grid's or a voxel grid's) once its form, its clamps
    and the reach of rays past it are checked for one scan with ``sensor``; nothing is modified."""
    if not isinstance(sensor, BeamModel):
        raise TypeError(f"sensor must be an ism.BeamModel, got {type(sensor).__name__}")
    prob = grid.prob
    if not (
        isinstance(prob, np.ndarray)
        and prob.dtype == np.float64
        and prob.shape == grid.shape
        and prob.flags.c_contiguous
        and prob.flags.writeable
    ):
        raise ValueError(f"grid.prob must be a writeable C-contiguous {len(grid.shape)}-D float64 array")
    prob_flat = prob.reshape(-1)
    bad = first_outside(prob_flat, grid.p_min, grid.p_max)
    if bad >= 0:
        raise ValueError(
            f"grid.prob must hold probabilities in [p_min, p_max] = [{grid.p_min}, {grid.p_max}], "
            f"found {prob_flat[bad]} at flat index {bad}; clip the map after editing it"
        )
    if not 0.0 <= grid.outside_prior <= 1.0:
        raise ValueError(f"grid.outside_prior must lie in [0, 1], got {grid.outside_prior}")
    if grid.outside_prior > 0.0 and sensor.z_max_m / grid.resolution_m > MAX_OUTSIDE_RAY_CELLS:
        raise ValueError(
            f"sensor.z_max_m / grid.resolution_m must be at most {MAX_OUTSIDE_RAY_CELLS:.0e} cells when "
            f"grid.outside_prior > 0 (rays run on past the grid), got {sensor.z_max_m / grid.resolution_m:.3g}"
        )
    return prob_flat


class ScratchGuard:  # a class, not a @contextmanager generator: a scan pays its entry and exit
    """Drop the grid's scratch arrays if a kernel fails, so that no half-reset state survives."""

    __slots__ = ("grid",)

    def __init__(self, grid: OccupancyGrid) -> None:
        self.grid = grid

    def __enter__(self) -> None:
        return None

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        if exc_type is not None:  # the error propagates (None is not a true return)
            self.grid._work = None


@njit(cache=True, inline="always")
def clamp(p: float, p_min: float, p_max: float) -> float:
    """``p`` within ``[p_min, p_max]``; NaN gives ``p_min`` (Python's and numba's ``max`` keep
    the first argument unless a later one is greater), so NaN never reaches a map."""
    return min(max(p_min, p), p_max)


@njit(cache=True, inline="always")
def touch(c: int, nt: int, mark: np.ndarray, touched: np.ndarray) -> int:
    """Record cell ``c`` on its first touch in this scan; return the new count."""
    if mark[c] == 0:
        mark[c] = 1
        touched[nt] = c
        return nt + 1
    return nt


# Odds ratios are multiplied, not their logs added, to keep a log out of the per-ray-cell loop.
# A product leaving [2^-256, 2^256] is rescaled by 2^512 into an exponent count, so it stays exact.
_RESCALE_HI = 2.0**256
_RESCALE_LO = 2.0**-256
_RESCALE = 2.0**512
_LN2 = math.log(2.0)
_LN_RESCALE = 512.0 * _LN2


@njit(cache=True, inline="always")
def multiply_odds(c: int, factor: float, ratio: np.ndarray, expo: np.ndarray) -> None:
    """``ratio[c] * 2^(512 expo[c]) *= factor`` without overflow."""
    v = ratio[c] * factor
    if v > _RESCALE_HI or v < _RESCALE_LO:  # rare: leave expo alone otherwise
        hi = v > _RESCALE_HI
        ratio[c] = v * (1.0 / _RESCALE if hi else _RESCALE)
        expo[c] += 1 if hi else -1
    else:
        ratio[c] = v


@njit(cache=True, error_model="numpy")
def finish_odds(
    prob_flat: np.ndarray,
    ratio: np.ndarray,
    expo: np.ndarray,
    mark: np.ndarray,
    touched: np.ndarray,
    nt: int,
    p_min: float,
    p_max: float,
) -> float:
    """``odds <- odds * ratio`` for every touched cell, clamped to ``[p_min, p_max]``; resets the
    scratch arrays and returns the entropy change in bits.

    The change of a cell is ``H1 - H0`` with ``H = ln(1 + o) - p ln o`` for odds ``o``:
    ``ln o1 = ln o0 + ln ratio``, and the ``ln((1 + o1) / (1 + o0))`` of 16 cells share one log,
    so a cell costs two logs where two entropies cost four, and one where it shares its prior
    with the cell touched before it (unexplored cells, cells at a clamp).
    """
    odds_min = p_min / (1.0 - p_min)
    odds_max = p_max / (1.0 - p_max)
    ln_min = math.log(odds_min)
    ln_max = math.log(odds_max)
    dh = 0.0
    # sum ln((1 + o1)(1 - p0)) is taken as the log of products of 16 terms: each term lies in
    # [1 - p_max, 1 + odds_max], within 1e+-16, so a product of 16 cannot overflow.
    product = 1.0
    terms = 0
    p0_last = -1.0  # cells that share a prior (unexplored, or at a clamp) share its odds and their log
    o0 = ln_o0 = 0.0
    for j in range(nt):
        c = touched[j]
        p0 = prob_flat[c]
        if p0 != p0_last:
            o0 = p0 / (1.0 - p0)
            ln_o0 = math.log(o0)
            p0_last = p0
        e = expo[c]
        if e == 0:
            o1 = o0 * ratio[c]
            if o1 >= odds_max:
                o1 = odds_max
                ln_o1 = ln_max
            elif o1 <= odds_min:
                o1 = odds_min
                ln_o1 = ln_min
            else:
                ln_o1 = ln_o0 + math.log(ratio[c])
        else:
            # The product passed 2^+-256: compare in log space, where nothing overflows.
            ln_o1 = ln_o0 + math.log(ratio[c]) + e * _LN_RESCALE
            if ln_o1 >= ln_max:
                o1 = odds_max
                ln_o1 = ln_max
            elif ln_o1 <= ln_min:
                o1 = odds_min
                ln_o1 = ln_min
            else:
                o1 = math.exp(ln_o1)
        p1 = clamp(o1 / (1.0 + o1), p_min, p_max)
        prob_flat[c] = p1
        dh += p0 * ln_o0 - p1 * ln_o1
        product *= (1.0 + o1) * (1.0 - p0)  # (1 + o1) / (1 + o0), as 1 / (1 + o0) = 1 - p0
        terms += 1
        if terms == 16:
            dh += math.log(product)
            product = 1.0
            terms = 0
        ratio[c] = 1.0
        expo[c] = 0
        mark[c] = 0
    return (dh + math.log(product)) / _LN2


@njit(cache=True, error_model="numpy")
def finish_weighted_logodds(
    prob_flat: np.ndarray,
    delta: np.ndarray,
    weight: np.ndarray,
    mark: np.ndarray,
    touched: np.ndarray,
    nt: int,
    p_min: float,
    p_max: float,
) -> float:
    """``logit p <- logit p + delta / weight`` (a weighted mean of the rays' log-odds) for every
    touched cell, clamped; resets the scratch arrays and returns the entropy change in bits."""
    dh = 0.0
    p_last = -1.0  # cells that share a prior share its log-odds and entropy
    logit_p = h_p = 0.0
    for j in range(nt):
        c = touched[j]
        p = prob_flat[c]
        if p != p_last:
            logit_p = math.log(p / (1.0 - p))
            h_p = binary_entropy_bits(p)
            p_last = p
        add = delta[c] / weight[c] if weight[c] > 0.0 else 0.0
        logit = logit_p + add
        # exp overflows to inf for very negative logits, which yields 0 and is clamped.
        post = clamp(1.0 / (1.0 + math.exp(-logit)), p_min, p_max)
        prob_flat[c] = post
        delta[c] = 0.0
        weight[c] = 0.0
        mark[c] = 0
        dh += binary_entropy_bits(post) - h_p
    return dh


@njit(cache=True, error_model="numpy")
def finish_in_place(prob_flat: np.ndarray, mark: np.ndarray, touched: np.ndarray, before: np.ndarray, nt: int) -> float:
    """For methods that wrote the grid ray by ray: reset ``mark``, return the entropy change."""
    dh = 0.0
    p0_last = p1_last = -1.0  # runs of equal values (a shared prior, a clamp) share their entropy
    h0 = h1 = 0.0
    for j in range(nt):
        c = touched[j]
        mark[c] = 0
        p0 = before[j]
        if p0 != p0_last:
            h0 = binary_entropy_bits(p0)
            p0_last = p0
        p1 = prob_flat[c]
        if p1 != p1_last:
            h1 = binary_entropy_bits(p1)
            p1_last = p1
        dh += h1 - h0
    return dh


def result(inp: ScanInput, nt: int, dh: float) -> ScanUpdate:
    """Package a kernel's output."""
    return ScanUpdate(float(dh), inp.touched[:nt].copy())
