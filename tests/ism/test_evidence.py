"""The evidence of a reading under a map, against enumeration and as a normalised density."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ism import OccupancyGrid, cast_ranges, lidar, traverse_ray
from ism.evidence import scan_log_evidence
from ism.oracles.bruteforce import ray_posterior_bruteforce

SENSOR = lidar(n_rays=1, max_range_m=1.0, z_min_m=0.05, sigma_a_m=0.04, w_short=0.1)


@given(st.lists(st.floats(0.0, 1.0), min_size=12, max_size=12), st.floats(SENSOR.z_min_m, 1.2))
def test_evidence_equals_enumeration_over_all_configurations(priors, z):
    grid = OccupancyGrid((1, 12), 0.1, p_min=1e-12, p_max=1 - 1e-12)
    grid.prob[0] = np.clip(priors, 1e-12, 1 - 1e-12)
    pose = (0.03, 0.05, 0.0)
    ray = traverse_ray(grid, 0.03, 0.05, 0.0, SENSOR.z_max_m)
    lik = SENSOR.likelihood(ray.entry_m, z)
    _, z_brute = ray_posterior_bruteforce(grid.prob[0, ray.cols], lik)
    got = scan_log_evidence(grid, pose, [0.0], [z], SENSOR)[0]
    assert math.exp(got) == pytest.approx(z_brute, rel=1e-12, abs=1e-300)


def test_evidence_integrates_to_one_with_the_max_reading_mass():
    rng = np.random.default_rng(0)
    grid = OccupancyGrid((1, 12), 0.1)
    grid.prob[0] = rng.uniform(0.01, 0.3, 12)
    z = np.linspace(SENSOR.z_min_m, SENSOR.z_max_m, 20001)[:-1] + 0.5 * (SENSOR.z_max_m - SENSOR.z_min_m) / 20000
    dens = np.exp([scan_log_evidence(grid, (0.03, 0.05, 0.0), [0.0], [v], SENSOR)[0] for v in z[::10]])
    # Midpoint rule on a coarser subset is enough for a smooth density at 4 cm noise.
    step = (SENSOR.z_max_m - SENSOR.z_min_m) / dens.size
    mass_max = math.exp(scan_log_evidence(grid, (0.03, 0.05, 0.0), [0.0], [math.inf], SENSOR)[0])
    assert dens.sum() * step + mass_max == pytest.approx(1.0, abs=2e-3)


def test_a_close_return_is_left_out_and_the_map_is_untouched():
    grid = OccupancyGrid((5, 5), 0.1, prior=0.2)
    before = grid.prob.copy()
    out = scan_log_evidence(grid, (0.25, 0.25, 0.0), [0.0, 1.0], [0.01, 0.2], SENSOR)
    assert math.isnan(out[0]) and math.isfinite(out[1])
    np.testing.assert_array_equal(grid.prob, before)


def test_the_true_map_explains_its_own_readings_better_than_a_blank_map():
    rng = np.random.default_rng(1)
    truth = np.zeros((40, 40), dtype=bool)
    truth[[0, -1], :] = truth[:, [0, -1]] = True
    truth[20, 5:30] = True
    sensor = lidar(n_rays=90, max_range_m=5.0)
    known = OccupancyGrid(truth.shape, 0.1, p_min=1e-4, p_max=1 - 1e-4, prior=np.where(truth, 1 - 1e-4, 1e-4))
    blank = OccupancyGrid(truth.shape, 0.1, prior=0.1)
    total_known = total_blank = 0.0
    for _ in range(10):
        pose = (rng.uniform(0.5, 3.5), rng.uniform(0.5, 1.8), rng.uniform(-math.pi, math.pi))
        z = sensor.sample(cast_ranges(truth, known, pose, sensor.angles(), sensor.z_max_m), rng)
        total_known += np.nansum(scan_log_evidence(known, pose, sensor.angles(), z, sensor))
        total_blank += np.nansum(scan_log_evidence(blank, pose, sensor.angles(), z, sensor))
    assert total_known > total_blank + 100.0
