"""Expected information gain of a scan before it is taken (docs: The model and its math, model.md; ism.md section 6).

A ray's outcomes partition what the sensor can report: "a return in ``[lo, hi)``" for the pieces
of ``[z_min, z_max)`` that the ray cells (and the stretches before and after them) cut out, plus
"max reading". ``P(o | first hit k)`` is the beam model integrated over the piece in closed form
(:func:`ism.sensor.return_mass`), so the outcomes of each ``k`` sum to 1. Each outcome's
posterior is Proposition 1 (eqs. 6-8) with the likelihood vector ``P(o | .)``, and

    IG = sum_o P(o) * sum_k [H(p_k) - H(P(r_k = 1 | o))]

over the ray's observable grid cells (blind-zone cells are in the forward model but are never
written; cells beyond the grid are not counted). This is the mutual information between the
cells (marginally) and the reported piece; the map's clamps are not applied. A scan's gain sums
its rays, which treats them as independent, as the scan ISM does (section 3).

Two methods:

``"exact"``: every outcome's posterior in full, O(n^2) per ray of n cells.

``"banded"``: with ``w_short = 0`` the likelihood of outcome ``o`` is ``U_o c_k + g_o(k)``,
where ``U_o c_k`` is the uniform floor (``c_k`` depends only on whether cell ``k`` is blind or
"nothing") and the Gaussian part ``g_o`` is below ``BAND_TOLERANCE`` (1e-9) of the floor beyond a
band of cells around the piece (about 7 sigma for the lidar); leaving it out there moves every
likelihood entry by at most that factor, which the bound accounts for. Outside the band the
posteriors are closed-form in one scalar ``s_o = U_o / P(o)``: before it ``P(r_k | o) = s_o p_k v_k``, after it
``p_k (1 - s_o q_k)``, with ``v`` and ``q`` prefix/suffix sums of the ray. The band is evaluated
exactly, cells with ``p_k > 1/2`` exactly, and the other cells by a first-order series through
prefix sums, O(n * band) per ray. The series are of second order with a bounded third-order
remainder: before the band ``H(y) = -y log2 y + (y - y^2 / 2) / ln 2 - R`` with
``0 <= R <= y^3 / (3 ln 2)`` for ``y <= 1/2`` (the middle of that range is taken); after it
``H(p (1 - d)) = H(p) - H'(p) p d - p d^2 / (2 ln 2 (1 - p)) + R`` with
``|R| <= 32 p |d|^3 / (27 ln 2)`` for ``p, |d| <= 1/2``. Where a condition fails, that part of the
outcome is evaluated exactly. The bound, weighted by ``P(o)`` and summed,
is returned with the gain: ``|banded - exact| <= bound`` up to rounding.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

from ism._checks import check_pose, check_vector
from ism.grid import OccupancyGrid, binary_entropy_bits
from ism.raycast import NO_STOP, ray_buffers, traverse
from ism.sampling import sigma_at
from ism.sensor import _UNIT_NORM, BeamModel, SensorParams, _phi_between, max_reading_mass, return_mass

__all__ = ["GAIN_METHODS", "Gain", "ray_gain", "scan_gain", "scan_gains"]

GAIN_METHODS = ("exact", "banded")

_LN2 = math.log(2.0)
_SQRT2 = math.sqrt(2.0)

#: The banded method leaves out a cell's Gaussian term where it is below this fraction of the floor
#: (the band; see :func:`_band_m`); its effect is part of the stated bound.
BAND_TOLERANCE = 1e-9


class Gain(NamedTuple):
    """Expected information gain in bits and, for the banded method, its error bound (0 for exact)."""

    bits: float
    bound_bits: float


@njit(cache=True)
def _outcome_pieces(entry: np.ndarray, exit_: np.ndarray, n: int, z_min: float, z_max: float, out: np.ndarray) -> int:
    """Boundaries of the return pieces into ``out``; returns their count ``m`` (``m + 1`` boundaries).

    Piece ``j`` is ``[out[j], out[j + 1])``: the stretch before the first cell, each cell's span and
    any gap between two cells, the stretch after the last one, each clipped to ``[z_min, z_max)``;
    empty pieces are dropped. ``out`` needs ``2 n + 3`` entries.
    """
    m = 0
    out[0] = z_min
    for i in range(2 * n):
        b = entry[i >> 1] if i % 2 == 0 else exit_[i >> 1]
        b = min(max(b, z_min), z_max)
        if b > out[m]:
            m += 1
            out[m] = b
    if z_max > out[m]:
        m += 1
        out[m] = z_max
    return m


@njit(cache=True)
def _outcome_term(prior: np.ndarray, lik: np.ndarray, n: int, observable: np.ndarray, a: np.ndarray) -> float:
    """``P(o) * sum_k [H(p_k) - H(P(r_k | o))]`` over the observable cells (Proposition 1)."""
    b = 1.0
    z = 0.0
    for k in range(n):
        a[k] = z
        z += b * prior[k] * lik[k]
        b *= 1.0 - prior[k]
    z += b * lik[n]
    if not z > 0.0:
        return 0.0
    total = 0.0
    b = 1.0
    for k in range(n):
        p = prior[k]
        if observable[k]:
            post = p * (a[k] + b * lik[k]) / z
            total += binary_entropy_bits(p) - binary_entropy_bits(min(post, 1.0))
        b *= 1.0 - p
    return z * total


@njit(cache=True)
def ray_gain_exact(
    prior: np.ndarray,
    entry: np.ndarray,
    exit_: np.ndarray,
    n: int,
    observable: np.ndarray,
    params: SensorParams,
    lik: np.ndarray,
    a: np.ndarray,
    pieces: np.ndarray,
) -> float:
    """The exact gain of one ray, O(n^2): every outcome's posterior in full."""
    z_min, z_max = params.z_min_m, params.z_max_m
    w_max, q_max = params.w_max, params.q_max
    m = _outcome_pieces(entry, exit_, n, z_min, z_max, pieces)
    gain = 0.0
    for j in range(m):
        lo, hi = pieces[j], pieces[j + 1]
        for k in range(n):
            lik[k] = return_mass(lo, hi, entry[k], params)
        lik[n] = return_mass(lo, hi, math.inf, params)
        gain += _outcome_term(prior, lik, n, observable, a)
    for k in range(n):
        lik[k] = max_reading_mass(entry[k], z_min, z_max, w_max, q_max)
    lik[n] = q_max
    return gain + _outcome_term(prior, lik, n, observable, a)


# Rows of the banded method's scratch ``work`` (shape ``(24, n + 1)``, one column per ray cell).
_B, _PI, _C, _BIG_C = 0, 1, 2, 3  # the floor: b_k, pi_k = b_k p_k, c_k, C_k = sum_{i<k} pi_i c_i
_X, _Q = 4, 5  # posterior per unit s before the band (s x_k) and after it (p_k (1 - s q_k))
_PX, _PY, _PW, _P3, _PM = 6, 7, 8, 9, 10  # prefix sums before the band: x, x log2 x, x^2, x^3, max x
_SH, _SD, _S2, _S3, _SQ = 11, 12, 13, 14, 15  # suffix sums after it: H(p), H'(p) p q, p q^2/(1-p), p|q|^3, max|q|
_SIG, _G_SCALE, _CDF, _CDF_AT, _G_BAND = 16, 17, 18, 19, 20  # the Gaussian term per cell
_HP, _HD, _HIGH = 21, 22, 23  # H(p_k), H'(p_k) of the observable cells; those with p_k > 1/2, in order

# The steps that run once per ray take row views of ``work``; the steps that run once per outcome
# index it directly, because every array a numba function is handed costs a reference count there.


@njit(cache=True, inline="always")
def _floor_sums(
    prior: np.ndarray, entry: np.ndarray, n: int, z_min: float, c_in: float, c_none: float, work: np.ndarray
) -> float:
    """The uniform floor along the ray, shared by every outcome; returns ``E_0``.

    ``b_k = prod_{i<k} (1 - p_i)``, ``pi_k = b_k p_k`` (``pi_{n+1} = b_{n+1}``), the floor per unit
    ``U`` ``c_k`` (0 in the blind zone, ``c_none`` for "nothing"), ``C_k = sum_{i<k} pi_i c_i`` and
    the evidence per unit ``U`` ``E_0 = sum_k pi_k c_k``. With them the posteriors outside the band
    are closed-form in ``s = U / P(o)``: ``s x_k`` before it, with ``x_k = p_k (C_k + b_k c_k)``, and
    ``p_k (1 - s q_k)`` after it, with ``q_k = E_k - b_k c_k`` and the suffix ``E_k = sum_{i>=k} pi_i c_i``.
    """
    b_, pi, c, big_c, x, q = work[_B], work[_PI], work[_C], work[_BIG_C], work[_X], work[_Q]
    b = 1.0
    acc = 0.0
    for k in range(n):
        b_[k] = b
        pi[k] = b * prior[k]
        c[k] = 0.0 if entry[k] < z_min else c_in
        big_c[k] = acc
        acc += pi[k] * c[k]
        b *= 1.0 - prior[k]
    b_[n] = b
    pi[n] = b
    c[n] = c_none
    e_total = acc + b * c_none  # E_0
    suffix = b * c_none  # E_k as k runs down
    for k in range(n - 1, -1, -1):
        suffix += pi[k] * c[k]
        q[k] = suffix - b_[k] * c[k]
        x[k] = prior[k] * (big_c[k] + b_[k] * c[k])
    return e_total


@njit(cache=True, inline="always")
def _before_band_sums(prior: np.ndarray, observable: np.ndarray, n: int, work: np.ndarray) -> tuple:
    """The prefix sums of the series before the band, the prior entropies, and the cells kept exact.

    Over the observable cells with ``0 < p_k <= 1/2`` ("low"): ``sum x``, ``sum x log2 x``,
    ``sum x^2``, ``sum x^3`` and ``max x`` before each cell. ``H(p_k)`` and ``H'(p_k)`` of every
    observable cell, and the indices of those with ``p_k > 1/2``, which are evaluated exactly outside
    the band. Returns ``(sum of H(p_k), number of observable cells, number with p_k > 1/2)``.
    """
    x, px, py, pw, p3, pm = work[_X], work[_PX], work[_PY], work[_PW], work[_P3], work[_PM]
    hp, hd, high = work[_HP], work[_HD], work[_HIGH]
    px[0] = py[0] = pw[0] = p3[0] = pm[0] = 0.0
    h_obs = 0.0
    n_obs = 0
    n_high = 0
    for k in range(n):
        p = prior[k]
        n_obs += observable[k]
        if observable[k] and p > 0.5:  # evaluated exactly outside the band
            high[n_high] = k
            n_high += 1
        low = observable[k] and 0.0 < p <= 0.5
        px[k + 1], py[k + 1], pw[k + 1], p3[k + 1], pm[k + 1] = px[k], py[k], pw[k], p3[k], pm[k]
        if low:
            xk = x[k]
            px[k + 1] += xk
            if xk > 0.0:
                py[k + 1] += xk * math.log2(xk)
            pw[k + 1] += xk * xk
            p3[k + 1] += xk * xk * xk
            pm[k + 1] = max(pm[k], xk)
        if observable[k]:
            if 0.0 < p < 1.0:  # H(p) and H'(p) from the same two logs
                lp, lq = math.log2(p), math.log2(1.0 - p)
                hp[k], hd[k] = -p * lp - (1.0 - p) * lq, lq - lp
            else:
                hp[k], hd[k] = 0.0, 0.0
            h_obs += hp[k]
    return h_obs, n_obs, n_high


@njit(cache=True, inline="always")
def _after_band_sums(prior: np.ndarray, observable: np.ndarray, n: int, work: np.ndarray) -> None:
    """The suffix sums of the series after the band, over the low cells from each cell on:
    ``sum H(p)``, ``sum H'(p) p q``, ``sum p q^2 / (1 - p)``, ``sum p |q|^3`` and ``max |q|``."""
    q, hp, hd = work[_Q], work[_HP], work[_HD]
    sh, sd, s2, s3, sq = work[_SH], work[_SD], work[_S2], work[_S3], work[_SQ]
    sh[n] = sd[n] = s2[n] = s3[n] = sq[n] = 0.0
    for k in range(n - 1, -1, -1):
        p = prior[k]
        sh[k], sd[k], s2[k], s3[k], sq[k] = sh[k + 1], sd[k + 1], s2[k + 1], s3[k + 1], sq[k + 1]
        if observable[k] and 0.0 < p <= 0.5:
            qk = q[k]
            sh[k] += hp[k]
            sd[k] += hd[k] * p * qk
            s2[k] += p * qk * qk / (1.0 - p)
            s3[k] += p * abs(qk) ** 3
            sq[k] = max(sq[k + 1], abs(qk))


@njit(cache=True, inline="always")
def _gauss_scales(entry: np.ndarray, n: int, params: SensorParams, work: np.ndarray) -> None:
    """The Gaussian term of every cell in range: ``1 / (sqrt(2) sigma(d_k))``, so that
    ``Phi((z - d_k) / sigma) = erfc((d_k - z) sig_k) / 2``, and its weight ``(1 - w_max) w_hit / norm_k``
    with the truncation normaliser once per cell; no cell's CDF value is cached yet."""
    sig, g_scale, cdf_at = work[_SIG], work[_G_SCALE], work[_CDF_AT]
    z_min, z_max, w_hit = params.z_min_m, params.z_max_m, params.w_hit
    sigma_a, sigma_lin, sigma_b = params.sigma_a_m, params.sigma_linear, params.sigma_b_per_m
    for k in range(n):
        cdf_at[k] = -1.0
        if entry[k] >= z_min and w_hit > 0.0:
            d = entry[k]
            sd_k = sigma_at(d, sigma_a, sigma_lin, sigma_b)
            sig[k] = 1.0 / (_SQRT2 * sd_k)
            norm = 1.0  # the truncation normaliser is 1.0 in double this far from both ends
            if z_max - d < _UNIT_NORM * sd_k or d - z_min < _UNIT_NORM * sd_k:
                norm = _phi_between((z_min - d) / sd_k, (z_max - d) / sd_k)
            g_scale[k] = (1.0 - params.w_max) * w_hit / norm


@njit(cache=True, inline="always")
def _band(entry: np.ndarray, n: int, lo: float, hi: float, band_m: float, k0: int, k1: int) -> tuple:
    """The band of the piece ``[lo, hi)``: the cells ``k0 <= k < k1`` entered within ``band_m`` of it,
    moved on from the previous piece's band (the pieces and the entries both increase)."""
    while k0 < n and entry[k0] < lo - band_m:
        k0 += 1
    k1 = max(k1, k0)
    while k1 < n and entry[k1] < hi + band_m:
        k1 += 1
    return k0, k1


@njit(cache=True, inline="always")
def _band_evidence(
    entry: np.ndarray,
    z_min: float,
    w_hit: float,
    lo: float,
    hi: float,
    j: int,
    k0: int,
    k1: int,
    work: np.ndarray,
    z: float,
) -> float:
    """The evidence ``P(o)`` of the piece ``j``, ``[lo, hi)``: ``z`` (the floor's, ``U E_0``) plus
    ``pi_k g_k`` over the band, with each band cell's Gaussian mass in the piece ``g_k`` into row
    ``_G_BAND`` (from column 0). A piece's upper CDF value is the next piece's lower one, so each cell
    needs one erfc per piece."""
    for k in range(k0, k1):
        gk = 0.0
        if entry[k] >= z_min and w_hit > 0.0:  # not c[k] > 0: with w_hit = 1 the floor is 0
            sig = work[_SIG, k]
            fa = work[_CDF, k] if work[_CDF_AT, k] == j else 0.5 * math.erfc((entry[k] - lo) * sig)
            fb = 0.5 * math.erfc((entry[k] - hi) * sig)
            work[_CDF, k], work[_CDF_AT, k] = fb, j + 1
            gk = work[_G_SCALE, k] * max(fb - fa, 0.0)
        work[_G_BAND, k - k0] = gk
        z += work[_PI, k] * gk
    return z


@njit(cache=True, inline="always")
def _entropy_before_band(
    s: float, k0: int, observable: np.ndarray, work: np.ndarray, n_high: int, h_post: float, err: float
) -> tuple:
    """``h_post`` plus the posterior entropies of the cells before the band, ``P(r_k | o) = s x_k``,
    and ``err`` plus the bound of the series there.

    Where every ``s x_k <= 1/2``: the low cells by the series through the prefix sums,
    ``H(y) = -y log2 y + (y - y^2 / 2) / ln 2 - R`` with ``0 <= R <= y^3 / (3 ln 2)`` (the middle of
    that range is taken, so half of it is the bound), and the cells with ``p_k > 1/2`` exactly.
    Otherwise every observable cell exactly.
    """
    if s * work[_PM, k0] <= 0.5:
        xs = work[_PX, k0]
        if xs > 0.0:
            r3 = s * s * s * work[_P3, k0] / (3.0 * _LN2)
            h_post += (
                -s * math.log2(s) * xs - s * work[_PY, k0] + (s * xs - 0.5 * s * s * work[_PW, k0]) / _LN2 - 0.5 * r3
            )
            err += 0.5 * r3
        for i in range(n_high):
            k = int(work[_HIGH, i])
            if k >= k0:
                break
            h_post += binary_entropy_bits(min(s * work[_X, k], 1.0))
    else:
        for k in range(k0):
            if observable[k]:
                h_post += binary_entropy_bits(min(s * work[_X, k], 1.0))
    return h_post, err


@njit(cache=True, inline="always")
def _entropy_in_band(
    prior: np.ndarray, observable: np.ndarray, u: float, z: float, k0: int, k1: int, work: np.ndarray, h_post: float
) -> float:
    """``h_post`` plus the posterior entropies of the band cells by Proposition 1 in full, with
    ``a_k = U C_k`` plus the Gaussian mass of the band cells before ``k``."""
    a_g = 0.0
    for k in range(k0, k1):
        gk = work[_G_BAND, k - k0]
        if observable[k]:
            post = prior[k] * (u * work[_BIG_C, k] + a_g + work[_B, k] * (u * work[_C, k] + gk)) / z
            h_post += binary_entropy_bits(min(post, 1.0))
        a_g += work[_PI, k] * gk
    return h_post


@njit(cache=True, inline="always")
def _entropy_after_band(
    s: float,
    k1: int,
    n: int,
    prior: np.ndarray,
    observable: np.ndarray,
    work: np.ndarray,
    n_high: int,
    h_post: float,
    err: float,
) -> tuple:
    """``h_post`` plus the posterior entropies of the cells after the band,
    ``P(r_k | o) = p_k (1 - s q_k)``, and ``err`` plus the bound of the series there.

    Where every ``s |q_k| <= 1/2``: the low cells by the series through the suffix sums,
    ``H(p (1 - d)) = H(p) - H'(p) p d - p d^2 / (2 ln 2 (1 - p)) + R`` with
    ``|R| <= 32 p |d|^3 / (27 ln 2)`` (the bound), and the cells with ``p_k > 1/2`` exactly.
    Otherwise every observable cell exactly.
    """
    if s * work[_SQ, k1] <= 0.5:
        h_post += work[_SH, k1] - s * work[_SD, k1] - s * s * work[_S2, k1] / (2.0 * _LN2)
        err += 32.0 * s * s * s * work[_S3, k1] / (27.0 * _LN2)
        for i in range(n_high - 1, -1, -1):
            k = int(work[_HIGH, i])
            if k < k1:
                break
            h_post += binary_entropy_bits(min(prior[k] * (1.0 - s * work[_Q, k]), 1.0))
    else:
        for k in range(k1, n):
            if observable[k]:
                h_post += binary_entropy_bits(min(max(prior[k] * (1.0 - s * work[_Q, k]), 0.0), 1.0))
    return h_post, err


@njit(cache=True, inline="always")
def _max_reading_term(
    prior: np.ndarray, entry: np.ndarray, n: int, observable: np.ndarray, params: SensorParams, work: np.ndarray
) -> float:
    """The max reading's term, exactly: no band, one O(n) pass (in rows ``_X`` and ``_Q``, free by now)."""
    lik = work[_X]
    for k in range(n):
        lik[k] = max_reading_mass(entry[k], params.z_min_m, params.z_max_m, params.w_max, params.q_max)
    lik[n] = params.q_max
    return _outcome_term(prior, lik, n, observable, work[_Q])


@njit(cache=True)
def ray_gain_banded(
    prior: np.ndarray,
    entry: np.ndarray,
    exit_: np.ndarray,
    n: int,
    observable: np.ndarray,
    params: SensorParams,
    band_m: float,
    tolerance: float,
    work: np.ndarray,
    pieces: np.ndarray,
) -> tuple:
    """The banded gain of one ray and its error bound (module docstring), O(n * band).

    ``work`` is scratch of shape ``(24, n + 1)``; beyond ``band_m`` from a piece every cell's
    Gaussian mass in it is below ``tolerance`` times the floor's (:func:`_band_m`).
    """
    z_min, z_max, w_hit = params.z_min_m, params.z_max_m, params.w_hit
    c_in = (1.0 - params.w_max) * max(1.0 - w_hit - params.w_short, 0.0)  # floor per unit U, a cell in range
    c_none = 1.0 - params.q_max
    span = z_max - z_min
    # Shared by every outcome: the floor, the sums of the series outside the band, the Gaussian's scales.
    e_total = _floor_sums(prior, entry, n, z_min, c_in, c_none, work)
    h_obs, n_obs, n_high = _before_band_sums(prior, observable, n, work)
    _after_band_sums(prior, observable, n, work)
    _gauss_scales(entry, n, params, work)
    # Left out beyond the band: every likelihood entry is within a factor 1 + tol of the kept one,
    # so every posterior and its complement are too, and each cell's entropy moves by at most
    # tol (H + (1 + tol) / ln 2) <= 2.5 tol; with the evidence's own factor: (1 + 2.5) tol per cell.
    left_out = 3.5 * tolerance * (1.0 + tolerance) ** 2 * n_obs
    # One outcome per return piece: its band, its evidence, the posterior entropies before, in and
    # after the band.
    m = _outcome_pieces(entry, exit_, n, z_min, z_max, pieces)
    gain = 0.0
    bound = 0.0
    k0 = 0
    k1 = 0
    for j in range(m):
        lo, hi = pieces[j], pieces[j + 1]
        u = (hi - lo) / span
        k0, k1 = _band(entry, n, lo, hi, band_m, k0, k1)
        z = _band_evidence(entry, z_min, w_hit, lo, hi, j, k0, k1, work, u * e_total)
        if not z > 0.0:
            continue
        s = u / z
        h_post, err = _entropy_before_band(s, k0, observable, work, n_high, 0.0, 0.0)
        h_post = _entropy_in_band(prior, observable, u, z, k0, k1, work, h_post)
        h_post, err = _entropy_after_band(s, k1, n, prior, observable, work, n_high, h_post, err)
        gain += z * (h_obs - h_post)
        bound += z * (err + left_out)
    return gain + _max_reading_term(prior, entry, n, observable, params, work), bound


@njit(cache=True)
def gain_work(size: int) -> tuple:
    """Scratch for rays of up to ``size`` cells: ``(prior, observable, lik, a, pieces, work)``."""
    return (
        np.empty(size + 1),
        np.empty(size + 1, dtype=np.bool_),
        np.empty(size + 1),
        np.empty(size + 1),
        np.empty(2 * size + 3),
        np.empty((24, size + 1)),
    )


@njit(cache=True, inline="always")
def traversed_ray_gain(
    prob_flat: np.ndarray,
    cells: np.ndarray,
    entry: np.ndarray,
    exit_: np.ndarray,
    n: int,
    params: SensorParams,
    outside_prior: float,
    banded: bool,
    band_m: float,
    tolerance: float,
    scratch: tuple,
) -> tuple:
    """The gain (and bound) of one ray on its traversed cells (``cells[:n]``, -1 beyond the grid),
    whatever traversal listed them (a 2-D grid's or a voxel grid's)."""
    prior, observable, lik, a, pieces, work = scratch
    for k in range(n):
        ck = cells[k]
        prior[k] = prob_flat[ck] if ck >= 0 else outside_prior
        observable[k] = ck >= 0 and entry[k] >= params.z_min_m
    if banded:
        return ray_gain_banded(prior, entry, exit_, n, observable, params, band_m, tolerance, work, pieces)
    return ray_gain_exact(prior, entry, exit_, n, observable, params, lik, a, pieces), 0.0


@njit(cache=True)
def scan_gain_kernel(
    prob_flat: np.ndarray,
    geometry: tuple,
    poses: np.ndarray,
    angles_rad: np.ndarray,
    params: SensorParams,
    outside_prior: float,
    banded: bool,
    band_m: float,
    tolerance: float,
    gains: np.ndarray,
    bounds: np.ndarray,
) -> None:
    """Gain of a scan from each pose of ``poses`` ``(N, 3)`` on the map ``prob_flat``, into ``gains``/``bounds``."""
    outside = outside_prior > 0.0
    cells, entry, exit_ = ray_buffers(geometry, params.z_max_m, outside)
    scratch = gain_work(cells.size)
    for i in range(poses.shape[0]):
        g_sum = 0.0
        b_sum = 0.0
        for r in range(angles_rad.size):
            n = traverse(poses[i, 0], poses[i, 1], poses[i, 2] + angles_rad[r], params.z_max_m, geometry, NO_STOP,
                         False, outside, cells, entry, exit_)  # fmt: skip
            if n == 0:
                continue
            g, bnd = traversed_ray_gain(prob_flat, cells, entry, exit_, n, params, outside_prior, banded, band_m,
                                        tolerance, scratch)  # fmt: skip
            g_sum += g
            b_sum += bnd
        gains[i] = g_sum
        bounds[i] = b_sum


def _band_m(sensor: BeamModel, tolerance: float = BAND_TOLERANCE) -> float:
    """Distance from a piece beyond which every cell's Gaussian mass in it is below ``tolerance`` times
    the uniform floor's mass there.

    The truncated Gaussian's density is at most ``2 w_hit / (sqrt(2 pi) sigma_min)`` (its normaliser
    is >= 1/2 for a mean in range) times ``exp(-t^2 / (2 sigma^2))`` at distance ``t``, with
    ``sigma <= sigma(z_max)`` (every term of ``sigma(d)`` grows with ``d``, so ``sigma(z_min)`` is its
    least value and ``sigma(z_max)`` its largest); the floor's density is ``w_rand / (z_max - z_min)``.
    """
    w_hit = sensor.w_hit
    w_rand = max(1.0 - w_hit - sensor.w_short, 0.0)
    if w_hit == 0.0:
        return 0.0
    if w_rand == 0.0:
        return math.inf
    s_min = float(sensor.sigma_m(sensor.z_min_m))
    s_max = float(sensor.sigma_m(sensor.z_max_m))
    peak = 2.0 * w_hit / (math.sqrt(2.0 * math.pi) * s_min)
    floor = w_rand / (sensor.z_max_m - sensor.z_min_m)
    return s_max * math.sqrt(2.0 * (max(math.log(peak / floor), 0.0) + math.log(1.0 / tolerance))) * (1.0 + 1e-12)


def _check_method(method: str, sensor: BeamModel) -> bool:
    if method not in GAIN_METHODS:
        raise ValueError(f"method must be one of {GAIN_METHODS}, got {method!r}")
    if method == "banded" and sensor.w_short > 0.0:
        raise ValueError(
            f"method 'banded' needs sensor.w_short == 0 (the short-reading term is not banded), got {sensor.w_short}; "
            "use method='exact'"
        )
    return method == "banded"


def ray_gain(
    prior: npt.ArrayLike, entry_m: npt.ArrayLike, exit_m: npt.ArrayLike, sensor: BeamModel, method: str = "exact"
) -> Gain:
    """Expected information gain of one ray over its cells (all observable unless entered before ``z_min``).

    :param prior: occupancy of the ray cells in order, shape ``(n,)``, in ``[0, 1]``.
    :param entry_m: entry distance of each cell, increasing from ``>= 0``, below ``z_max``.
    :param exit_m: exit distance of each cell, at most the next cell's entry (equal for a contiguous ray).
    :param sensor: the beam model.
    :param method: ``"exact"`` or ``"banded"``.
    """
    if not isinstance(sensor, BeamModel):
        raise TypeError(f"sensor must be an ism.BeamModel, got {type(sensor).__name__}")
    banded = _check_method(method, sensor)
    p = check_vector(prior, "prior")
    if np.any((p < 0.0) | (p > 1.0)):
        raise ValueError("prior must hold probabilities in [0, 1]")
    d = check_vector(entry_m, "entry_m", p.size)
    e = check_vector(exit_m, "exit_m", p.size)
    if p.size and (
        d[0] < 0.0 or d[-1] >= sensor.z_max_m or np.any(e < d) or np.any(e[:-1] > d[1:]) or e[-1] > sensor.z_max_m
    ):
        raise ValueError(
            f"cells must follow each other along the ray within [0, z_max_m] = [0, {sensor.z_max_m}]: "
            "entry_m[k] <= exit_m[k] <= entry_m[k + 1]"
        )
    n = p.size
    observable = d >= sensor.z_min_m
    pieces = np.empty(2 * n + 3)
    if banded:
        g, bnd = ray_gain_banded(
            p,
            d,
            e,
            n,
            observable,
            sensor.kernel_params(),
            _band_m(sensor),
            BAND_TOLERANCE,
            np.empty((24, n + 1)),
            pieces,
        )
        return Gain(float(g), float(bnd))
    g = ray_gain_exact(p, d, e, n, observable, sensor.kernel_params(), np.empty(n + 1), np.empty(n + 1), pieces)
    return Gain(float(g), 0.0)


def scan_gains(
    grid: OccupancyGrid, poses: npt.ArrayLike, angles_rad: npt.ArrayLike, sensor: BeamModel, method: str = "banded"
) -> tuple[np.ndarray, np.ndarray]:
    """Expected information gain of a scan from each of several candidate poses, on the map as it is.

    :param grid: the map (read only).
    :param poses: ``(N, 3)`` sensor poses ``(x_m, y_m, heading_rad)``.
    :param angles_rad: ray angles relative to the heading.
    :param sensor: the beam model.
    :param method: ``"exact"`` or ``"banded"``.
    :return: ``(gains_bits, bounds_bits)``, each ``(N,)``.
    """
    if not isinstance(grid, OccupancyGrid):
        raise TypeError(f"grid must be an ism.OccupancyGrid, got {type(grid).__name__}")
    if not isinstance(sensor, BeamModel):
        raise TypeError(f"sensor must be an ism.BeamModel, got {type(sensor).__name__}")
    banded = _check_method(method, sensor)
    arr = np.asarray(poses, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3 or not np.all(np.isfinite(arr)):
        raise ValueError(f"poses must be a finite (N, 3) array of (x_m, y_m, heading_rad), got shape {arr.shape}")
    angles = check_vector(angles_rad, "angles_rad")
    gains = np.empty(arr.shape[0])
    bounds = np.empty(arr.shape[0])
    scan_gain_kernel(
        grid.prob.reshape(-1),
        grid.geometry(),
        np.ascontiguousarray(arr),
        angles,
        sensor.kernel_params(),
        grid.outside_prior,
        banded,
        _band_m(sensor),
        BAND_TOLERANCE,
        gains,
        bounds,
    )
    return gains, bounds


def scan_gain(
    grid: OccupancyGrid,
    pose: tuple[float, float, float],
    angles_rad: npt.ArrayLike,
    sensor: BeamModel,
    method: str = "banded",
) -> Gain:
    """Expected information gain of one scan from ``pose`` (see :func:`scan_gains`)."""
    gains, bounds = scan_gains(grid, [check_pose(pose)], angles_rad, sensor, method)
    return Gain(float(gains[0]), float(bounds[0]))
