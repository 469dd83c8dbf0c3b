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
    grid: OccupancyGrid, x_m: float, y_m: float, angle_rad: float, max_range_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(rows, cols, entry_m, exit_m)`` of the cells the ray crosses, by merging crossings."""
    with np.errstate(over="ignore", divide="ignore"):  # near-axis rays: crossings at +-inf are fine
        return _traverse_ray_numpy(grid, x_m, y_m, angle_rad, max_range_m)


def _traverse_ray_numpy(
    grid: OccupancyGrid, x_m: float, y_m: float, angle_rad: float, max_range_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rows, cols = grid.shape
    res = grid.resolution_m
    dx, dy = np.cos(angle_rad), np.sin(angle_rad)
    gx, gy = (x_m - grid.origin_m[0]) / res, (y_m - grid.origin_m[1]) / res
    t_lo, t_hi = 0.0, max_range_m / res
    for g, d, size in ((gx, dx, cols), (gy, dy, rows)):
        if d == 0.0:
            if not 0.0 <= g < size:
                return _empty()
            continue
        ta, tb = sorted(((0.0 - g) / d, (size - g) / d))
        t_lo, t_hi = max(t_lo, ta), min(t_hi, tb)
    if not t_hi > t_lo:
        return _empty()
    crossings = [np.array([t_lo, t_hi])]
    for g, d, size in ((gx, dx, cols), (gy, dy, rows)):
        if d != 0.0:
            t = (np.arange(size + 1) - g) / d
            crossings.append(t[(t > t_lo) & (t < t_hi)])
    t = np.unique(np.concatenate(crossings))
    keep = np.diff(t) > 1e-9
    mid = 0.5 * (t[:-1] + t[1:])[keep]
    col = np.clip(np.floor(gx + mid * dx).astype(np.int64), 0, cols - 1)
    row = np.clip(np.floor(gy + mid * dy).astype(np.int64), 0, rows - 1)
    return row, col, t[:-1][keep] * res, t[1:][keep] * res


def _empty() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    e = np.empty(0)
    return e.astype(np.int64), e.astype(np.int64), e, e


def likelihood_numpy(sensor: BeamModel, entry_m: np.ndarray, z: float) -> np.ndarray:
    """``f_1(z) .. f_{n+1}(z)`` of ism.md section 5, vectorised, with the full Gaussian."""
    s = sensor
    n = entry_m.size
    if z >= s.z_max_m:
        return np.concatenate([np.full(n, s.w_max), [s.q_max]])
    uniform = 1.0 / (s.z_max_m - s.z_min_m)
    d = entry_m
    sig = s.sigma_a_m + s.sigma_b_per_m * d**2
    norm = 0.5 * (erf((s.z_max_m - d) / (sig * np.sqrt(2.0))) - erf((s.z_min_m - d) / (sig * np.sqrt(2.0))))
    gauss = np.exp(-0.5 * ((z - d) / sig) ** 2) / (sig * np.sqrt(2.0 * np.pi) * norm)
    short = np.zeros(n)
    w_rand = np.full(n, 1.0 - s.w_hit - s.w_short)
    if s.w_short > 0.0:
        lam = s.lambda_short
        room = d > s.z_min_m
        with np.errstate(divide="ignore", invalid="ignore"):
            short = np.where(room & (z < d), lam * np.exp(-lam * (z - s.z_min_m)) / -np.expm1(-lam * (d - s.z_min_m)), 0.0)
        w_rand = np.where(room, w_rand, w_rand + s.w_short)
    f = (1.0 - s.w_max) * (s.w_hit * gauss + s.w_short * short + w_rand * uniform)
    return np.concatenate([f, [(1.0 - s.q_max) * uniform]])


def synergistic_update_numpy(
    grid: OccupancyGrid, pose: tuple[float, float, float], angles_rad: np.ndarray, ranges_m: np.ndarray,
    sensor: BeamModel,
) -> float:
    """The synergistic exact scan update (eqs. 10-15) in NumPy; updates ``grid``, returns the entropy change."""
    x, y, heading = pose
    z_all = sensor.normalize_readings(ranges_m, len(angles_rad))
    flat = grid.prob.reshape(-1)
    cols = grid.shape[1]
    prior_map = flat.copy()
    delta = np.zeros_like(flat)
    touched = np.zeros(flat.size, dtype=bool)
    odds_min = grid.p_min / (1.0 - grid.p_min)
    odds_max = grid.p_max / (1.0 - grid.p_max)
    for angle, z in zip(angles_rad, z_all):
        if z < sensor.z_min_m:
            continue
        row, col, entry, _ = traverse_ray_numpy(grid, x, y, heading + angle, sensor.z_max_m)
        seen = entry >= sensor.z_min_m
        cells = (row * cols + col)[seen]
        if cells.size == 0:
            continue
        p = prior_map[cells]
        f = likelihood_numpy(sensor, entry[seen], z)
        b = np.concatenate([[1.0], np.cumprod(1.0 - p)])
        w = np.concatenate([b[:-1] * p * f[:-1], [b[-1] * f[-1]]])
        if not w.sum() > 0.0:
            continue
        a = np.concatenate([[0.0], np.cumsum(w[:-2])]) if cells.size > 1 else np.zeros(1)
        suffix = np.cumsum(w[::-1])[::-1][1:]
        occupied, free = p * a + w[:-1], (1.0 - p) * a + suffix
        with np.errstate(divide="ignore"):
            odds = np.clip(np.where(free > 0.0, occupied / np.where(free > 0.0, free, 1.0), np.inf), odds_min, odds_max)
        np.add.at(delta, cells, np.log(odds) - np.log(p / (1.0 - p)))
        touched[cells] = True
    before = prior_map[touched]
    logit = np.log(before / (1.0 - before)) + delta[touched]
    flat[touched] = np.clip(1.0 / (1.0 + np.exp(-logit)), grid.p_min, grid.p_max)

    def h(q: np.ndarray) -> np.ndarray:
        return -(q * np.log2(q) + (1.0 - q) * np.log2(1.0 - q))

    return float(np.sum(h(flat[touched]) - h(before)))
