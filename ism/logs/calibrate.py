"""Fitting the beam model and the prior to a laser log (docs: calibration.md).

The exact model believes its sensor model and its prior, so on real data both must come from the
data. :func:`calibrate_log` fits, on the mapping scans of a log only:

- **the beam model** (``w_hit``, ``w_short``, ``lambda_short_per_m``, ``w_max``, ``q_max``, and
  ``sigma(d) = a + b d + c d^2``: ``sigma_a_m``, ``sigma_linear``, ``sigma_b_per_m``) by
  expectation-maximisation over the mixture (Thrun, Burgard & Fox, *Probabilistic Robotics*,
  Table 6.2), against the expected range of every ray (:func:`fit_beam_model`);
- **the prior per cell**, as an obstacle density per metre ``rho``: a cell of side ``res`` is
  occupied with probability ``1 - exp(-rho res)`` (:func:`prior_from_density`), so that a ray
  runs ``L`` metres through unknown cells unblocked with probability ``exp(-rho L)`` whatever the
  cell size. It is chosen by the exact model's own criterion, the evidence ``ln Z`` of scans the
  map did not see (:func:`ism.scan_log_evidence`), maximised with ``scipy.optimize``;
- **the pose error** of the corrected trajectory, as the range noise it produces: a position
  error of ``e_t`` moves every return by up to ``e_t``, which joins the floor ``a``, and a heading
  error ``e_h`` moves the point a beam meets at range ``d`` by ``e_h d`` along the surface, a
  range error of ``e_h d tan(incidence)``, which the linear term ``b d`` takes up (averaged over
  the incidences of the log). The two are fitted with the scanner's own noise, from which ranges
  alone cannot tell them apart.

**Why this split.** Every fit needs expected ranges, and a scan's expected ranges must come from a
map that did not see it: against its own map a scan's residuals are those of the scanner alone,
while a scan that the map did not see (a held-out scan) differs from the map by the pose error
too. So the mapping scans are split once more: every ``validation_every``-th of them is a
*validation scan*, kept out of the *fitting map* built from the others. EM runs on the validation
scans' readings against ranges cast on that map (its cells above 0.5 occupied), which gives the
beam model in closed-form steps; the prior, which EM cannot see (it changes which cells are
occupied, not the readings given them), is the one that maximises the validation scans' mean
``ln Z`` under the fitting map (bounded scalar search, one map per step). The two alternate with
re-mapping: the new beam model and prior make a new fitting map, whose expected ranges feed EM
again, until the validation score stops improving. Maximising ``ln Z`` in all nine parameters
directly would take one map per evaluation over hundreds of evaluations; EM needs none.

The fitting maps are made by one scan-update method (``method``): each method's maps are
calibrated on their own, as the prior, the expected ranges and the scores all depend on the map.
The beam model enters the exact methods' updates; for log-odds and the approximate model it is
the predictive model of their maps (the evidence that scores them).

The held-out scans of :func:`ism.logs.logmap.split_scans` are never passed here: the caller hands the
mapping scans only. Nothing in this module depends on a particular log: the bounds are physical
ranges of a laser scanner (:data:`BOUNDS`), the split is fixed, and the stopping rule is the
validation score.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from ism._checks import check_finite_scalar, check_positive_int
from ism.grid import OccupancyGrid
from ism.logs.carmen import LaserLog
from ism.logs.logmap import heldout_log_likelihood, map_log
from ism.raycast import cast_ranges
from ism.sensor import BeamModel
from ism.update import METHODS

__all__ = [
    "BOUNDS",
    "BeamFit",
    "Calibration",
    "apply_no_return",
    "FITTED_FIELDS",
    "calibrate_log",
    "calibration_record",
    "density_from_prior",
    "describe_calibration",
    "expected_ranges",
    "find_no_return_code",
    "fit_beam_model",
    "prior_from_density",
]

#: The range each fitted parameter is kept in: what a 2-D laser scanner with corrected poses can
#: physically have, not values read off any log. ``sigma_a_m`` from 1 mm (a scanner's range
#: resolution) to 1 m; ``sigma_linear`` up to 0.2 m per m (a heading error of 11 deg);
#: ``sigma_b_per_m`` up to 0.05 m per m^2 (a depth camera's is 1.4e-3); ``w_max`` up to 1/2 (a
#: scanner that mostly fails to return is not modelled); ``q_max`` from 1/2 (nothing in range
#: gives mostly max readings); the obstacle density from one obstacle per km to 50 per metre.
BOUNDS: dict[str, tuple[float, float]] = {
    "w_hit": (0.01, 0.99),
    "w_short": (0.0, 0.99),
    "lambda_short_per_m": (0.01, 50.0),
    "w_max": (1e-6, 0.5),
    "q_max": (0.5, 1.0 - 1e-6),
    "sigma_a_m": (1e-3, 1.0),
    "sigma_linear": (0.0, 0.2),
    "sigma_b_per_m": (0.0, 0.05),
    "obstacle_density_per_m": (1e-3, 50.0),
}
_SIGMA_KEYS = ("sigma_a_m", "sigma_linear", "sigma_b_per_m")
# A component's density below this counts as this in a log (a reading that no term explains).
_TINY = 1e-300


def _clip(name: str, value: float) -> float:
    lo, hi = BOUNDS[name]
    return float(min(max(value, lo), hi))


# ----------------------------------------------------------------------------- the prior
def prior_from_density(density_per_m: float, resolution_m: float) -> float:
    """The prior per cell of an obstacle density per metre: ``1 - exp(-rho res)``."""
    rho = check_finite_scalar(density_per_m, "density_per_m", positive=True)
    res = check_finite_scalar(resolution_m, "resolution_m", positive=True)
    return float(-math.expm1(-rho * res))


def density_from_prior(prior: float, resolution_m: float) -> float:
    """The obstacle density per metre of a prior per cell: ``-ln(1 - p) / res``."""
    p = check_finite_scalar(prior, "prior")
    if not 0.0 < p < 1.0:
        raise ValueError(f"prior must lie in (0, 1), got {p}")
    res = check_finite_scalar(resolution_m, "resolution_m", positive=True)
    return float(-math.log1p(-p) / res)


# ------------------------------------------------------------------------- no-return code
def find_no_return_code(ranges_m: np.ndarray) -> float | None:
    """The no-return code of a log, from its readings: the most frequent of the scans' largest
    readings, if it is also the largest reading of the log; else None (no code).

    A scanner writes one fixed value for "no return" (the Intel log 81.83 m, ACES 50.00 m); it
    is the top reading of every scan with a beam into open space, so it is the commonest top
    reading and nothing real lies above it. Real ranges vary from scan to scan, so in a log
    without a code the commonest top reading is not the largest one.
    """
    r = np.asarray(ranges_m, dtype=np.float64)
    if r.ndim != 2 or r.shape[0] < 1:
        raise ValueError(f"ranges_m must be a (n_scans, n_beams) array, got shape {r.shape}")
    finite = np.where(np.isfinite(r), r, -np.inf)
    tops = finite.max(axis=1)
    tops = tops[np.isfinite(tops)]
    if tops.size < 2:
        return None
    values, counts = np.unique(tops, return_counts=True)
    code = float(values[np.argmax(counts)])
    if counts.max() < 2 or code != float(finite.max()):
        return None
    return code


def apply_no_return(log: LaserLog, code_m: float | None) -> LaserLog:
    """A copy of ``log`` with every reading at or above ``code_m`` a max reading (``inf``)."""
    if code_m is None:
        return log
    code = check_finite_scalar(code_m, "no_return", positive=True)
    r = log.ranges_m.copy()
    r[r >= code] = np.inf
    return dataclasses.replace(log, ranges_m=r)


# ------------------------------------------------------------------------------------- EM
@dataclass(frozen=True)
class BeamFit:
    """The result of :func:`fit_beam_model`.

    :param sensor: the fitted beam model.
    :param loglik_per_ray: mean log-likelihood per ray of the readings given their expected
        ranges, under the fitted model (``ln`` of a density per metre for returns, of a
        probability for max readings).
    :param start_loglik_per_ray: the same under the model EM started from.
    :param iterations: EM iterations run.
    :param n_rays: rays used (returns closer than ``z_min`` and hits in the blind zone are left out).
    """

    sensor: BeamModel
    loglik_per_ray: float
    start_loglik_per_ray: float
    iterations: int
    n_rays: int


def _with(sensor: BeamModel, **changes) -> BeamModel:
    return dataclasses.replace(sensor, **changes)


def _hit_density(sensor: BeamModel, z: np.ndarray, d: np.ndarray, sigma: tuple) -> np.ndarray:
    """The truncated Gaussian ``Nt(z; d, sigma(d))`` of the beam model, with ``sigma = (a, b, c)``."""
    a, b, c = sigma
    hit_only = _with(sensor, w_hit=1.0, w_short=0.0, w_max=0.0, sigma_a_m=a, sigma_linear=b, sigma_b_per_m=c)
    return hit_only.pdf(z, d)


def _short_density(sensor: BeamModel, z: np.ndarray, d: np.ndarray, lam: float) -> np.ndarray:
    """The short-reading exponential of the beam model at rate ``lam`` (uniform where ``d = z_min``)."""
    return _with(sensor, w_hit=0.0, w_short=1.0, w_max=0.0, lambda_short_per_m=lam).pdf(z, d)


def _loglik(sensor: BeamModel, z: np.ndarray, d: np.ndarray) -> float:
    return float(np.sum(np.log(np.maximum(sensor.pdf(z, d), _TINY))))


def fit_beam_model(
    readings_m: np.ndarray,
    expected_m: np.ndarray,
    sensor: BeamModel,
    max_iterations: int = 200,
    tolerance: float = 1e-6,
) -> BeamFit:
    """Maximum-likelihood beam model for readings with known expected ranges, by EM over the mixture.

    For a ray whose expected range (first hit) is ``d`` in ``[z_min, z_max)``, a max reading has
    probability ``w_max`` and a return ``z`` the density ``(1 - w_max) [w_hit Nt(z; d, sigma(d)) +
    w_short Short(z; d) + w_rand U(z)]``; with nothing in range (``d = inf``), a max reading has
    probability ``q_max``. The E-step gives each return its responsibilities (hit, short, random);
    the M-step sets ``w_max`` and ``q_max`` to their max-reading fractions and ``w_hit``, ``w_short``
    to the mean responsibilities (in closed form), and ``(a, b, c)`` and ``lambda_short`` to the
    maxima of their weighted log-likelihoods (``scipy.optimize``, within :data:`BOUNDS`). Each step
    raises the likelihood; EM stops when the mean log-likelihood per ray gains less than
    ``tolerance``. ``z_min``, ``z_max`` and the no-return code are the sensor's and stay fixed.
    EM starts from ``sensor``; a term whose weight starts at 0 stays at 0 (its responsibilities
    are 0), so a model without a short-reading term is fitted without one.

    :param readings_m: the readings, any shape; max readings as :meth:`BeamModel.normalize_readings` reads them.
    :param expected_m: the expected range of each reading's ray, same shape; ``inf`` where nothing is in range.
    :param sensor: the starting model (its ``z_min_m``, ``z_max_m``, ``no_return`` are kept).
    :raises ValueError: for mismatched shapes, negative or NaN expected ranges, or too few returns
        from obstacles (fewer than 10) to fit the mixture.
    """
    if not isinstance(sensor, BeamModel):
        raise TypeError(f"sensor must be an ism.BeamModel, got {type(sensor).__name__}")
    z_all = sensor.normalize_readings(np.asarray(readings_m, dtype=np.float64).ravel(), name="readings_m")
    d_all = np.asarray(expected_m, dtype=np.float64).ravel()
    if d_all.shape != z_all.shape:
        raise ValueError(f"expected_m must have the shape of readings_m, {z_all.shape}, got {d_all.shape}")
    if np.any(np.isnan(d_all)) or np.any(d_all < 0.0):
        raise ValueError("expected_m must be >= 0 or inf (no NaN)")
    max_iterations = check_positive_int(max_iterations, "max_iterations")
    tolerance = check_finite_scalar(tolerance, "tolerance", positive=True)
    z_min, z_max = sensor.z_min_m, sensor.z_max_m
    d_all = np.where(d_all >= z_max, np.inf, d_all)
    keep = ~(z_all < z_min) & ~(d_all < z_min)  # no density for a close return; a blind hit says nothing
    z_all, d_all = z_all[keep], d_all[keep]
    is_max = np.isinf(z_all)
    none = np.isinf(d_all)
    ret = ~is_max & ~none  # returns from a ray with an obstacle in range
    z, d = z_all[ret], d_all[ret]
    if z.size < 10:
        raise ValueError(f"fit_beam_model needs at least 10 returns from rays with an obstacle in range, got {z.size}")
    n = z_all.size
    # The max-reading masses have closed forms that no other parameter changes.
    w_max = _clip("w_max", float(np.mean(is_max[~none])))
    q_max = _clip("q_max", float(np.mean(is_max[none]))) if np.any(none) else sensor.q_max
    uniform = 1.0 / (z_max - z_min)
    model = sensor
    start = _loglik(sensor, z_all, d_all) / n
    prev = -math.inf
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        sigma = (model.sigma_a_m, model.sigma_linear, model.sigma_b_per_m)
        w_hit, w_short = model.w_hit, model.w_short
        p_hit = w_hit * _hit_density(model, z, d, sigma)
        p_short = w_short * _short_density(model, z, d, model.lambda_short_per_m) if w_short > 0.0 else 0.0 * z
        p_rand = max(1.0 - w_hit - w_short, 0.0) * uniform
        total = np.maximum(p_hit + p_short + p_rand, _TINY)
        r_hit, r_short = p_hit / total, p_short / total
        w_hit = _clip("w_hit", float(np.mean(r_hit)))
        w_short = min(_clip("w_short", float(np.mean(r_short))), 1.0 - w_hit)
        sigma = _fit_sigma(model, z, d, r_hit, sigma)
        lam = _fit_lambda(model, z, d, r_short) if r_short.sum() > 0.0 else model.lambda_short_per_m
        a, b, c = sigma
        model = _with(
            model,
            w_hit=w_hit,
            w_short=w_short,
            w_max=w_max,
            q_max=q_max,
            sigma_a_m=a,
            sigma_linear=b,
            sigma_b_per_m=c,
            lambda_short_per_m=lam,
        )
        ll = _loglik(model, z_all, d_all) / n
        if ll - prev < tolerance:
            break
        prev = ll
    return BeamFit(model, _loglik(model, z_all, d_all) / n, start, iterations, int(n))


def _fit_sigma(model: BeamModel, z: np.ndarray, d: np.ndarray, weight: np.ndarray, start: tuple) -> tuple:
    """``(a, b, c)`` maximising ``sum weight ln Nt(z; d, a + b d + c d^2)`` within :data:`BOUNDS`.

    The variables are scaled by their upper bounds, so that L-BFGS-B's steps are alike in each.
    """
    keep = weight > 1e-12
    z, d, w = z[keep], d[keep], weight[keep]
    scale = np.array([BOUNDS[k][1] for k in _SIGMA_KEYS])
    bounds = [(BOUNDS[k][0] / BOUNDS[k][1], 1.0) for k in _SIGMA_KEYS]

    def cost(x: np.ndarray) -> float:
        dens = _hit_density(model, z, d, tuple(x * scale))
        return -float(np.sum(w * np.log(np.maximum(dens, _TINY)))) / w.sum()

    x0 = np.clip(np.array(start) / scale, [b[0] for b in bounds], 1.0)
    # A generalised EM step: any gain in the likelihood keeps EM monotone, so a few iterations do.
    res = minimize(cost, x0, method="L-BFGS-B", bounds=bounds, options={"maxiter": 30})
    x = res.x if res.fun <= cost(x0) else x0  # a step never lowers the likelihood
    return tuple(_clip(k, v) for k, v in zip(_SIGMA_KEYS, x * scale))


def _fit_lambda(model: BeamModel, z: np.ndarray, d: np.ndarray, weight: np.ndarray) -> float:
    """``lambda_short`` maximising ``sum weight ln Short(z; d, lambda)`` within :data:`BOUNDS` (in ``ln lambda``)."""
    keep = weight > 1e-12
    z, d, w = z[keep], d[keep], weight[keep]
    lo, hi = BOUNDS["lambda_short_per_m"]

    def cost(u: float) -> float:
        dens = _short_density(model, z, d, math.exp(u))
        return -float(np.sum(w * np.log(np.maximum(dens, _TINY))))

    res = minimize_scalar(cost, bounds=(math.log(lo), math.log(hi)), method="bounded", options={"xatol": 1e-4})
    start = math.log(model.lambda_short_per_m)
    return _clip("lambda_short_per_m", math.exp(res.x if res.fun <= cost(start) else start))


# ------------------------------------------------------------------------- a whole log
def expected_ranges(grid: OccupancyGrid, log: LaserLog, scans: np.ndarray, z_max_m: float) -> np.ndarray:
    """The expected range of every beam of ``scans``: the entry distance of the first cell of
    ``grid`` above 0.5 (the most likely map), ``inf`` where none is within ``z_max_m``."""
    occupied = grid.prob > 0.5
    scans = np.asarray(scans)
    out = np.empty((scans.size, log.bearings_rad.size))
    for row, i in enumerate(scans):
        out[row] = cast_ranges(occupied, grid, log.poses[i], log.bearings_rad, z_max_m)
    return out


@dataclass(frozen=True)
class Calibration:
    """The result of :func:`calibrate_log`.

    :param sensor: the fitted beam model.
    :param prior: the fitted prior per cell, at ``resolution_m``.
    :param density_per_m: the fitted obstacle density per metre.
    :param resolution_m: the cell size the prior is for.
    :param start_score: the validation scans' mean ``ln Z`` per ray under the starting model and
        prior (the mapping scans' log-likelihood before calibration).
    :param score: the same under the fitted model and prior (after).
    :param n_fit_scans: scans in the fitting map.
    :param n_validation_scans: validation scans (mapping scans kept out of the fitting map).
    :param history: one dict per round: the beam fit's figures, the prior and the validation score.
    :param seconds: wall time of the calibration.
    :param maps_built: fitting maps built (each one map of the fitting scans).
    :param method: the scan-update method of the fitting maps.
    """

    sensor: BeamModel
    prior: float
    density_per_m: float
    resolution_m: float
    start_score: float
    score: float
    n_fit_scans: int
    n_validation_scans: int
    history: list = field(default_factory=list)
    seconds: float = 0.0
    maps_built: int = 0
    method: str = "exact"


def calibrate_log(
    log: LaserLog,
    scans: np.ndarray,
    blank: OccupancyGrid,
    sensor: BeamModel,
    validation_every: int = 5,
    rounds: int = 4,
    progress: Callable[[int], None] | None = None,
    method: str = "exact",
) -> Calibration:
    """Fit the beam model and the prior per cell to the mapping scans ``scans`` of ``log`` (module docstring).

    :param log: the log.
    :param scans: the indices of the mapping scans (never the held-out ones).
    :param blank: a grid at the starting prior, of the cell size to calibrate for (not modified).
    :param sensor: the starting beam model (its ``z_min_m``, ``z_max_m`` and ``no_return`` stay).
    :param validation_every: every this-many-th mapping scan is a validation scan.
    :param rounds: at most this many rounds of EM, prior search and re-mapping.
    :param progress: called with the number of scans fused, after every scan of every fitting map.
    :param method: the scan-update method of the fitting maps (:data:`ism.METHODS`): the model is
        fitted to the maps that method makes, and scores them. The beam model enters the exact
        methods' maps and every method's evidence; the prior every method's maps.
    :raises ValueError: for fewer than two validation scans or too few returns to fit, or an
        unknown method.
    """
    t0 = time.perf_counter()
    scans = np.asarray(scans, dtype=np.int64)
    if scans.ndim != 1 or scans.size == 0 or np.any(scans < 0) or np.any(scans >= len(log)):
        raise ValueError(f"scans must be a non-empty 1-D array of scan indices in [0, {len(log)})")
    k = check_positive_int(validation_every, "validation_every")
    if k < 2:
        raise ValueError(f"validation_every must be >= 2, got {k}")
    rounds = check_positive_int(rounds, "rounds")
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}, got {method!r}")
    is_val = (np.arange(scans.size) + 1) % k == 0
    fit_scans, val_scans = scans[~is_val], scans[is_val]
    if val_scans.size < 2:
        raise ValueError(
            f"calibration needs at least 2 validation scans; {scans.size} mapping scans give {val_scans.size}"
        )
    res = blank.resolution_m
    clamps = (blank.p_min, blank.p_max)
    built = 0

    def fitting_map(model: BeamModel, prior: float) -> OccupancyGrid:
        nonlocal built
        grid = blank.copy()
        grid.prob[:] = prior  # within the grid's clamps (_best_prior keeps it there)
        map_log(log, method, grid, model, fit_scans, progress=progress)
        built += 1
        return grid

    def score(grid: OccupancyGrid, model: BeamModel) -> float:
        return heldout_log_likelihood(grid, log, val_scans, model)[0]

    start_prior = float(np.mean(blank.prob))
    grid = fitting_map(sensor, start_prior)
    start_score = score(grid, sensor)
    best = (start_score, sensor, start_prior)
    model, readings = sensor, log.ranges_m[val_scans]
    history: list[dict] = []
    for _ in range(rounds):
        beam = fit_beam_model(readings, expected_ranges(grid, log, val_scans, model.z_max_m), model)
        model = beam.sensor
        around = None if not history else history[-1]["density_per_m"]
        grid, prior, val = _best_prior(fitting_map, score, model, res, clamps, around)
        history.append(
            {
                "em_iterations": beam.iterations,
                "em_loglik_per_ray": beam.loglik_per_ray,
                "em_start_loglik_per_ray": beam.start_loglik_per_ray,
                "density_per_m": density_from_prior(prior, res),
                "prior": prior,
                "validation_loglik_per_ray": val,
            }
        )
        if not val > best[0] + 1e-4:  # the validation score stopped improving: keep the best round
            if val > best[0]:
                best = (val, model, prior)
            break
        best = (val, model, prior)
    val, model, prior = best
    return Calibration(
        sensor=model,
        prior=prior,
        density_per_m=density_from_prior(prior, res),
        resolution_m=res,
        start_score=start_score,
        score=val,
        n_fit_scans=int(fit_scans.size),
        n_validation_scans=int(val_scans.size),
        history=history,
        seconds=time.perf_counter() - t0,
        maps_built=built,
        method=method,
    )


#: Later rounds search the density within this factor of the previous round's (the beam
#: model changes little between rounds); a best value at the edge of that bracket widens it to
#: the whole range.
_BRACKET = 4.0
#: The density search stops when its bracket is this narrow in ``ln rho`` (10 %).
_LN_RHO_TOLERANCE = 0.1


def _best_prior(
    fitting_map: Callable, score: Callable, model: BeamModel, res: float, clamps: tuple, around: float | None
) -> tuple:
    """The prior (from an obstacle density within :data:`BOUNDS`, and within the grid's clamps)
    whose fitting map gives the validation scans the highest mean ``ln Z``, by bounded Brent
    search in ``ln rho`` (near ``around`` if given, see :data:`_BRACKET`); returns
    ``(map, prior, score)``."""
    lo, hi = (density_from_prior(p, res) for p in clamps)
    full = (
        math.log(max(lo, BOUNDS["obstacle_density_per_m"][0])),
        math.log(min(hi, BOUNDS["obstacle_density_per_m"][1])),
    )
    tried: dict[float, tuple] = {}

    def cost(u: float) -> float:
        if u not in tried:
            prior = min(max(prior_from_density(math.exp(u), res), clamps[0]), clamps[1])
            grid = fitting_map(model, prior)
            tried[u] = (score(grid, model), grid, prior)
        return -tried[u][0]

    def search(bounds: tuple) -> float:
        res_ = minimize_scalar(cost, bounds=bounds, method="bounded", options={"xatol": _LN_RHO_TOLERANCE})
        return float(res_.x)

    if around is None:
        search(full)
    else:
        c, w = math.log(around), math.log(_BRACKET)
        near = (max(full[0], c - w), min(full[1], c + w))
        u = search(near)
        at_edge = (u - near[0] < 2 * _LN_RHO_TOLERANCE and near[0] > full[0]) or (
            near[1] - u < 2 * _LN_RHO_TOLERANCE and near[1] < full[1]
        )
        if at_edge:
            search(full)
    val, grid, prior = max(tried.values(), key=lambda t: t[0])
    return grid, prior, val


#: The fitted fields of a beam model, in the order reports list them.
FITTED_FIELDS = (
    "w_hit",
    "w_short",
    "lambda_short_per_m",
    "w_max",
    "q_max",
    "sigma_a_m",
    "sigma_linear",
    "sigma_b_per_m",
)


def calibration_record(cal: Calibration) -> dict:
    """The figures of a calibration as plain JSON values: the fitted parameters, the prior, the
    validation scores before and after, every round, the time and the maps built."""
    return {
        "sensor": {k: getattr(cal.sensor, k) for k in ("z_min_m", "z_max_m", *FITTED_FIELDS)},
        "prior": cal.prior,
        "obstacle_density_per_m": cal.density_per_m,
        "resolution_m": cal.resolution_m,
        "mapping_scans_loglik_per_ray_before": cal.start_score,
        "mapping_scans_loglik_per_ray_after": cal.score,
        "n_fit_scans": cal.n_fit_scans,
        "n_validation_scans": cal.n_validation_scans,
        "rounds": cal.history,
        "seconds": cal.seconds,
        "maps_built": cal.maps_built,
        "method": cal.method,
    }


def describe_calibration(cal: Calibration) -> str:
    """A few lines for a terminal: the fitted model and prior, and the validation scores."""
    s = cal.sensor
    return "\n".join(
        [
            f"  beam model: w_hit {s.w_hit:.3f}, w_short {s.w_short:.3f} at {s.lambda_short_per_m:.3f}/m, "
            f"w_max {s.w_max:.4f}, q_max {s.q_max:.4f}",
            f"  sigma(d) = {s.sigma_a_m:.4f} m + {s.sigma_linear:.5f} d + {s.sigma_b_per_m:.6f} /m d^2 "
            f"({float(s.sigma_m(1.0)):.3f} m at 1 m, {float(s.sigma_m(10.0)):.3f} m at 10 m)",
            f"  prior {cal.prior:.4f} per {cal.resolution_m:g} m cell (obstacle density {cal.density_per_m:.3f}/m)",
            f"  mapping scans (validation, {cal.n_validation_scans} scans against a {cal.method} map of "
            f"{cal.n_fit_scans}): "
            f"{cal.start_score:+.4f} -> {cal.score:+.4f} nats/ray; {len(cal.history)} round(s), "
            f"{cal.maps_built} maps, {cal.seconds:.0f} s",
        ]
    )
