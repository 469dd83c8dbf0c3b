"""The expected gain of a depth image on a voxel grid: a grid of one layer with level rays gives
the 2-D gains, banded stays within its bound of exact, and an image's gain is what its rays' sum."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ism import OccupancyGrid, OccupancyGrid3D, kinect_depth, lidar
from ism.gain import ray_gain, scan_gains
from ism.gain3d import scan_gains3d
from ism.raycast import ray_direction
from ism.raycast3d import traverse_ray3d


@pytest.mark.parametrize("method", ["exact", "banded"])
def test_one_layer_with_level_rays_gives_the_2d_gains(method):
    rng = np.random.default_rng(0)
    rows, cols, res = 24, 30, 0.1
    prior = rng.uniform(0.05, 0.95, (rows, cols))
    flat = OccupancyGrid((rows, cols), res, (0.2, -0.1), prior=prior)
    voxels = OccupancyGrid3D((1, rows, cols), res, (0.2, -0.1, 0.0), prior=prior[None])
    sensor = lidar(n_rays=36, max_range_m=1.5)
    poses = np.column_stack([rng.uniform(0.5, 2.8, 5), rng.uniform(0.3, 2.0, 5), rng.uniform(-3, 3, 5)])
    g2, b2 = scan_gains(flat, poses, sensor.angles(), sensor, method)
    dirs = np.array([[(*ray_direction(h + a), 0.0) for a in sensor.angles()] for h in poses[:, 2]])
    starts = np.column_stack([poses[:, :2], np.full(5, 0.05)])
    g3, b3 = scan_gains3d(voxels, starts, dirs, sensor, method)
    np.testing.assert_array_equal(g3, g2)
    np.testing.assert_array_equal(b3, b2)


def test_banded_is_within_its_bound_of_exact_and_an_image_is_the_sum_of_its_rays():
    rng = np.random.default_rng(1)
    grid = OccupancyGrid3D((10, 12, 14), 0.1, prior=rng.uniform(0.02, 0.6, (10, 12, 14)))
    camera = kinect_depth(6, 4, max_range_m=1.6, z_min_m=0.2)
    poses = [(0.3, 0.6, 0.5, 0.0, p, y) for p, y in ((0.0, 0.0), (0.3, 0.5), (-0.2, -0.4))]
    starts = np.array([p[:3] for p in poses])
    dirs = np.stack([camera.directions(p) for p in poses])
    exact, _ = scan_gains3d(grid, starts, dirs, camera.beam, "exact")
    banded, bound = scan_gains3d(grid, starts, dirs, camera.beam, "banded")
    assert np.all(np.abs(banded - exact) <= bound + 1e-9)
    for i, pose in enumerate(poses):  # the image's gain is the sum of its rays' (ism.ray_gain)
        total = 0.0
        for d in dirs[i]:
            ray = traverse_ray3d(grid, pose[:3], d, camera.beam.z_max_m)
            total += ray_gain(grid.prob[ray.layers, ray.rows, ray.cols], ray.entry_m, ray.exit_m, camera.beam).bits
        assert exact[i] == pytest.approx(total, rel=1e-12, abs=1e-12)


def test_bad_views_are_refused():
    grid = OccupancyGrid3D((2, 2, 2), 0.1)
    beam = kinect_depth(2, 2).beam
    with pytest.raises(ValueError, match="starts_m"):
        scan_gains3d(grid, [(0.0, 0.0)], np.zeros((1, 1, 3)), beam)
    with pytest.raises(ValueError, match="unit vectors"):
        scan_gains3d(grid, [(0.0, 0.0, 0.0)], np.ones((1, 1, 3)), beam)
    with pytest.raises(ValueError, match=r"\(N, R, 3\)"):
        scan_gains3d(grid, [(0.0, 0.0, 0.0)], np.ones((2, 1, 3)) / math.sqrt(3), beam)
