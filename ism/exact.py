"""The exact inverse sensor model (Kaufman et al., ACC 2016).

* :func:`ray_posterior`: Proposition 1 for one ray in closed form, O(n) (eqs. 6-8).
* :func:`synergistic_update`: the scan ISM of eqs. 10-15, every ray against the map before the
  scan, fused by multiplying the odds ratios (the default, order-independent).
* :func:`sequential_update`: the scan ISM of eq. 9, ray after ray on the map the previous ray
  left (depends on the ray order).

A ray's reduced map is every cell it crosses up to ``z_max``. Cells entered before ``z_min``
(the blind zone) cannot be observed and are never written, but they still block the ray: an
obstacle there gives no return, so a max reading is partly explained by them. Beyond the grid
the ray continues through virtual cells at ``grid.outside_prior``, which are not written either.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from ism._checks import check_clamps, check_probability_array, check_vector
from ism.grid import OccupancyGrid
from ism.raycast import NO_STOP, ray_buffers, traverse
from ism.scan import (
    Pose,
    ScanUpdate,
    ScratchGuard,
    clamp,
    finish_in_place,
    finish_odds,
    multiply_odds,
    prepare_scan,
    result,
    touch,
)
from ism.sensor import BeamModel, SensorParams, reading_density, return_likelihood, return_terms

__all__ = ["ray_posterior", "synergistic_update", "sequential_update"]

# Numerical guard of the synergistic product: one ray's odds ratio stays within 2^+-250 (about
# 1e+-75), so that a certain ray (ratio 0 or inf) cannot make an undefined 0 * inf, and every
# factor fits one rescaling step of the product (see ism.scan.multiply_odds).
_FACTOR_LO, _FACTOR_HI = 2.0**-250, 2.0**250


@njit(cache=True, error_model="numpy")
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
    """Proposition 1 (eqs. 6-8) for the ``n`` ray cells, into ``out``, clamped to ``[lo, hi]``.

    ``as_ratio=False`` gives the posterior odds ``P(r_k = 1 | z) / P(r_k = 0 | z)``;
    ``as_ratio=True`` gives the odds ratio ``odds_post / odds_prior = (a_k + b_k f_k) / (a_k + c_k)``
    of eqs. 11-15, computed without the prior odds so that it stays exact for tiny priors (1 where
    the prior is 0 or 1). ``w`` and ``bf`` are scratch of ``n + 1`` entries. Returns False,
    writing nothing, when the evidence ``Z`` is 0 (the reading is impossible under the model).

    With ``w_k = b_k p_k f_k``, prefix ``a_k = sum_{i<k} w_i`` and suffix ``S_k = sum_{i>k} w_i``:
    ``P(r_k = 1 | z) = p_k (a_k + b_k f_k) / Z``, ``P(r_k = 0 | z) = ((1 - p_k) a_k + S_k) / Z``
    and ``c_k = S_k / (1 - p_k)``.
    """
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


def ray_posterior(
    prior: np.ndarray, likelihood: np.ndarray, p_min: float = 1e-4, p_max: float = 1.0 - 1e-4
) -> np.ndarray:
    """Posterior occupancy of one ray's cells given one reading (Proposition 1, eqs. 6-8).

    :param prior: ``P(r_k = 1)`` of the ray cells in order of distance, shape ``(n,)``, in [0, 1].
    :param likelihood: ``f_1(z) .. f_{n+1}(z)``, shape ``(n + 1,)``, finite and >= 0; the last entry
        is the likelihood of the reading when no cell is occupied.
    :param p_min: lower clamp of the posterior.
    :param p_max: upper clamp of the posterior.
    :return: ``P(r_k = 1 | z)`` clamped to ``[p_min, p_max]``; the (clamped) prior where the
        evidence is 0.
    """
    p = check_probability_array(check_vector(prior, "prior"), "prior")
    f = check_vector(likelihood, "likelihood", p.size + 1)
    if np.any(f < 0.0):
        raise ValueError(f"likelihood must be >= 0, found {f[f < 0.0][0]}")
    p_min, p_max = check_clamps(p_min, p_max)
    top = float(f.max()) if f.size else 0.0
    if top > 1e300 / (p.size + 1):
        f = f / top  # the posterior does not depend on the likelihood's scale; this keeps the sums finite
    n = p.size
    odds = np.empty(n, dtype=np.float64)
    w = np.empty(n + 1, dtype=np.float64)
    bf = np.empty(n + 1, dtype=np.float64)
    if not ray_posterior_odds(p, f, n, w, bf, odds, p_min / (1.0 - p_min), p_max / (1.0 - p_max), False):
        return np.clip(p, p_min, p_max)
    return np.clip(odds / (1.0 + odds), p_min, p_max)


@njit(cache=True, inline="always")
def exact_work(m: int, sequential: bool, p_min: float, p_max: float) -> tuple:
    """A scan's per-ray scratch for rays of up to ``m`` cells (``prior``, ``a_``, ``bf``) and the
    bounds of its odds (:func:`exact_ray`'s ``lo``, ``hi``)."""
    prior = np.empty(m, dtype=np.float64)
    a_ = np.empty(m, dtype=np.float64)
    bf = np.empty(m, dtype=np.float64)
    if sequential:
        lo, hi = p_min / (1.0 - p_min), p_max / (1.0 - p_max)
    else:
        lo, hi = _FACTOR_LO, _FACTOR_HI
    return prior, a_, bf, lo, hi


@njit(cache=True, error_model="numpy", inline="always")
def exact_ray(
    prob_flat: np.ndarray,
    cells: np.ndarray,
    entry: np.ndarray,
    n: int,
    z: float,
    sensor_params: SensorParams,
    terms: tuple,
    p_min: float,
    p_max: float,
    outside_prior: float,
    sequential: bool,
    lo: float,
    hi: float,
    prior: np.ndarray,
    a_: np.ndarray,
    bf: np.ndarray,
    ratio: np.ndarray,
    expo: np.ndarray,
    mark: np.ndarray,
    touched: np.ndarray,
    before: np.ndarray,
    nt: int,
) -> int:
    """One ray of :func:`exact_scan` on its traversed cells (``cells[:n]``, flat indices, -1 beyond
    the grid; ``entry[:n]`` in metres), whatever traversal listed them (a 2-D grid's or a voxel
    grid's); returns the touched count after it. The two passes are described at
    :func:`exact_scan`; ``lo``, ``hi`` bound the odds (the map's in sequential, the ratio's else)."""
    z_min = sensor_params.z_min_m
    is_return = z < sensor_params.z_max_m
    # Forward: b_k, w_k = b_k p_k f_k and the prefix a_k (eqs. 6-8); the observable cells are
    # recorded in ray order, and forgotten again if the evidence is 0.
    nt_ray = nt
    b = 1.0
    z_total = 0.0
    for k in range(n):
        c = cells[k]
        d = entry[k]
        p = prob_flat[c] if c >= 0 else outside_prior
        f = return_likelihood(z, d, sensor_params, terms) if is_return else reading_density(z, d, sensor_params)
        prior[k] = p
        a_[k] = z_total
        bf[k] = b * f
        z_total += p * bf[k]
        b *= 1.0 - p
        if c >= 0 and d >= z_min:
            if sequential and mark[c] == 0:
                before[nt] = p
            nt = touch(c, nt, mark, touched)
    w_none = b * reading_density(z, math.inf, sensor_params)
    z_total += w_none
    if not z_total > 0.0:  # the reading is impossible under the model: the ray changes nothing
        for j in range(nt_ray, nt):
            mark[touched[j]] = 0
        return nt_ray
    # Backward: the suffix S_k, the posterior odds or the odds ratio, into the map or the product.
    suffix = w_none
    for k in range(n - 1, -1, -1):
        a = a_[k]
        p = prior[k]
        if sequential:
            free = (1.0 - p) * a + suffix
            value = p * (a + bf[k]) / free if free > 0.0 else hi
        elif 0.0 < p < 1.0:
            free = a + suffix / (1.0 - p)
            value = (a + bf[k]) / free if free > 0.0 else hi
        else:
            value = 1.0
        odds = clamp(value, lo, hi)  # inf / inf from overflowing likelihoods lands on lo
        suffix += p * bf[k]
        c = cells[k]
        if c >= 0 and entry[k] >= z_min:
            if sequential:
                prob_flat[c] = clamp(odds / (1.0 + odds), p_min, p_max)
            else:
                multiply_odds(c, odds, ratio, expo)
    return nt


@njit(cache=True, error_model="numpy")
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
    """One scan through the exact ray ISM; returns ``(cells touched, entropy change in bits)``.

    Synergistic (eqs. 10-15): every ray reads the map before the scan and multiplies its cells'
    evidence by the odds ratio ``(a_k + b_k f_k) / (a_k + c_k)``; the product is clamped once,
    at the end.
    Sequential (eq. 9): every ray reads and writes the (clamped) map in turn.

    A ray's reduced map holds every cell it crosses up to ``z_max``: blind-zone cells (entered
    before ``z_min``) block it like any other, and so do cells beyond the grid at
    ``outside_prior`` (skipped when it is 0). Only the observable grid cells are written.

    Each ray takes two passes over its cells (:func:`exact_ray`), with the results of
    :func:`likelihood_into` followed by :func:`ray_posterior_odds`, bit for bit: the traversal's
    cells forward (prior, likelihood, the prefix ``a_k``, recording the cell), then backward (the
    suffix and the odds, fused into the map or the scan's product).
    """
    z_min = sensor_params.z_min_m
    z_max = sensor_params.z_max_m
    outside = outside_prior > 0.0
    cells, entry, exit_ = ray_buffers(geometry, z_max, outside)
    prior, a_, bf, lo, hi = exact_work(cells.size, sequential, p_min, p_max)
    terms = return_terms(sensor_params)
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
        nt = exact_ray(
            prob_flat, cells, entry, n, z, sensor_params, terms, p_min, p_max, outside_prior, sequential, lo, hi,
            prior, a_, bf, ratio, expo, mark, touched, before, nt,
        )  # fmt: skip
    if sequential:
        return nt, finish_in_place(prob_flat, mark, touched, before, nt)
    return nt, finish_odds(prob_flat, ratio, expo, mark, touched, nt, p_min, p_max)


def _exact(
    grid: OccupancyGrid,
    pose: Pose,
    angles_rad: npt.ArrayLike,
    ranges_m: npt.ArrayLike,
    sensor: BeamModel,
    sequential: bool,
) -> ScanUpdate:
    inp = prepare_scan(grid, pose, angles_rad, ranges_m, sensor)
    with ScratchGuard(grid):
        nt, dh = exact_scan(
            *inp.scan_args(),
            sensor.kernel_params(),
            grid.p_min,
            grid.p_max,
            grid.outside_prior,
            sequential,
            grid._scratch("ratio"),
            grid._scratch("expo"),
            grid._scratch("mark"),
            inp.touched,
            grid._scratch("before"),
        )
    return result(inp, nt, dh)


def synergistic_update(
    grid: OccupancyGrid, pose: Pose, angles_rad: npt.ArrayLike, ranges_m: npt.ArrayLike, sensor: BeamModel
) -> ScanUpdate:
    """Update ``grid`` in place with one scan by the synergistic exact scan ISM (eqs. 10-15).

    Every ray's posterior comes from Proposition 1 against the map before the scan; a cell
    crossed by rays ``L`` gets ``odds_post = odds_prior * prod_{l in L} [odds(P(r_l | z_l)) /
    odds_prior]``, each ratio computed as the paper's ``(a + b f) / (a + c)`` and kept within
    ``2^+-250``, then is clamped once to ``[grid.p_min, grid.p_max]``. Order-independent.

    :param grid: the map, updated in place.
    :param pose: sensor ``(x_m, y_m, heading_rad)``.
    :param angles_rad: ray angles relative to the heading, shape ``(n_rays,)``.
    :param ranges_m: one reading per ray (see :func:`ism.scan.prepare_scan` for max readings).
    :param sensor: the beam model.
    :return: the entropy change in bits and the cells touched.
    """
    return _exact(grid, pose, angles_rad, ranges_m, sensor, sequential=False)


def sequential_update(
    grid: OccupancyGrid, pose: Pose, angles_rad: npt.ArrayLike, ranges_m: npt.ArrayLike, sensor: BeamModel
) -> ScanUpdate:
    """Update ``grid`` in place with one scan, ray after ray, by Proposition 1 (eq. 9).

    Each ray starts from the map the previous ray left, so the result depends on the ray order
    (this is what the first author's code does). Parameters as :func:`synergistic_update`.
    """
    return _exact(grid, pose, angles_rad, ranges_m, sensor, sequential=True)
