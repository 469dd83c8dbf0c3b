"""Every scan update, bit for bit, against a frozen copy of the kernels as they stood before
they were tuned for speed (the straightforward loops: traversal, then likelihood, then
Proposition 1, then fusion; one pass per step).

The copy below is deliberately left as it was: any change to the live kernels that moves a single
bit of a probability, of the entropy change or of the list of touched cells fails here. Only
docstrings were dropped.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

import ism
from ism.grid import OccupancyGrid, binary_entropy_bits, cell_centre_world, to_grid_units
from ism.scan import prepare_scan
from ism.sensor import SensorParams

_SLIVER = 1e-9
NO_STOP = np.zeros(1, dtype=np.bool_)
_AXIS_SNAP_ULPS = 8.0 * 2.220446049250313e-16
_SQRT2 = math.sqrt(2.0)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
_UNIT_NORM = 8.5
_RESCALE_HI = 2.0**256
_RESCALE_LO = 2.0**-256
_RESCALE = 2.0**512
_LN2 = math.log(2.0)
_LN_RESCALE = 512.0 * _LN2
_FACTOR_LO, _FACTOR_HI = 2.0**-250, 2.0**250
_EXP_UNDERFLOW_X2 = 1500.0
_LOGIT_FRONT = math.log(0.3 / 0.7)


# ----------------------------------------------------------------------------- the frozen copy
@njit(cache=True)
def max_cells_per_ray(rows: int, cols: int, max_range_cells: float, outside: bool) -> int:
    bound = math.sqrt(2.0) * max_range_cells + 3.0  # in float: a huge range must not overflow an int
    if not outside:
        bound = min(bound, rows + cols + 1.0)
    return int(bound)


@njit(cache=True)
def ray_buffers(geometry: tuple, max_range_m: float, outside: bool) -> tuple:
    rows, cols, _, _, res = geometry
    m = max_cells_per_ray(rows, cols, max_range_m / res, outside)
    return np.empty(m, dtype=np.int64), np.empty(m, dtype=np.float64), np.empty(m, dtype=np.float64)


@njit(cache=True, inline="always")
def _slab(g: float, d: float, size: int, t_lo: float, t_hi: float) -> tuple:
    if d == 0.0:
        if g < 0.0 or g >= size:
            return 0.0, -1.0
        return t_lo, t_hi
    ta = (0.0 - g) / d
    tb = (size - g) / d
    if ta > tb:
        ta, tb = tb, ta
    return max(t_lo, ta), min(t_hi, tb)


@njit(cache=True, inline="always")
def ray_direction(angle_rad: float) -> tuple:
    dx = math.cos(angle_rad)
    dy = math.sin(angle_rad)
    snap = _AXIS_SNAP_ULPS * max(1.0, abs(angle_rad))
    if abs(dx) < snap:
        return 0.0, 1.0 if dy > 0.0 else -1.0
    if abs(dy) < snap:
        return 1.0 if dx > 0.0 else -1.0, 0.0
    return dx, dy


@njit(cache=True)
def traverse(
    x_m: float,
    y_m: float,
    angle_rad: float,
    max_range_m: float,
    geometry: tuple,
    stop: np.ndarray,
    use_stop: bool,
    outside: bool,
    cells: np.ndarray,
    entry_m: np.ndarray,
    exit_m: np.ndarray,
) -> int:
    rows, cols, origin_x, origin_y, resolution_m = geometry
    dx, dy = ray_direction(angle_rad)
    gx, gy = to_grid_units(x_m, y_m, origin_x, origin_y, resolution_m)
    t_lo = 0.0
    t_hi = max_range_m / resolution_m
    # The part of the ray inside the grid box [0, cols] x [0, rows] (slab method). A ray that
    # never meets the grid has no cell to report, even through the grid's continuation.
    in_lo, in_hi = _slab(gx, dx, cols, t_lo, t_hi)
    in_lo, in_hi = _slab(gy, dy, rows, in_lo, in_hi)
    if not in_hi > in_lo:
        return 0
    if not outside:
        t_lo, t_hi = in_lo, in_hi

    px = gx + t_lo * dx if t_lo > 0.0 else gx
    py = gy + t_lo * dy if t_lo > 0.0 else gy
    col = int(math.floor(px))
    row = int(math.floor(py))
    # A start on a boundary, heading to lower indices, lies in the lower cell.
    if dx < 0.0 and px == col:
        col -= 1
    if dy < 0.0 and py == row:
        row -= 1
    if not outside:
        col = min(max(col, 0), cols - 1)
        row = min(max(row, 0), rows - 1)

    step_x = 1 if dx > 0.0 else -1
    step_y = 1 if dy > 0.0 else -1
    inv_dx = 1.0 / dx if dx != 0.0 else math.inf
    inv_dy = 1.0 / dy if dy != 0.0 else math.inf
    # Boundary crossings are computed from integer boundaries, never accumulated, so they do not drift.
    t_x = ((col + 1 if dx > 0.0 else col) - gx) * inv_dx if dx != 0.0 else math.inf
    t_y = ((row + 1 if dy > 0.0 else row) - gy) * inv_dy if dy != 0.0 else math.inf

    n = 0
    t = t_lo
    while True:
        t_next = min(t_x, t_y, t_hi)
        if t_next - t > _SLIVER:
            idx = row * cols + col
            if outside and not (0 <= col < cols and 0 <= row < rows):
                idx = -1
            cells[n] = idx
            entry_m[n] = t * resolution_m
            exit_m[n] = t_next * resolution_m
            n += 1
            if use_stop and idx >= 0 and stop[idx]:
                break
        if t_next >= t_hi:
            break
        if t_x < t_y:
            col += step_x
            t_x = ((col + 1 if dx > 0.0 else col) - gx) * inv_dx
        elif t_y < t_x:
            row += step_y
            t_y = ((row + 1 if dy > 0.0 else row) - gy) * inv_dy
        else:
            col += step_x
            row += step_y
            t_x = ((col + 1 if dx > 0.0 else col) - gx) * inv_dx
            t_y = ((row + 1 if dy > 0.0 else row) - gy) * inv_dy
        if not outside and (col < 0 or col >= cols or row < 0 or row >= rows):
            break
        t = t_next
    return n


@njit(cache=True, inline="always")
def _w_rand(w_hit: float, w_short: float) -> float:
    return max(1.0 - w_hit - w_short, 0.0)


@njit(cache=True, inline="always")
def _obstacle_terms(z: float, d: float, params: SensorParams, uniform: float) -> float:
    z_min = params.z_min_m
    z_max = params.z_max_m
    w_short = params.w_short
    w_hit = params.w_hit
    value = 0.0
    if w_short > 0.0:
        if d > z_min:
            if z < d:
                lam = params.lambda_short_per_m
                value = w_short * lam * math.exp(-lam * (z - z_min)) / (-math.expm1(-lam * (d - z_min)))
        else:
            value = w_short * uniform
    if w_hit > 0.0:
        s = params.sigma_a_m + params.sigma_b_per_m * d * d
        x = (z - d) / s
        if x * x < params.cut_x2:
            norm = 1.0
            if z_max - d < _UNIT_NORM * s or d - z_min < _UNIT_NORM * s:
                norm = 0.5 * (math.erf((z_max - d) / (s * _SQRT2)) - math.erf((z_min - d) / (s * _SQRT2)))
            value += w_hit * math.exp(-0.5 * x * x) * _INV_SQRT_2PI / (s * norm)
    return value


@njit(cache=True, inline="always")
def reading_density(z: float, d: float, params: SensorParams) -> float:
    z_min = params.z_min_m
    z_max = params.z_max_m
    nothing = not (d < z_max)
    if z >= z_max:
        if nothing:
            return params.q_max
        if d < z_min:
            return 1.0
        return params.w_max
    if z < z_min:
        return 0.0
    uniform = 1.0 / (z_max - z_min)
    if nothing:
        return (1.0 - params.q_max) * uniform
    if d < z_min:
        return 0.0
    floor = (1.0 - params.w_max) * (_w_rand(params.w_hit, params.w_short) * uniform)
    return floor + (1.0 - params.w_max) * _obstacle_terms(z, d, params, uniform)


@njit(cache=True)
def likelihood_into(entry_m: np.ndarray, n: int, z: float, params: SensorParams, out: np.ndarray) -> None:
    z_min = params.z_min_m
    z_max = params.z_max_m
    if not z < z_max or z < z_min:
        for k in range(n):
            out[k] = reading_density(z, entry_m[k], params)
    else:
        uniform = 1.0 / (z_max - z_min)
        floor = (1.0 - params.w_max) * (_w_rand(params.w_hit, params.w_short) * uniform)
        for k in range(n):
            d = entry_m[k]
            if d < z_min or not d < z_max:
                out[k] = reading_density(z, d, params)
            else:
                out[k] = floor + (1.0 - params.w_max) * _obstacle_terms(z, d, params, uniform)
    out[n] = reading_density(z, math.inf, params)


@njit(cache=True, inline="always")
def clamp(p: float, p_min: float, p_max: float) -> float:
    return min(max(p_min, p), p_max)


@njit(cache=True, inline="always")
def touch(c: int, nt: int, mark: np.ndarray, touched: np.ndarray) -> int:
    if mark[c] == 0:
        mark[c] = 1
        touched[nt] = c
        return nt + 1
    return nt


@njit(cache=True, inline="always")
def multiply_odds(c: int, factor: float, ratio: np.ndarray, expo: np.ndarray) -> None:
    v = ratio[c] * factor
    hi = v > _RESCALE_HI
    lo = v < _RESCALE_LO
    # Branch-free: a rarely taken branch with a store costs more here than the arithmetic.
    ratio[c] = v * (1.0 / _RESCALE if hi else (_RESCALE if lo else 1.0))
    expo[c] += np.int64(hi) - np.int64(lo)


@njit(cache=True)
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
    odds_min = p_min / (1.0 - p_min)
    odds_max = p_max / (1.0 - p_max)
    ln_min = math.log(odds_min)
    ln_max = math.log(odds_max)
    dh = 0.0
    # sum ln((1 + o1)(1 - p0)) is taken as the log of products of 16 terms: each term lies in
    # [1 - p_max, 1 + odds_max], within 1e+-16, so a product of 16 cannot overflow.
    product = 1.0
    terms = 0
    for j in range(nt):
        c = touched[j]
        p0 = prob_flat[c]
        o0 = p0 / (1.0 - p0)
        ln_o0 = math.log(o0)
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


@njit(cache=True)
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
    dh = 0.0
    for j in range(nt):
        c = touched[j]
        p = prob_flat[c]
        add = delta[c] / weight[c] if weight[c] > 0.0 else 0.0
        logit = math.log(p / (1.0 - p)) + add
        # exp overflows to inf for very negative logits, which yields 0 and is clamped.
        post = clamp(1.0 / (1.0 + math.exp(-logit)), p_min, p_max)
        prob_flat[c] = post
        delta[c] = 0.0
        weight[c] = 0.0
        mark[c] = 0
        dh += binary_entropy_bits(post) - binary_entropy_bits(p)
    return dh


@njit(cache=True)
def finish_in_place(prob_flat: np.ndarray, mark: np.ndarray, touched: np.ndarray, before: np.ndarray, nt: int) -> float:
    dh = 0.0
    for j in range(nt):
        c = touched[j]
        mark[c] = 0
        dh += binary_entropy_bits(prob_flat[c]) - binary_entropy_bits(before[j])
    return dh


@njit(cache=True)
def ray_posterior_odds(
    prior: np.ndarray,
    likelihood: np.ndarray,
    n: int,
    w: np.ndarray,
    bf: np.ndarray,
    out: np.ndarray,
    lo: float,
    hi: float,
    as_ratio: bool,
) -> bool:
    b = 1.0
    z_total = 0.0
    for k in range(n):
        out[k] = z_total  # a_k, the prefix before cell k
        bf[k] = b * likelihood[k]
        w[k] = prior[k] * bf[k]
        z_total += w[k]
        b *= 1.0 - prior[k]
    w[n] = b * likelihood[n]
    z_total += w[n]
    if not z_total > 0.0:
        return False
    suffix = w[n]
    for k in range(n - 1, -1, -1):
        a = out[k]
        p = prior[k]
        if as_ratio:
            if 0.0 < p < 1.0:
                free = a + suffix / (1.0 - p)
                value = (a + bf[k]) / free if free > 0.0 else hi
            else:
                value = 1.0
        else:
            free = (1.0 - p) * a + suffix
            value = p * (a + bf[k]) / free if free > 0.0 else hi
        out[k] = clamp(value, lo, hi)  # inf / inf from overflowing likelihoods lands on lo
        suffix += w[k]
    return True


@njit(cache=True)
def exact_scan(
    prob_flat: np.ndarray,
    geometry: tuple,
    x_m: float,
    y_m: float,
    heading_rad: float,
    angles_rad: np.ndarray,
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
) -> tuple:
    z_min = sensor_params.z_min_m
    z_max = sensor_params.z_max_m
    outside = outside_prior > 0.0
    cells, entry, exit_ = ray_buffers(geometry, z_max, outside)
    m = cells.size
    prior = np.empty(m, dtype=np.float64)
    lik = np.empty(m + 1, dtype=np.float64)
    w = np.empty(m + 1, dtype=np.float64)
    bf = np.empty(m + 1, dtype=np.float64)
    out = np.empty(m, dtype=np.float64)
    if sequential:
        lo, hi = p_min / (1.0 - p_min), p_max / (1.0 - p_max)
    else:
        lo, hi = _FACTOR_LO, _FACTOR_HI
    nt = 0
    for r in range(angles_rad.size):
        z = ranges_m[r]
        if z < z_min:
            continue
        n = traverse(
            x_m, y_m, heading_rad + angles_rad[r], z_max, geometry, NO_STOP, False, outside, cells, entry, exit_
        )
        if n == 0:
            continue
        for k in range(n):
            c = cells[k]
            prior[k] = prob_flat[c] if c >= 0 else outside_prior
        likelihood_into(entry, n, z, sensor_params, lik)
        if not ray_posterior_odds(prior, lik, n, w, bf, out, lo, hi, not sequential):
            continue
        for k in range(n):
            c = cells[k]
            if c < 0 or entry[k] < z_min:
                continue
            if sequential and mark[c] == 0:
                before[nt] = prob_flat[c]
            nt = touch(c, nt, mark, touched)
            if sequential:
                prob_flat[c] = clamp(out[k] / (1.0 + out[k]), p_min, p_max)
            else:
                multiply_odds(c, out[k], ratio, expo)
    if sequential:
        return nt, finish_in_place(prob_flat, mark, touched, before, nt)
    return nt, finish_odds(prob_flat, ratio, expo, mark, touched, nt, p_min, p_max)


@njit(cache=True, inline="always")
def _centre_range(c: int, geometry: tuple, x_m: float, y_m: float) -> float:
    rows, cols, ox, oy, res = geometry
    cx, cy = cell_centre_world(c // cols, c % cols, ox, oy, res)
    return math.hypot(cx - x_m, cy - y_m)


@njit(cache=True)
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
    cells, entry, exit_ = ray_buffers(geometry, z_max, False)
    nt = 0
    for r in range(angles_rad.size):
        z = ranges_m[r]
        if z < z_min:
            continue
        is_return = z < z_max
        reach = min(z_max, z + 0.5 * alpha_m)
        nc = traverse(
            x_m, y_m, heading_rad + angles_rad[r], z_max, geometry, NO_STOP, False, False, cells, entry, exit_
        )
        for k in range(nc):
            if entry[k] < z_min:
                continue
            c = cells[k]
            dist = _centre_range(c, geometry, x_m, y_m)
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
    dh = finish_odds(prob_flat, ratio, expo, mark, touched, nt, p_min, p_max)
    return nt, dh


@njit(cache=True, inline="always")
def approx_cell_logit(zh: float, z: float, is_return: bool, s_m: float, peak: float) -> float:
    x2 = ((zh - z) / s_m) ** 2 if is_return else math.inf
    if x2 > _EXP_UNDERFLOW_X2:  # exp(-x2/2) is exactly 0: the constants, without exp and log
        if zh >= z:
            return math.nan  # far behind the return the model says 0.5: not observed
        return _LOGIT_FRONT
    g = math.exp(-0.5 * x2)
    p = 0.3 + (peak + 0.2) * g if zh < z else 0.5 + peak * g
    return math.log(p / (1.0 - p))


@njit(cache=True)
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
    peak = k_m * _INV_SQRT_2PI / s_m
    cells, entry, exit_ = ray_buffers(geometry, z_max, False)
    nt = 0
    for r in range(angles_rad.size):
        z = ranges_m[r]
        if z < z_min:
            continue
        is_return = z < z_max
        nc = traverse(
            x_m, y_m, heading_rad + angles_rad[r], z_max, geometry, NO_STOP, False, False, cells, entry, exit_
        )
        for k in range(nc):
            if entry[k] < z_min:
                continue
            c = cells[k]
            logit = approx_cell_logit(_centre_range(c, geometry, x_m, y_m), z, is_return, s_m, peak)
            if math.isnan(logit):
                continue
            nt = touch(c, nt, mark, touched)
            length = exit_[k] - entry[k]
            delta[c] += length * logit
            weight[c] += length
    dh = finish_weighted_logodds(prob_flat, delta, weight, mark, touched, nt, p_min, p_max)
    return nt, dh


# ----------------------------------------------------------------------------- the cases
SENSORS = {
    "lidar": ism.lidar(n_rays=48, max_range_m=3.0),
    "kinect": ism.kinect(n_rays=40),
    "kinect_noisy": ism.kinect(n_rays=33, max_range_m=2.0, sigma_b_per_m=0.05),
    "xtion": ism.xtion(n_rays=20),
    "hokuyo": ism.hokuyo(n_rays=60, max_range_m=2.5),
    "short": ism.lidar(n_rays=30, max_range_m=2.0, w_short=0.1, lambda_short_per_m=0.5, w_hit=0.8, w_max=0.02),
    "no_blind_zone": ism.lidar(n_rays=25, max_range_m=1.5, z_min_m=0.0, sigma_a_m=0.01),
    "hit_only": ism.lidar(n_rays=25, max_range_m=1.5, w_hit=1.0, sigma_a_m=0.02),
    "uniform_only": ism.lidar(n_rays=25, max_range_m=1.5, w_hit=0.0),
    "wide": ism.lidar(
        n_rays=17, max_range_m=1.2, z_min_m=0.3, sigma_a_m=0.2, sigma_b_per_m=0.1, w_hit=0.7, w_short=0.2
    ),
    "sharp": ism.lidar(n_rays=64, max_range_m=4.0, sigma_a_m=1e-3),
}
CLAMPS = [(1e-4, 1 - 1e-4), (1e-3, 0.99), (1e-12, 1 - 1e-12), (0.01, 0.97)]


def random_case(sensor: ism.BeamModel, seed: int) -> tuple[OccupancyGrid, list]:
    """A grid (uniform, random or mostly-prior map; outside_prior 0 or not) and four scans from
    inside it and once from outside it, with max readings, NaN, codes, returns in the blind zone
    and at z_min, and axis and diagonal rays."""
    rng = np.random.default_rng(seed)
    rows, cols = int(rng.integers(8, 60)), int(rng.integers(8, 60))
    res = float(rng.choice([0.05, 0.1, 0.037]))
    p_min, p_max = CLAMPS[seed % len(CLAMPS)]
    kind = seed % 3
    if kind == 0:
        prior = 0.5
    elif kind == 1:
        prior = rng.uniform(0.0, 1.0, (rows, cols))
    else:
        prior = np.where(rng.random((rows, cols)) < 0.3, rng.choice([p_min, p_max, 0.9, 0.02], (rows, cols)), 0.1)
    outside = float(rng.choice([0.0, 0.1, 0.5, 1e-3])) if seed % 2 else 0.0
    origin = (float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)))
    grid = OccupancyGrid((rows, cols), res, origin, prior=prior, p_min=p_min, p_max=p_max, outside_prior=outside)
    truth = rng.random((rows, cols)) < 0.08
    x0, x1, y0, y1 = grid.extent_m
    scans = []
    for s in range(4):
        if s == 3 and seed % 2:
            pose = (x0 - 0.3, float(rng.uniform(y0, y1)), float(rng.uniform(-3, 3)))
        else:
            pose = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)), float(rng.uniform(-4, 4)))
        angles = sensor.angles()
        if s == 2:
            angles = np.round(angles / (math.pi / 4)) * (math.pi / 4)  # axis and diagonal rays
        d = ism.cast_ranges(truth, grid, pose, angles, sensor.z_max_m)
        hit = np.isfinite(d)
        z = np.where(hit, d + rng.normal(0.0, 0.03, d.size), sensor.z_max_m)
        m = rng.random(z.size)
        z[m < 0.05] = np.inf
        z[(m >= 0.05) & (m < 0.08)] = np.nan
        z[(m >= 0.08) & (m < 0.11)] = sensor.z_max_m
        z[(m >= 0.11) & (m < 0.14)] = sensor.z_min_m * rng.random()  # a return in the blind zone
        z[(m >= 0.14) & (m < 0.16)] = sensor.z_min_m
        anywhere = (m >= 0.16) & (m < 0.25)
        z[anywhere] = rng.uniform(sensor.z_min_m, sensor.z_max_m, int(anywhere.sum()))
        if sensor.no_return is not None:
            z[(m >= 0.25) & (m < 0.28)] = sensor.no_return
        scans.append((pose, angles, np.abs(z)))
    return grid, scans


def frozen_update(grid: OccupancyGrid, pose, angles, ranges, sensor: ism.BeamModel, method: str) -> tuple:
    """One update through the frozen kernels, on fresh scratch arrays; returns (dh, cells)."""
    inp = prepare_scan(grid, pose, angles, ranges, sensor)
    size = grid.prob.size
    ratio, expo, mark = np.ones(size), np.zeros(size, dtype=np.int64), np.zeros(size, dtype=np.uint8)
    touched, before = np.zeros(size, dtype=np.int64), np.zeros(size)
    delta, weight = np.zeros(size), np.zeros(size)
    sp = sensor.kernel_params()
    z_min, z_max = sp.z_min_m, sp.z_max_m
    if method in ("exact", "sequential"):
        nt, dh = exact_scan(
            *inp.scan_args(),
            sp,
            grid.p_min,
            grid.p_max,
            grid.outside_prior,
            method == "sequential",
            ratio,
            expo,
            mark,
            touched,
            before,
        )
    elif method == "logodds":
        alpha = 2.0 * grid.resolution_m
        nt, dh = logodds_scan(
            *inp.scan_args(),
            z_min,
            z_max,
            0.7 / (1.0 - 0.7),
            0.4 / (1.0 - 0.4),
            alpha,
            grid.p_min,
            grid.p_max,
            ratio,
            expo,
            mark,
            touched,
        )
    else:
        scale = grid.resolution_m
        nt, dh = approx_scan(
            *inp.scan_args(),
            z_min,
            z_max,
            0.6 * scale,
            0.6 * scale,
            grid.p_min,
            grid.p_max,
            delta,
            weight,
            mark,
            touched,
        )
    return dh, touched[:nt].copy()


def bits(x) -> bytes:
    return np.asarray(x, dtype=np.float64).tobytes()


@pytest.mark.parametrize("method", list(ism.METHODS))
@pytest.mark.parametrize("name", list(SENSORS))
def test_updates_equal_the_frozen_kernels_bit_for_bit(name, method):
    sensor = SENSORS[name]
    for seed in range(4):
        grid, scans = random_case(sensor, 7919 * seed + len(name))
        frozen = grid.copy()
        for pose, angles, ranges in scans:
            got = ism.update_scan_cells(grid, pose, angles, ranges, sensor, method)
            dh, cells = frozen_update(frozen, pose, angles, ranges, sensor, method)
            assert bits(got.entropy_change_bits) == bits(dh)
            np.testing.assert_array_equal(got.flat_cells, cells)
            assert grid.prob.tobytes() == frozen.prob.tobytes()


def test_benchmark_scan_equals_the_frozen_kernels_bit_for_bit():
    # The map and scan of scripts/benchmark.py's 128 x 128 case: a closed room, lidar at its centre.
    rng = np.random.default_rng(0)
    cells, res = 128, 0.05
    sensor = ism.lidar(n_rays=64, max_range_m=0.5 * cells * res * math.sqrt(2.0))
    grid = OccupancyGrid((cells, cells), res, prior=0.1)
    truth = np.zeros((cells, cells), dtype=bool)
    truth[[0, -1], :] = truth[:, [0, -1]] = True
    truth[40, :100] = True
    pose = (3.1, 3.3, 0.3)
    d = ism.cast_ranges(truth, grid, pose, sensor.angles(), sensor.z_max_m)
    ranges = np.where(np.isfinite(d), d + rng.normal(0.0, 0.03, d.size), np.inf)
    for method in ism.METHODS:
        live, frozen = grid.copy(), grid.copy()
        for k in range(3):  # the second and third scan start from the first one's map
            got = ism.update_scan_cells(live, pose, sensor.angles() + 0.01 * k, ranges, sensor, method)
            dh, cells_ = frozen_update(frozen, pose, sensor.angles() + 0.01 * k, ranges, sensor, method)
            assert bits(got.entropy_change_bits) == bits(dh), method
            np.testing.assert_array_equal(got.flat_cells, cells_)
            assert live.prob.tobytes() == frozen.prob.tobytes(), method
