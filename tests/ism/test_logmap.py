"""Mapping a log and scoring maps on held-out scans, on a log simulated from a known map."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ism import OccupancyGrid, cast_ranges
from ism.logs.carmen import LaserLog, carmen_bearings
from ism.logs.logmap import grid_for_log, heldout_log_likelihood, log_sensor, map_log, split_scans


def simulated_log(n_scans: int = 40, seed: int = 0) -> tuple[LaserLog, np.ndarray, OccupancyGrid]:
    rng = np.random.default_rng(seed)
    truth = np.zeros((80, 100), dtype=bool)
    truth[[0, -1], :] = truth[:, [0, -1]] = True
    truth[40, 10:70] = True
    frame = OccupancyGrid(truth.shape, 0.05)
    bearings = carmen_bearings(180)
    sensor = log_sensor(bearings, max_range_m=8.0)
    poses, ranges = [], []
    for k in range(n_scans):
        pose = (0.5 + 4.0 * k / n_scans, 1.0 if k % 2 else 3.0, rng.uniform(-math.pi, math.pi))
        poses.append(pose)
        ranges.append(sensor.sample(cast_ranges(truth, frame, pose, bearings, sensor.z_max_m), rng))
    r = np.array(ranges)
    r[r >= sensor.z_max_m] = np.inf
    log = LaserLog(r, np.array(poses), bearings, np.arange(n_scans, dtype=float), np.arange(n_scans) + 1, "sim")
    return log, truth, frame


def test_split_holds_out_every_kth_scan():
    mapped, held = split_scans(10, 3)
    np.testing.assert_array_equal(held, [2, 5, 8])
    assert sorted([*mapped, *held]) == list(range(10))
    assert split_scans(4, None)[1].size == 0
    with pytest.raises(ValueError, match="heldout_every"):
        split_scans(10, 1)


def test_the_grid_holds_every_pose_and_endpoint():
    log, _, _ = simulated_log()
    sensor = log_sensor(log.bearings_rad, max_range_m=8.0)
    grid = grid_for_log(log, 0.05, sensor)
    x0, x1, y0, y1 = grid.extent_m
    assert x0 < 0.0 and x1 > 5.0 and y0 < 0.0 and y1 > 4.0 and grid.prob.max() == pytest.approx(0.1)


def test_the_true_map_scores_higher_on_held_out_scans_than_a_blank_map_and_maps_learn():
    log, truth, frame = simulated_log()
    sensor = log_sensor(log.bearings_rad, max_range_m=8.0)
    mapped, held = split_scans(len(log), 4)
    known = OccupancyGrid(truth.shape, 0.05, prior=np.where(truth, 0.9999, 0.0001))
    blank = OccupancyGrid(truth.shape, 0.05, prior=0.1)
    ll_known, n = heldout_log_likelihood(known, log, held, sensor)
    ll_blank, _ = heldout_log_likelihood(blank, log, held, sensor)
    assert n > 0.9 * held.size * 180 and ll_known > ll_blank + 1.0
    for method in ("exact", "logodds"):
        grid = OccupancyGrid(truth.shape, 0.05, prior=0.1)
        calls = []
        res = map_log(log, method, grid, sensor, mapped, progress=calls.append)
        assert res.n_scans_mapped == mapped.size == len(calls)
        ll, _ = heldout_log_likelihood(grid, log, held, sensor)
        assert ll_blank < ll < ll_known, method
    with pytest.raises(ValueError, match="method"):
        map_log(log, "magic", blank, sensor)
