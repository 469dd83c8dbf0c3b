"""The synergistic exact scan update in plain NumPy, written independently of the kernels.

It is the baseline of ``scripts/benchmark.py`` and an oracle in the tests: its traversal merges
the sorted boundary crossings of a ray and classifies each piece by its midpoint (instead of
stepping cell to cell), its likelihood evaluates the full truncated Gaussian (no cut-off), and
Proposition 1 uses cumulative products and sums. Slow by design; use :func:`ism.update_scan`.
"""

from __future__ import annotations

import numpy as np
from scipy.special import erf

from ism.grid import OccupancyGrid
from ism.sensor import BeamModel

__all__ = ["traverse_ray_numpy", "likelihood_numpy", "synergistic_update_numpy"]


def traverse_ray_numpy(
    grid: OccupancyGrid, x_m: float, y_m: float, angle_rad: float, max_range_m: float, outside: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(rows, cols, entry_m, exit_m)`` of the cells the ray crosses, by merging crossings.

    With ``outside`` the ray is not clipped to the grid, and rows and columns beyond it are returned
    as they are (negative or past the edge).
    """
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):  # near-axis rays: crossings at inf
        return _traverse_ray_numpy(grid, x_m, y_m, angle_rad, max_range_m, outside)


def _traverse_ray_numpy(
    grid: OccupancyGrid, x_m: float, y_m: float, angle_rad: float, max_range_m: float, outside: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rows, cols = grid.shape
    res = grid.resolution_m
    dx, dy = np.cos(angle_rad), np.sin(angle_rad)
    # The same convention as ism.raycast: rounding residues of axis directions are 0.
    snap = 8.0 * np.finfo(float).eps * max(1.0, abs(angle_rad))
    if abs(dx) < snap:
        dx, dy = 0.0, float(np.sign(dy))
    elif abs(dy) < snap:
        dx, dy = float(np.sign(dx)), 0.0
    gx, gy = (x_m - grid.origin_m[0]) / res, (y_m - grid.origin_m[1]) / res
    t_lo, t_hi = 0.0, max_range_m / res
    in_lo, in_hi = t_lo, t_hi
    for g, d, size in ((gx, dx, cols), (gy, dy, rows)):
        if d == 0.0:
            if not 0.0 <= g < size:
                return _empty()
            continue
        ta, tb = sorted(((0.0 - g) / d, (size - g) / d))
        in_lo, in_hi = max(in_lo, ta), min(in_hi, tb)
    if not in_hi > in_lo:
        return _empty()  # the ray never meets the grid
    if not outside:
        t_lo, t_hi = in_lo, in_hi
    crossings = [np.array([t_lo, t_hi])]
    for g, d in ((gx, dx), (gy, dy)):
        if d != 0.0:
            ends = sorted((g + t_lo * d, g + t_hi * d))
            t = (np.arange(np.floor(ends[0]), np.ceil(ends[1]) + 1) - g) / d
            crossings.append(t[(t > t_lo) & (t < t_hi)])
    t = np.unique(np.concatenate(crossings))
    keep = np.diff(t) > 1e-9
    mid = 0.5 * (t[:-1] + t[1:])[keep]
    col = np.floor(gx + mid * dx).astype(np.int64)
    row = np.floor(gy + mid * dy).astype(np.int64)
    if not outside:
        col, row = np.clip(col, 0, cols - 1), np.clip(row, 0, rows - 1)
    return row, col, t[:-1][keep] * res, t[1:][keep] * res


def _empty() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    e = np.empty(0)
    return e.astype(np.int64), e.astype(np.int64), e, e


def likelihood_numpy(sensor: BeamModel, entry_m: np.ndarray, z: float) -> np.ndarray:
    """``f_1(z) .. f_{n+1}(z)`` of the beam model, vectorised, with the full Gaussian; a hit in the
    blind zone (entry before ``z_min``) gives a max reading with probability 1."""
    s = sensor
    n = entry_m.size
    blind = entry_m < s.z_min_m
    if z >= s.z_max_m:
        return np.concatenate([np.where(blind, 1.0, s.w_max), [s.q_max]])
    uniform = 1.0 / (s.z_max_m - s.z_min_m)
    d = entry_m
    sig = s.sigma_a_m + s.sigma_linear * d + s.sigma_b_per_m * d**2
    norm = 0.5 * (erf((s.z_max_m - d) / (sig * np.sqrt(2.0))) - erf((s.z_min_m - d) / (sig * np.sqrt(2.0))))
    with np.errstate(invalid="ignore", divide="ignore"):  # blind cells may have norm 0; masked below
        gauss = np.exp(-0.5 * ((z - d) / sig) ** 2) / (sig * np.sqrt(2.0 * np.pi) * norm)
    short = np.zeros(n)
    w_rand = np.full(n, max(1.0 - s.w_hit - s.w_short, 0.0))  # 0.9 + 0.1 leaves -2.8e-17
    if s.w_short > 0.0:
        lam = s.lambda_short_per_m
        room = d > s.z_min_m
        with np.errstate(divide="ignore", invalid="ignore"):
            short = np.where(
                room & (z < d), lam * np.exp(-lam * (z - s.z_min_m)) / -np.expm1(-lam * (d - s.z_min_m)), 0.0
            )
        w_rand = np.where(room, w_rand, w_rand + s.w_short)
    with np.errstate(invalid="ignore"):
        f = np.where(blind, 0.0, (1.0 - s.w_max) * (s.w_hit * gauss + s.w_short * short + w_rand * uniform))
    return np.concatenate([f, [(1.0 - s.q_max) * uniform]])


def synergistic_update_numpy(
    grid: OccupancyGrid,
    pose: tuple[float, float, float],
    angles_rad: np.ndarray,
    ranges_m: np.ndarray,
    sensor: BeamModel,
) -> float:
    """The synergistic exact scan update (eqs. 10-15) in NumPy; updates ``grid``, returns the entropy change.

    Same model as :func:`ism.synergistic_update`: blind-zone cells and cells beyond the grid (at
    ``grid.outside_prior``) take part in each ray's posterior but are not written; each ray's odds
    ratio (kept within ``2^+-250``) is summed in log space and the cell is clamped once, at the end.
    """
    x, y, heading = pose
    z_all = sensor.normalize_readings(ranges_m, len(angles_rad))
    flat = grid.prob.reshape(-1)
    rows, cols = grid.shape
    prior_map = flat.copy()
    log_ratio = np.zeros_like(flat)
    touched = np.zeros(flat.size, dtype=bool)
    outside = grid.outside_prior > 0.0
    for angle, z in zip(angles_rad, z_all):
        if z < sensor.z_min_m:
            continue
        row, col, entry, _ = traverse_ray_numpy(grid, x, y, heading + angle, sensor.z_max_m, outside)
        if entry.size == 0:
            continue
        inside = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        cells = np.where(inside, row * cols + col, -1)
        p = np.where(inside, prior_map[np.where(inside, cells, 0)], grid.outside_prior)
        f = likelihood_numpy(sensor, entry, z)
        b = np.concatenate([[1.0], np.cumprod(1.0 - p)])
        w = np.concatenate([b[:-1] * p * f[:-1], [b[-1] * f[-1]]])
        if not w.sum() > 0.0:
            continue
        a = np.concatenate([[0.0], np.cumsum(w[:-2])])
        suffix = np.cumsum(w[::-1])[::-1][1:]
        bf = b[:-1] * f[:-1]
        # The paper's odds ratio (a + b f) / (a + c) of eqs. 11-15, with c = S / (1 - p).
        with np.errstate(divide="ignore", invalid="ignore"):
            c = suffix / (1.0 - p)
            factor = np.where(a + c > 0.0, (a + bf) / np.where(a + c > 0.0, a + c, 1.0), np.inf)
        factor = np.clip(factor, 2.0**-250, 2.0**250)
        write = inside & (entry >= sensor.z_min_m)
        np.add.at(log_ratio, cells[write], np.log(factor[write]))
        touched[cells[write]] = True
    before = prior_map[touched]
    lo, hi = np.log(grid.p_min / (1.0 - grid.p_min)), np.log(grid.p_max / (1.0 - grid.p_max))
    logit = np.clip(np.log(before / (1.0 - before)) + log_ratio[touched], lo, hi)
    flat[touched] = np.clip(1.0 / (1.0 + np.exp(-logit)), grid.p_min, grid.p_max)

    def h(q: np.ndarray) -> np.ndarray:
        return -(q * np.log2(q) + (1.0 - q) * np.log2(1.0 - q))

    return float(np.sum(h(flat[touched]) - h(before)))
