"""The baselines against their formulas, computed independently in the test."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ism
from ism import OccupancyGrid, traverse_ray, update_scan

RES = 0.1
SENSOR = ism.BeamModel(z_min_m=0.15, z_max_m=2.0, n_rays=1)
POSE = (0.0, 0.05, 0.0)  # on the left edge of a one-row grid, looking along +x
CENTRES = (np.arange(30) + 0.5) * RES


def logit(p):
    return np.log(p / (1 - p))


def sigmoid(v):
    return 1 / (1 + np.exp(-v))


def row_grid(prior=0.2):
    return OccupancyGrid((1, 30), RES, prior=prior)


def test_logodds_return_follows_table_9_2():
    grid = row_grid()
    update_scan(grid, POSE, [0.0], [1.0], SENSOR, method="logodds", p_hit=0.7, p_miss=0.4, alpha_m=0.2)
    expected = np.full(30, 0.2)
    seen = np.arange(30) * RES >= SENSOR.z_min_m  # entry distance of cell k is k * RES
    occ = seen & (np.abs(CENTRES - 1.0) < 0.1)
    free = seen & ~occ & (CENTRES <= 1.0)
    expected[occ] = sigmoid(logit(0.2) + logit(0.7))
    expected[free] = sigmoid(logit(0.2) + logit(0.4))
    assert occ.sum() == 2 and free.sum() == 7
    np.testing.assert_allclose(grid.prob[0], expected, rtol=0, atol=1e-15)


def test_logodds_max_reading_frees_up_to_max_range():
    grid = row_grid()
    update_scan(grid, POSE, [0.0], [np.inf], SENSOR, method="logodds")
    seen = np.arange(30) * RES >= SENSOR.z_min_m
    free = seen & (CENTRES <= SENSOR.z_max_m)
    np.testing.assert_allclose(grid.prob[0][free], sigmoid(logit(0.2) + logit(0.4)), atol=1e-15)
    np.testing.assert_array_equal(grid.prob[0][~free], 0.2)


def test_logodds_one_increment_per_scan_and_occupied_wins():
    grid = OccupancyGrid((20, 20), RES, prior=0.3)
    pose = (1.05, 1.05, 0.0)
    sensor = ism.BeamModel(z_min_m=0.0, z_max_m=1.5, n_rays=3)
    # Three rays along +x: two end 0.5 m out, one passes that cell and ends at 0.9 m.
    update_scan(grid, pose, [0.0, 0.0, 0.0], [0.5, 0.5, 0.9], sensor, method="logodds", alpha_m=0.1)
    # Centre of cell (10, 15) lies 0.5 m from the sensor: hit by two rays, passed by the third.
    assert grid.prob[10, 15] == pytest.approx(sigmoid(logit(0.3) + logit(0.7)), abs=1e-15)
    assert grid.prob[10, 13] == pytest.approx(sigmoid(logit(0.3) + logit(0.4)), abs=1e-15)


def approx_p(zh, z, k=0.6, s=0.6):
    g = np.exp(-0.5 * ((zh - z) / s) ** 2)
    return np.where(
        zh < z, 0.3 + (k / (s * math.sqrt(2 * math.pi)) + 0.2) * g, 0.5 + k / (s * math.sqrt(2 * math.pi)) * g
    )


@pytest.mark.parametrize("unit, scale", [("cell", RES), ("m", 1.0)])
def test_approx_single_ray_follows_the_formula(unit, scale):
    grid = row_grid()
    update_scan(grid, POSE, [0.0], [1.23], SENSOR, method="approx", length_unit=unit)
    seen = (np.arange(30) * RES >= SENSOR.z_min_m) & (np.arange(30) * RES < SENSOR.z_max_m)
    expected = np.full(30, 0.2)
    expected[seen] = sigmoid(logit(0.2) + logit(approx_p(CENTRES[seen], 1.23, 0.6 * scale, 0.6 * scale)))
    np.testing.assert_allclose(grid.prob[0], expected, rtol=0, atol=1e-14)


def test_approx_fuses_rays_by_length_weighted_mean():
    grid = OccupancyGrid((30, 30), RES, prior=0.25)
    pose = (1.52, 1.47, 0.2)
    angles, readings = np.array([0.0, 0.05]), np.array([0.9, 1.4])
    sensor = ism.BeamModel(z_min_m=0.0, z_max_m=2.0, n_rays=2)
    num = np.zeros(grid.shape)
    den = np.zeros(grid.shape)
    for a, z in zip(angles, readings):
        ray = traverse_ray(grid, pose[0], pose[1], pose[2] + a, sensor.z_max_m)
        x, y = grid.cell_to_world(ray.rows, ray.cols)
        zh = np.hypot(x - pose[0], y - pose[1])
        length = ray.exit_m - ray.entry_m
        np.add.at(num, (ray.rows, ray.cols), length * logit(approx_p(zh, z, 0.06, 0.06)))
        np.add.at(den, (ray.rows, ray.cols), length)
    expected = np.where(den > 0, sigmoid(logit(0.25) + num / np.where(den > 0, den, 1)), 0.25)
    update_scan(grid, pose, angles, readings, sensor, method="approx")
    np.testing.assert_allclose(grid.prob, expected, rtol=0, atol=1e-13)


@pytest.mark.parametrize("method", ["logodds", "approx"])
def test_baselines_leave_blind_zone_and_other_cells_unchanged(method):
    grid = row_grid()
    update_scan(grid, POSE, [0.0], [1.0], SENSOR, method=method)
    blind = np.arange(30) * RES < SENSOR.z_min_m
    np.testing.assert_array_equal(grid.prob[0][blind], 0.2)


def test_approx_rejects_parameters_that_leave_probability_range():
    with pytest.raises(ValueError, match="k / \\(s sqrt\\(2 pi\\)\\)"):
        update_scan(row_grid(), POSE, [0.0], [1.0], SENSOR, method="approx", k=2.0, s=0.6)


def test_approx_max_reading_frees_and_draws_no_obstacle():
    grid = row_grid()
    update_scan(grid, POSE, [0.0], [np.inf], SENSOR, method="approx")
    seen = (np.arange(30) * RES >= SENSOR.z_min_m) & (np.arange(30) * RES < SENSOR.z_max_m)
    np.testing.assert_allclose(grid.prob[0][seen], sigmoid(logit(0.2) + logit(0.3)), atol=1e-15)
    np.testing.assert_array_equal(grid.prob[0][~seen], 0.2)


def test_approx_leaves_cells_far_behind_the_return_unobserved():
    grid = row_grid()
    update = ism.update_scan_cells(grid, POSE, [0.0], [0.8], SENSOR, method="approx", k=0.1, s=0.1)
    behind = (CENTRES > 0.8 + 40 * 0.1 * RES) & (CENTRES < SENSOR.z_max_m)
    assert behind.any()
    np.testing.assert_array_equal(grid.prob[0][behind], 0.2)
    assert not set(np.flatnonzero(behind)) & set(update.flat_cells)
