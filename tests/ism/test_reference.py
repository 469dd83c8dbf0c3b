"""The numba scan kernel equals the independent NumPy implementation of the same update."""

from __future__ import annotations

import numpy as np
import pytest

import ism
from ism import OccupancyGrid, update_scan
from ism.reference import synergistic_update_numpy


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("sensor", [ism.lidar(n_rays=48, max_range_m=4.0), ism.kinect(n_rays=32),
                                    ism.lidar(n_rays=16, max_range_m=3.0, w_short=0.1, z_min_m=0.0)],
                         ids=["lidar", "kinect", "lidar_short"])
def test_numba_scan_equals_numpy_reference(seed, sensor):
    rng = np.random.default_rng(seed)
    shape = (48, 64)
    grid = OccupancyGrid(shape, 0.07, origin_m=(-1.0, -0.5), prior=rng.uniform(0.02, 0.98, shape))
    truth = rng.random(shape) < 0.05
    twin = grid.copy()
    for _ in range(3):
        pose = (rng.uniform(-1.0, 3.4), rng.uniform(-0.5, 2.8), rng.uniform(-np.pi, np.pi))
        first = ism.cast_ranges(truth, grid, pose, sensor.angles(), sensor.z_max_m)
        readings = sensor.sample(first, rng)
        dh = update_scan(grid, pose, sensor.angles(), readings, sensor, method="exact")
        dh_ref = synergistic_update_numpy(twin, pose, sensor.angles(), readings, sensor)
        np.testing.assert_allclose(grid.prob, twin.prob, rtol=0, atol=1e-12)
        assert dh == pytest.approx(dh_ref, abs=1e-8)
