"""Calibration: EM recovers a known beam model from readings the project's own sampler drew, the
prior search and re-mapping improve the validation score on a simulated log, bounds hold, bad input
is refused, and the no-return code is found from the readings."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ism
from ism import OccupancyGrid, cast_ranges
from ism.logs.calibrate import (
    BOUNDS,
    apply_no_return,
    calibrate_log,
    density_from_prior,
    find_no_return_code,
    fit_beam_model,
    prior_from_density,
)
from ism.logs.carmen import LaserLog, carmen_bearings
from ism.logs.logmap import grid_for_log, log_sensor

TRUE = ism.lidar(
    n_rays=1,
    max_range_m=10.0,
    w_hit=0.7,
    w_short=0.15,
    lambda_short_per_m=0.8,
    w_max=0.05,
    q_max=0.9,
    sigma_a_m=0.02,
    sigma_linear=0.01,
    sigma_b_per_m=0.002,
)
START = ism.lidar(n_rays=1, max_range_m=10.0, w_hit=0.8, w_short=0.1, lambda_short_per_m=0.5, w_max=0.02, q_max=0.98)


def drawn(sensor: ism.BeamModel, n_hit: int, n_none: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Readings from the sensor's own sampler, for first hits spread over the range and for rays
    with nothing in range."""
    rng = np.random.default_rng(seed)
    d = np.concatenate([rng.uniform(0.3, 9.5, n_hit), np.full(n_none, np.inf)])
    return sensor.sample(d, rng), d


def test_em_recovers_the_beam_model_within_its_sampling_error():
    n_hit, n_none = 20_000, 2_000
    z, d = drawn(TRUE, n_hit, n_none, seed=0)
    fit = fit_beam_model(z, d, START)
    s = fit.sensor
    n_ret = n_hit * (1 - TRUE.w_max)

    def binomial_se(p: float, n: float) -> float:
        return math.sqrt(p * (1 - p) / n)

    # Max-reading masses are plain fractions: within 4 binomial standard errors.
    assert abs(s.w_max - TRUE.w_max) < 4 * binomial_se(TRUE.w_max, n_hit)
    assert abs(s.q_max - TRUE.q_max) < 4 * binomial_se(TRUE.q_max, n_none)
    # Mixture weights: the components overlap, which widens the error beyond the binomial one;
    # 6 binomial standard errors.
    assert abs(s.w_hit - TRUE.w_hit) < 6 * binomial_se(TRUE.w_hit, n_ret)
    assert abs(s.w_short - TRUE.w_short) < 6 * binomial_se(TRUE.w_short, n_ret)
    # sigma(d) from about 0.7 n hits in three coefficients: the relative error of a Gaussian's
    # sigma from m points is 1 / sqrt(2 m); 6 of those with m = n_hits / 3.
    m = TRUE.w_hit * n_ret / 3
    for r in (1.0, 5.0, 9.0):
        assert float(s.sigma_m(r)) == pytest.approx(float(TRUE.sigma_m(r)), rel=6 / math.sqrt(2 * m))
    # The short rate from about 0.15 n readings truncated at their hit: 10 / sqrt(n_short).
    assert s.lambda_short_per_m == pytest.approx(TRUE.lambda_short_per_m, rel=10 / math.sqrt(TRUE.w_short * n_ret))
    # EM raised the likelihood, and the truth is no better than the fit.
    assert fit.loglik_per_ray > fit.start_loglik_per_ray
    truth_ll = float(np.mean(np.log(TRUE.pdf(z, d))))
    assert fit.loglik_per_ray >= truth_ll - 1e-9
    assert (s.z_min_m, s.z_max_m, s.no_return) == (START.z_min_m, START.z_max_m, START.no_return)


def test_em_keeps_every_parameter_within_its_bounds():
    wild = ism.lidar(n_rays=1, max_range_m=10.0, w_hit=0.3, w_max=0.8, q_max=0.2, sigma_a_m=2.0)
    z, d = drawn(wild, 5_000, 500, seed=1)
    s = fit_beam_model(z, d, START, max_iterations=15).sensor  # the bounds hold after every iteration
    for name, (lo, hi) in BOUNDS.items():
        if name != "obstacle_density_per_m":
            assert lo <= getattr(s, name) <= hi, name
    assert s.w_max == BOUNDS["w_max"][1] and s.q_max == BOUNDS["q_max"][0]  # 0.8 and 0.2 lie beyond them
    assert s.w_hit + s.w_short <= 1.0


def test_em_refuses_bad_input():
    z, d = drawn(TRUE, 100, 10, seed=2)
    with pytest.raises(ValueError, match="expected_m must have the shape"):
        fit_beam_model(z, d[:-1], START)
    with pytest.raises(ValueError, match="expected_m must be >= 0"):
        fit_beam_model(z, np.where(np.arange(d.size) == 3, np.nan, d), START)
    with pytest.raises(ValueError, match="readings_m must be >= 0"):
        fit_beam_model(-z, d, START)
    with pytest.raises(ValueError, match="at least 10 returns"):
        fit_beam_model(z[:5], d[:5], START)
    with pytest.raises(TypeError, match="sensor must be an ism.BeamModel"):
        fit_beam_model(z, d, "lidar")
    with pytest.raises(ValueError, match="tolerance"):
        fit_beam_model(z, d, START, tolerance=0.0)


def test_prior_and_density_are_inverse_and_resolution_free():
    for res in (0.05, 0.1, 0.2):
        assert density_from_prior(prior_from_density(0.7, res), res) == pytest.approx(0.7, rel=1e-12)
    # A ray through 1 m of unknown cells is blocked with the same probability at every cell size.
    free = [(1 - prior_from_density(0.7, res)) ** (1.0 / res) for res in (0.05, 0.1, 0.2)]
    np.testing.assert_allclose(free, math.exp(-0.7), rtol=1e-12)
    with pytest.raises(ValueError, match="prior must lie in"):
        density_from_prior(1.0, 0.1)
    with pytest.raises(ValueError, match="density_per_m"):
        prior_from_density(-1.0, 0.1)


def test_no_return_code_is_the_commonest_top_reading():
    rng = np.random.default_rng(3)
    r = rng.uniform(0.5, 20.0, (50, 30))
    assert find_no_return_code(r) is None  # real ranges: no repeated top reading
    r[::3, 5] = 81.83
    r[1::7, 9] = 81.83
    assert find_no_return_code(r) == 81.83
    r[4, 2] = 90.0  # a reading above the commonest top one: that one is no code
    assert find_no_return_code(r) is None
    with pytest.raises(ValueError, match="ranges_m must be"):
        find_no_return_code(np.ones(5))


def simulated_log(sensor: ism.BeamModel, n_scans: int, seed: int) -> LaserLog:
    """A log of scans drawn with ``sensor`` in a 6 m x 4 m room with two boxes (10 cm cells), exact poses."""
    rng = np.random.default_rng(seed)
    truth = np.zeros((40, 60), dtype=bool)
    truth[[0, -1], :] = truth[:, [0, -1]] = True
    truth[12:16, 15:20] = truth[25:28, 38:45] = True
    frame = OccupancyGrid(truth.shape, 0.1)
    bearings = carmen_bearings(90)
    poses = np.stack(
        [rng.uniform(1.0, 5.0, n_scans), rng.uniform(0.8, 1.1, n_scans), rng.uniform(0.3, 2.8, n_scans)], axis=1
    )
    ranges = np.array([sensor.sample(cast_ranges(truth, frame, p, bearings, sensor.z_max_m), rng) for p in poses])
    ranges[ranges >= sensor.z_max_m] = np.inf
    return LaserLog(ranges, poses, bearings, np.arange(n_scans, dtype=float), np.arange(n_scans) + 1, "sim")


def test_calibrating_a_simulated_log_improves_the_validation_score():
    bearings = carmen_bearings(90)
    true = log_sensor(bearings, max_range_m=8.0, sigma_a_m=0.03, sigma_linear=0.01, w_hit=0.85, w_short=0.05)
    start = log_sensor(bearings, max_range_m=8.0)
    log = simulated_log(true, 60, seed=4)
    blank = grid_for_log(log, 0.1, start, prior=0.3)
    cal = calibrate_log(log, np.arange(60), blank, start, validation_every=4, rounds=2)
    assert cal.score > cal.start_score
    assert cal.n_validation_scans == 15 and cal.n_fit_scans == 45
    assert blank.prob.min() == blank.prob.max() == pytest.approx(0.3)  # the blank grid is not touched
    assert cal.density_per_m == pytest.approx(density_from_prior(cal.prior, 0.1), rel=1e-12)
    lo, hi = BOUNDS["obstacle_density_per_m"]
    assert lo <= cal.density_per_m <= hi
    assert cal.maps_built >= 3 and 1 <= len(cal.history) <= 2
    # The fitted hit weight and the max-reading mass are near the truth, which drew the readings.
    assert abs(cal.sensor.w_hit - true.w_hit) < 0.1
    assert abs(cal.sensor.w_max - true.w_max) < 0.02


def test_calibration_refuses_bad_input():
    sensor = log_sensor(carmen_bearings(90), max_range_m=8.0)
    log = simulated_log(sensor, 12, seed=5)
    blank = grid_for_log(log, 0.1, sensor)
    with pytest.raises(ValueError, match="validation_every"):
        calibrate_log(log, np.arange(12), blank, sensor, validation_every=1)
    with pytest.raises(ValueError, match="at least 2 validation scans"):
        calibrate_log(log, np.arange(3), blank, sensor, validation_every=2)
    with pytest.raises(ValueError, match="scans must be"):
        calibrate_log(log, np.array([0, 99]), blank, sensor)
    with pytest.raises(ValueError, match="rounds"):
        calibrate_log(log, np.arange(12), blank, sensor, rounds=0)
    with pytest.raises(ValueError, match="method must be one of"):
        calibrate_log(log, np.arange(12), blank, sensor, method="magic")


def test_apply_no_return_makes_codes_max_readings():
    sensor = log_sensor(carmen_bearings(90), max_range_m=8.0)
    log = simulated_log(sensor, 4, seed=6)
    raw = log.ranges_m.copy()
    raw[0, :3] = 50.0
    coded = apply_no_return(LaserLog(raw, log.poses, log.bearings_rad, log.times_s, log.line_numbers, "c"), 50.0)
    assert np.all(np.isinf(coded.ranges_m[0, :3])) and np.array_equal(coded.ranges_m[1:], raw[1:])
    assert np.array_equal(raw[0, :3], [50.0] * 3)  # the original log is not changed
    assert apply_no_return(log, None) is log
    with pytest.raises(ValueError, match="no_return"):
        apply_no_return(log, -1.0)
