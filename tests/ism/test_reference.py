"""The numba scan kernel equals the independent NumPy implementation of the same update."""

from __future__ import annotations

import numpy as np
import pytest

import ism
from ism import OccupancyGrid, update_scan
from ism.oracles.reference import synergistic_update_numpy


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize(
    "sensor",
    [
        ism.lidar(n_rays=48, max_range_m=4.0),
        ism.kinect(n_rays=32),
        ism.lidar(n_rays=16, max_range_m=3.0, w_short=0.1, z_min_m=0.0),
        ism.lidar(n_rays=40, max_range_m=4.0, sigma_a_m=0.01, sigma_linear=0.02, sigma_b_per_m=0.005),
    ],
    ids=["lidar", "kinect", "lidar_short", "range_noise"],
)
def test_numba_scan_equals_numpy_reference(seed, sensor):
    rng = np.random.default_rng(seed)
    shape = (48, 64)
    # Random priors inside; outside the grid a prior of its own, so rays run on past the edge.
    grid = OccupancyGrid(
        shape,
        0.07,
        origin_m=(-1.0, -0.5),
        prior=rng.uniform(0.02, 0.98, shape),
        outside_prior=float(rng.uniform(0.0, 0.3)),
    )
    truth = rng.random(shape) < 0.05
    for _ in range(3):
        pose = (rng.uniform(-1.0, 3.4), rng.uniform(-0.5, 2.8), rng.uniform(-np.pi, np.pi))
        first = ism.cast_ranges(truth, grid, pose, sensor.angles(), sensor.z_max_m)
        readings = sensor.sample(first, rng)
        twin = grid.copy()  # both start each scan from the same map
        dh = update_scan(grid, pose, sensor.angles(), readings, sensor, method="exact")
        dh_ref = synergistic_update_numpy(twin, pose, sensor.angles(), readings, sensor)
        np.testing.assert_allclose(grid.prob, twin.prob, rtol=0, atol=1e-12)
        assert dh == pytest.approx(dh_ref, abs=1e-8)


def test_numba_scan_equals_numpy_reference_with_tiny_clamps():
    rng = np.random.default_rng(99)
    sensor = ism.lidar(n_rays=90, max_range_m=3.0, w_hit=1 - 1e-9, sigma_a_m=0.01)
    grid = OccupancyGrid((40, 40), 0.05, prior=0.3, p_min=1e-200, p_max=1 - 1e-12)
    truth = np.zeros((40, 40), bool)
    truth[[0, -1], :] = truth[:, [0, -1]] = True
    for _ in range(4):
        pose = (1.0 + rng.uniform(-0.05, 0.05), 1.0 + rng.uniform(-0.05, 0.05), 0.0)
        readings = sensor.sample(ism.cast_ranges(truth, grid, pose, sensor.angles(), sensor.z_max_m), rng)
        # Each scan from the same map: near p_max = 1 - 1e-12 one ulp of p is 1e-4 of its odds,
        # so two maps that drift apart by rounding would not stay comparable.
        twin = grid.copy()
        update_scan(grid, pose, sensor.angles(), readings, sensor)
        synergistic_update_numpy(twin, pose, sensor.angles(), readings, sensor)
        np.testing.assert_allclose(grid.prob, twin.prob, rtol=1e-9, atol=1e-12)
    assert grid.prob.min() < 1e-100


@pytest.mark.parametrize("seed", range(4))
def test_numba_scan_equals_numpy_reference_from_outside_the_grid(seed):
    rng = np.random.default_rng(100 + seed)
    sensor = ism.lidar(n_rays=60, max_range_m=5.0)
    grid = OccupancyGrid((30, 30), 0.1, prior=rng.uniform(0.05, 0.6, (30, 30)), outside_prior=0.15)
    pose = (rng.choice([-1.0, 4.0]), rng.uniform(-1.0, 4.0), rng.uniform(-np.pi, np.pi))
    readings = sensor.sample(np.full(60, rng.uniform(0.5, 4.5)), rng)
    twin = grid.copy()
    dh = update_scan(grid, pose, sensor.angles(), readings, sensor)
    dh_ref = synergistic_update_numpy(twin, pose, sensor.angles(), readings, sensor)
    np.testing.assert_allclose(grid.prob, twin.prob, rtol=0, atol=1e-12)
    assert dh == pytest.approx(dh_ref, abs=1e-8)
