"""update_scan_batch equals N single updates bit for bit; bad input in one grid refuses the whole call."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ism
from ism import GridBatch, update_scan_batch, update_scan_cells

N = 6
SHAPE = (40, 48)
RES = 0.1


def room() -> np.ndarray:
    truth = np.zeros(SHAPE, dtype=bool)
    truth[[0, -1], :] = truth[:, [0, -1]] = True
    truth[20, 5:30] = True
    truth[5:15, 35] = True
    return truth


def scans(rng: np.random.Generator, sensor: ism.BeamModel, truth: np.ndarray, grid: ism.OccupancyGrid):
    """Poses inside and outside the grid (rays that leave it), and sampled readings with max
    readings, NaN and returns inside the blind zone."""
    poses = np.column_stack([rng.uniform(0.3, 4.5, N), rng.uniform(0.3, 3.7, N), rng.uniform(-math.pi, math.pi, N)])
    poses[0, :2] = (-0.5, 2.0)  # outside the grid, looking in or away
    angles = sensor.angles()
    ranges = np.stack([sensor.sample(ism.cast_ranges(truth, grid, p, angles, sensor.z_max_m), rng) for p in poses])
    ranges[1, :3] = (np.nan, np.inf, 0.5 * sensor.z_min_m)
    return poses, angles, ranges


SENSORS = {
    "lidar": ism.lidar(n_rays=60, max_range_m=3.0),
    "kinect": ism.kinect(n_rays=32, max_range_m=3.0),
    "short": ism.lidar(n_rays=40, max_range_m=2.5, w_hit=0.7, w_short=0.2, lambda_short_per_m=2.0),
}


# The baselines stop at the grid's edge; only the exact methods run rays on past it.
CASES = [("exact", 0.1), ("sequential", 0.1)] + [(m, 0.0) for m in ("exact", "sequential", "logodds", "approx")]


@pytest.mark.slow
@pytest.mark.parametrize(("method", "outside_prior"), CASES)
@pytest.mark.parametrize("sensor_name", sorted(SENSORS))
def test_a_batch_update_equals_single_updates_bit_for_bit(method, outside_prior, sensor_name):
    sensor = SENSORS[sensor_name]
    rng = np.random.default_rng(7)
    truth = room()
    batch = GridBatch(N, SHAPE, RES, prior=0.1, p_min=np.linspace(1e-4, 1e-3, N), outside_prior=outside_prior)
    singles = [batch.grid(i).copy() for i in range(N)]
    for _ in range(4):  # later scans start from maps that earlier scans changed
        poses, angles, ranges = scans(rng, sensor, truth, singles[0])
        update = update_scan_batch(batch, poses, angles, ranges, sensor, method)
        for i in range(N):
            single = update_scan_cells(singles[i], poses[i], angles, ranges[i], sensor, method)
            assert np.array_equal(batch.prob[i], singles[i].prob)
            assert update.entropy_change_bits[i] == single.entropy_change_bits
            assert np.array_equal(update.cells(i), single.flat_cells)
    assert update.offsets[-1] == update.flat_cells.size


def test_method_options_reach_the_batch_and_are_checked():
    sensor = SENSORS["lidar"]
    rng = np.random.default_rng(1)
    truth = room()
    batch = GridBatch(N, SHAPE, RES, prior=0.2)
    single = batch.grid(2).copy()
    poses, angles, ranges = scans(rng, sensor, truth, single)
    update_scan_batch(batch, poses, angles, ranges, sensor, "logodds", p_hit=0.8, alpha_m=0.3)
    update_scan_cells(single, poses[2], angles, ranges[2], sensor, "logodds", p_hit=0.8, alpha_m=0.3)
    assert np.array_equal(batch.prob[2], single.prob)
    with pytest.raises(ValueError, match="p_hit"):
        update_scan_batch(batch, poses, angles, ranges, sensor, "logodds", p_hit=1.5)
    with pytest.raises(TypeError, match="takes no options"):
        update_scan_batch(batch, poses, angles, ranges, sensor, "exact", p_hit=0.8)
    with pytest.raises(ValueError, match="method must be one of"):
        update_scan_batch(batch, poses, angles, ranges, sensor, "magic")


def test_the_grid_view_shares_the_batch_memory():
    batch = GridBatch(3, SHAPE, RES, prior=0.3)
    g = batch.grid(1)
    g.prob[0, 0] = 0.7
    assert batch.prob[1, 0, 0] == 0.7 and batch.prob[0, 0, 0] == 0.3
    batch.fill(1, 0.5)
    assert np.all(g.prob == 0.5)


@pytest.mark.parametrize(
    ("spoil", "match"),
    [
        (lambda b, p, r: b.prob.__setitem__((4, 3, 3), 2.0), "grid 4: batch.prob"),
        (lambda b, p, r: b.prob.__setitem__((2, 3, 3), np.nan), "grid 2: batch.prob"),
        (lambda b, p, r: p.__setitem__((3, 1), np.nan), "grid 3: poses"),
        (lambda b, p, r: r.__setitem__((5, 7), -1.0), "grid 5: ranges_m"),
        (lambda b, p, r: r.__setitem__((1, 0), -np.inf), "grid 1: ranges_m"),
    ],
)
def test_one_bad_grid_refuses_the_call_and_no_grid_changes(spoil, match):
    sensor = SENSORS["lidar"]
    rng = np.random.default_rng(3)
    batch = GridBatch(N, SHAPE, RES, prior=0.1)
    poses, angles, ranges = scans(rng, sensor, room(), batch.grid(0))
    spoil(batch, poses, ranges)
    before = batch.prob.copy()
    with pytest.raises(ValueError, match=match):
        update_scan_batch(batch, poses, angles, ranges, sensor)
    assert np.array_equal(batch.prob, before, equal_nan=True)


def test_shapes_are_checked():
    sensor = SENSORS["lidar"]
    batch = GridBatch(2, SHAPE, RES, prior=0.1)
    angles = sensor.angles()
    with pytest.raises(ValueError, match=r"poses must be .* shape \(2, 3\)"):
        update_scan_batch(batch, np.zeros((3, 3)), angles, np.zeros((2, angles.size)), sensor)
    with pytest.raises(ValueError, match=r"ranges_m must have shape \(2, 60\)"):
        update_scan_batch(batch, np.ones((2, 3)), angles, np.zeros((2, 5)), sensor)
    with pytest.raises(TypeError, match="batch must be an ism.GridBatch"):
        update_scan_batch(batch.grid(0), np.ones((2, 3)), angles, np.zeros((2, 60)), sensor)
    with pytest.raises(ValueError, match="grid 1: p_min and p_max"):
        GridBatch(2, SHAPE, RES, p_min=[1e-4, 0.9], p_max=0.5)
