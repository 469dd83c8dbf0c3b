"""The voxel update against brute-force enumeration of every ray, and a grid of one layer against
the 2-D update, bit for bit, for every method."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ism import METHODS, OccupancyGrid, lidar, ray_posterior_bruteforce, update_scan
from ism.grid3d import OccupancyGrid3D
from ism.raycast import ray_direction
from ism.raycast3d import cast_ranges3d, traverse_ray3d
from ism.scan3d import update_scan3d, update_scan3d_cells

SENSOR = lidar(n_rays=1, max_range_m=0.9, z_min_m=0.05, sigma_a_m=0.04, w_short=0.1, lambda_short_per_m=1.0)


def unit_rays(rng: np.random.Generator, n: int) -> np.ndarray:
    theta = rng.uniform(-math.pi, math.pi, n)
    phi = rng.uniform(-1.2, 1.2, n)
    return np.stack([np.cos(phi) * np.cos(theta), np.cos(phi) * np.sin(theta), np.sin(phi)], axis=1)


def odds(p):
    return p / (1.0 - p)


def enumerated_scan(grid: OccupancyGrid3D, start, dirs, readings, sequential: bool) -> np.ndarray:
    """Every ray's posterior by enumerating its voxels' configurations (eq. 5), fused as the
    synergistic scan (odds ratios against the map before the scan, one clamp) or the sequential."""
    prob = grid.prob.copy()
    before = prob.copy()
    factor = np.ones_like(prob)
    for d, z in zip(dirs, readings, strict=True):
        ray = traverse_ray3d(grid, start, d, SENSOR.z_max_m)
        if len(ray) == 0 or z < SENSOR.z_min_m:
            continue
        idx = (ray.layers, ray.rows, ray.cols)
        source = prob if sequential else before
        prior = source[idx]
        post, evidence = ray_posterior_bruteforce(prior, SENSOR.likelihood(ray.entry_m, z))
        if not evidence > 0.0:
            continue
        seen = ray.entry_m >= SENSOR.z_min_m  # blind voxels block the ray but are not written
        for k in np.flatnonzero(seen):
            cell = (ray.layers[k], ray.rows[k], ray.cols[k])
            if sequential:
                prob[cell] = min(max(post[k], grid.p_min), grid.p_max)
            else:
                factor[cell] *= odds(post[k]) / odds(prior[k])
    if sequential:
        return prob
    fused = odds(before) * factor
    return np.clip(fused / (1.0 + fused), grid.p_min, grid.p_max)


@pytest.mark.parametrize("sequential", [False, True])
@pytest.mark.parametrize("seed", range(6))
def test_the_voxel_update_equals_enumeration(seed, sequential):
    rng = np.random.default_rng(seed)
    grid = OccupancyGrid3D((3, 4, 5), 0.1, (-0.1, 0.05, 0.0), prior=rng.uniform(0.05, 0.95, (3, 4, 5)))
    truth = rng.random(grid.shape) < 0.2
    start = (0.13, 0.21, 0.14)
    dirs = unit_rays(rng, 12)
    first = cast_ranges3d(truth, grid, start, dirs, SENSOR.z_max_m)
    readings = SENSOR.sample(first, rng)
    expected = enumerated_scan(grid, start, dirs, readings, sequential)
    before = grid.entropy()
    change = update_scan3d(grid, start, dirs, readings, SENSOR, "sequential" if sequential else "exact")
    np.testing.assert_allclose(grid.prob, expected, rtol=0, atol=1e-12)
    assert change == pytest.approx(grid.entropy() - before, abs=1e-9)


# The exact methods also run rays on past the grid (outside_prior > 0); the baselines never do.
CASES = [(m, 0.0) for m in sorted(METHODS)] + [("exact", 0.3), ("sequential", 0.3)]


@pytest.mark.parametrize(("method", "outside_prior"), CASES)
@pytest.mark.parametrize("seed", range(4))
def test_one_layer_with_level_rays_is_the_2d_update_bit_for_bit(method, outside_prior, seed):
    rng = np.random.default_rng(seed)
    rows, cols, res = 30, 40, 0.05
    prior = rng.uniform(0.05, 0.95, (rows, cols))
    flat = OccupancyGrid((rows, cols), res, (0.3, -0.2), prior=prior, outside_prior=outside_prior)
    voxels = OccupancyGrid3D((1, rows, cols), res, (0.3, -0.2, 1.0), prior=prior[None], outside_prior=outside_prior)
    sensor = lidar(n_rays=90, max_range_m=1.5)
    pose = (0.3 + rng.uniform(0.2, 1.8), -0.2 + rng.uniform(0.2, 1.3), rng.uniform(-math.pi, math.pi))
    angles = sensor.angles()
    readings = np.where(rng.random(angles.size) < 0.2, np.inf, rng.uniform(0.05, 1.6, angles.size))
    dirs = np.array([(*ray_direction(pose[2] + a), 0.0) for a in angles])
    two = update_scan(flat, pose, angles, readings, sensor, method)
    three = update_scan3d(voxels, (pose[0], pose[1], 1.0 + 0.5 * res), dirs, readings, sensor, method)
    assert voxels.prob[0].tobytes() == flat.prob.tobytes()
    assert three == two


def test_every_method_moves_voxels_the_right_way_and_keeps_them_in_range():
    grid = OccupancyGrid3D((10, 10, 10), 0.1, prior=0.3)
    truth = np.zeros(grid.shape, bool)
    truth[:, :, 8] = True  # a wall at x in [0.8, 0.9)
    start = (0.25, 0.55, 0.45)
    rng = np.random.default_rng(0)
    dirs = unit_rays(rng, 200)
    dirs = np.vstack([dirs[dirs[:, 0] > 0.7], [(1.0, 0.0, 0.0)]])  # rays towards the wall, one straight at it
    readings = cast_ranges3d(truth, grid, start, dirs, SENSOR.z_max_m)
    for method in ("exact", "sequential", "logodds", "approx"):
        g = grid.copy()
        update = update_scan3d_cells(g, start, dirs, np.minimum(readings, SENSOR.z_max_m), SENSOR, method)
        assert update.entropy_change_bits < 0 and update.flat_cells.size > 0
        assert np.all((g.prob >= g.p_min) & (g.prob <= g.p_max)) and not np.isnan(g.prob).any()
        assert g.prob[4, 5, 8] > 0.3 > g.prob[4, 5, 5], method  # the wall ahead, free space before it (prior 0.3)


def test_bad_input_is_refused_with_nothing_changed():
    grid = OccupancyGrid3D((2, 2, 2), 0.1)
    before = grid.prob.copy()
    d = [(1.0, 0.0, 0.0)]
    with pytest.raises(ValueError, match="method must be one of"):
        update_scan3d(grid, (0.05, 0.05, 0.05), d, [0.1], SENSOR, "nope")
    with pytest.raises(ValueError, match="ranges_m"):
        update_scan3d(grid, (0.05, 0.05, 0.05), d, [0.1, 0.2], SENSOR)
    with pytest.raises(ValueError, match="unit vectors"):
        update_scan3d(grid, (0.05, 0.05, 0.05), [(2.0, 0.0, 0.0)], [0.1], SENSOR)
    with pytest.raises(TypeError, match="OccupancyGrid3D"):
        update_scan3d(OccupancyGrid((2, 2), 0.1), (0.05, 0.05, 0.05), d, [0.1], SENSOR)
    grid.prob[0, 0, 0] = 1.0
    with pytest.raises(ValueError, match="p_min, p_max"):
        update_scan3d(grid, (0.05, 0.05, 0.05), d, [0.1], SENSOR)
    grid.prob[0, 0, 0] = 0.5
    np.testing.assert_array_equal(grid.prob, before)
