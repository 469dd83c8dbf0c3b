"""Disk-robot motion: the capsule test against dense sampling, and no motion into or through walls."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from envs.generators import maze_map
from envs.maps import GridMap, draw_start
from envs.robot import disk_fits, fits_mask, move, segment_box_dist2

coord = st.floats(-3.0, 3.0, allow_nan=False)


def dense_dist2(ax, ay, bx, by, x0, y0, x1, y1, n=400) -> float:
    """Oracle: the smallest squared distance from points densely sampled on the segment to the box."""
    t = np.linspace(0.0, 1.0, n)
    px, py = ax + t * (bx - ax), ay + t * (by - ay)
    dx = np.maximum.reduce([x0 - px, np.zeros(n), px - x1])
    dy = np.maximum.reduce([y0 - py, np.zeros(n), py - y1])
    return float(np.min(dx * dx + dy * dy))


@given(coord, coord, coord, coord, coord, coord, st.floats(0.01, 2.0), st.floats(0.01, 2.0))
def test_segment_box_distance_equals_dense_sampling(ax, ay, bx, by, x0, y0, w, h):
    exact = segment_box_dist2(ax, ay, bx, by, x0, y0, x0 + w, y0 + h)
    oracle = dense_dist2(ax, ay, bx, by, x0, y0, x0 + w, y0 + h)
    # Sampling overestimates by at most one sample spacing.
    step = math.hypot(bx - ax, by - ay) / 399
    assert exact <= oracle + 1e-12
    assert math.sqrt(oracle) - math.sqrt(exact) <= step + 1e-9


def wall_map(column: int, size: int = 20, res: float = 0.1) -> GridMap:
    occ = np.zeros((size, size), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, column] = True
    return GridMap(occ, res)


def test_a_long_step_cannot_tunnel_through_a_thin_wall():
    m = wall_map(10)
    start = (0.55, 1.0, 0.0)
    pose, hit = move(m, start, 1.0, 0.0, 0.15)  # would end at x = 1.55, beyond the wall at [1.0, 1.1)
    assert hit and pose == start


def test_diagonal_wall_with_corner_contacts_blocks_a_diagonal_move():
    occ = np.zeros((20, 20), dtype=bool)
    for k in range(20):
        occ[k, 19 - k] = True  # cells touch only at corners
    m = GridMap(occ, 0.1)
    start = (0.55, 0.55, math.pi / 4)
    assert disk_fits(m, 0.55, 0.55, 0.05)
    _, hit = move(m, start, 2.0, 0.0, 0.05)
    assert hit
    _, hit_tiny = move(m, start, 2.0, 0.0, 1e-6)  # even a tiny robot cannot slip between corners
    assert hit_tiny


def test_turning_in_place_never_collides_and_a_free_step_moves_exactly():
    m = wall_map(15)
    pose, hit = move(m, (0.5, 1.0, 0.0), 0.0, 1.0, 0.15)
    assert not hit and pose[:2] == (0.5, 1.0) and pose[2] == pytest.approx(1.0)
    pose, hit = move(m, (0.5, 1.0, 0.0), 0.3, 0.0, 0.15)
    assert not hit and pose == pytest.approx((0.8, 1.0, 0.0))


def test_an_arc_ends_where_the_unicycle_model_says():
    m = GridMap(np.pad(np.zeros((58, 58), bool), 1, constant_values=True), 0.1)
    v, w, dt = 0.4, 1.0, 0.5
    pose, hit = move(m, (3.0, 3.0, 0.3), v * dt, w * dt, 0.15)
    r = v / w
    expect = (3.0 + r * (math.sin(0.3 + w * dt) - math.sin(0.3)), 3.0 - r * (math.cos(0.3 + w * dt) - math.cos(0.3)))
    assert not hit and pose[:2] == pytest.approx(expect, abs=1e-12) and pose[2] == pytest.approx(0.3 + w * dt)


def disk_overlaps(m: GridMap, x: float, y: float, r: float) -> bool:
    """Oracle: dense points on the disk's boundary and inside it land in an obstacle cell or off the grid."""
    rho, phi = np.meshgrid(np.linspace(0.0, r * (1 - 1e-9), 12), np.linspace(0, 2 * math.pi, 72, endpoint=False))
    px, py = x + rho * np.cos(phi), y + rho * np.sin(phi)
    col = np.floor((px - m.origin_m[0]) / m.resolution_m).astype(int)
    row = np.floor((py - m.origin_m[1]) / m.resolution_m).astype(int)
    rows, cols = m.shape
    off = (row < 0) | (row >= rows) | (col < 0) | (col >= cols)
    return bool(off.any() or m.occupied[np.clip(row, 0, rows - 1), np.clip(col, 0, cols - 1)].any())


@pytest.mark.parametrize("seed", range(4))
def test_random_drives_never_overlap_an_obstacle_along_the_whole_path(seed):
    rng = np.random.default_rng(seed)
    m = maze_map(rng, (40, 40), 0.1, corridor_m=0.6)  # thin walls, narrow corridors, many corners
    radius = 0.1
    pose = draw_start(m, radius, rng)
    assert disk_fits(m, pose[0], pose[1], radius)
    moved = 0
    for _ in range(400):
        dist, turn = rng.uniform(0.0, 0.25), rng.uniform(-1.5, 1.5) * (rng.random() < 0.5)
        new, hit = move(m, pose, dist, turn, radius)
        if hit:
            assert new == pose
            pose = (pose[0], pose[1], rng.uniform(-math.pi, math.pi))  # turn away from the wall
            continue
        moved += 1
        # Dense points along the driven arc: the disk never touches a wall cell.
        for s in np.linspace(0.0, 1.0, 9)[1:]:
            mid, _ = move(m, pose, dist * s, turn * s, 0.0)
            assert not disk_overlaps(m, mid[0], mid[1], radius)
        pose = new
    assert moved > 100


@pytest.mark.parametrize("seed", range(6))
def test_fits_mask_equals_disk_fits_at_every_cell_centre(seed):
    # The whole-grid mask skips the exact test where no obstacle is near; the oracle tests every cell.
    rng = np.random.default_rng(seed)
    rows, cols = rng.integers(1, 30, size=2)
    occ = rng.random((rows, cols)) < rng.choice([0.0, 0.01, 0.05, 0.3])
    res = float(rng.choice([0.05, 0.1, 0.137]))
    origin = (float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)))
    m = GridMap(occ, res, origin)
    for radius in (0.5 * res, res, 2.5 * res, float(rng.uniform(0.01, 0.6))):
        mask = fits_mask(m, radius)
        ys, xs = origin[1] + (np.arange(rows) + 0.5) * res, origin[0] + (np.arange(cols) + 0.5) * res
        oracle = np.array(
            [[not occ[i, j] and disk_fits(m, xs[j], ys[i], radius) for j in range(cols)] for i in range(rows)]
        )
        np.testing.assert_array_equal(mask, oracle)
