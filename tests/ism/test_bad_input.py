"""Rejected scan updates name the parameter and leave the grid as it was."""

from __future__ import annotations

import numpy as np
import pytest

import ism
from ism import OccupancyGrid, ray_posterior, update_scan

SENSOR = ism.lidar(n_rays=4, max_range_m=3.0)
ANGLES = SENSOR.angles()
POSE = (1.0, 1.0, 0.0)


@pytest.fixture
def grid():
    return OccupancyGrid((20, 20), 0.1, prior=np.random.default_rng(0).uniform(0.1, 0.9, (20, 20)))


@pytest.mark.parametrize("method", sorted(ism.METHODS))
@pytest.mark.parametrize(
    "pose, angles, ranges, exc, name",
    [
        (POSE, ANGLES, [1.0, 1.0, 1.0], ValueError, "ranges_m"),
        (POSE, ANGLES, [1.0, -0.5, 1.0, 1.0], ValueError, "ranges_m"),
        (POSE, ANGLES, [1.0, -np.inf, 1.0, 1.0], ValueError, "ranges_m"),
        (POSE, ANGLES, [[1.0, 1.0, 1.0, 1.0]], ValueError, "ranges_m"),
        (POSE, [0.0, np.nan, 0.2, 0.3], [1.0] * 4, ValueError, "angles_rad"),
        ((1.0, np.nan, 0.0), ANGLES, [1.0] * 4, ValueError, "pose"),
        ((1.0, 1.0), ANGLES, [1.0] * 4, ValueError, "pose"),
        ((1.0, 1.0, np.inf), ANGLES, [1.0] * 4, ValueError, "pose"),
    ],
)
def test_bad_scan_input_leaves_grid_unchanged(grid, method, pose, angles, ranges, exc, name):
    before = grid.copy()
    with pytest.raises(exc, match=name):
        update_scan(grid, pose, angles, ranges, SENSOR, method=method)
    assert grid == before


def test_unknown_method_and_bad_objects(grid):
    before = grid.copy()
    with pytest.raises(ValueError, match="method must be one of"):
        update_scan(grid, POSE, ANGLES, [1.0] * 4, SENSOR, method="magic")
    with pytest.raises(TypeError, match="sensor"):
        update_scan(grid, POSE, ANGLES, [1.0] * 4, "lidar")
    with pytest.raises(TypeError, match="grid"):
        update_scan(grid.prob, POSE, ANGLES, [1.0] * 4, SENSOR)
    with pytest.raises(TypeError, match="bogus"):
        update_scan(grid, POSE, ANGLES, [1.0] * 4, SENSOR, method="exact", bogus=1)
    with pytest.raises(ValueError, match="p_hit"):
        update_scan(grid, POSE, ANGLES, [1.0] * 4, SENSOR, method="logodds", p_hit=0.3)
    with pytest.raises(ValueError, match="length_unit"):
        update_scan(grid, POSE, ANGLES, [1.0] * 4, SENSOR, method="approx", length_unit="inch")
    assert grid == before


def test_nan_reading_is_a_max_reading(grid):
    g1, g2 = grid.copy(), grid.copy()
    update_scan(g1, POSE, ANGLES, [np.nan, 1.0, np.inf, 5.0], SENSOR)
    update_scan(g2, POSE, ANGLES, [SENSOR.z_max_m, 1.0, SENSOR.z_max_m, SENSOR.z_max_m], SENSOR)
    assert g1 == g2


def test_return_inside_blind_zone_skips_its_ray(grid):
    sensor = ism.lidar(n_rays=1, max_range_m=3.0, z_min_m=0.5)
    before = grid.copy()
    assert update_scan(grid, POSE, [0.0], [0.2], sensor) == 0.0
    assert grid == before


@pytest.mark.parametrize(
    "prior, lik, name",
    [
        ([0.5, 1.2], [1, 1, 1], "prior"),
        ([0.5, np.nan], [1, 1, 1], "prior"),
        ([0.5, 0.5], [1, 1], "likelihood"),
        ([0.5, 0.5], [1, -1, 1], "likelihood"),
        ([0.5, 0.5], [1, np.inf, 1], "likelihood"),
        ([[0.5, 0.5]], [1, 1, 1], "prior"),
    ],
)
def test_ray_posterior_rejects_bad_input(prior, lik, name):
    with pytest.raises(ValueError, match=name):
        ray_posterior(np.array(prior, dtype=float), np.array(lik, dtype=float))


def test_ray_posterior_rejects_bad_clamps():
    with pytest.raises(ValueError, match="p_min"):
        ray_posterior(np.array([0.5]), np.array([1.0, 1.0]), p_min=0.0)


def test_bruteforce_limits():
    with pytest.raises(ValueError, match="at most 16"):
        ism.ray_posterior_bruteforce(np.full(17, 0.5), np.ones(18))
