"""Grid traversal against dense sampling along the ray, and the ground-truth cast."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from ism import OccupancyGrid, cast_ranges, traverse_ray
from ism.oracles.reference import traverse_ray_numpy
from ism.raycast import ray_direction


def dense_check(grid: OccupancyGrid, x: float, y: float, angle: float, max_range: float, samples: int = 20000) -> None:
    """Every sample point along the ray lies in the traversal cell whose [entry, exit) holds it,
    and every traversed piece longer than two sample spacings holds at least one sample."""
    ray = traverse_ray(grid, x, y, angle, max_range)
    res = grid.resolution_m
    t = (np.arange(samples) + 0.5) * (max_range / samples)
    # The traversal snaps directions within a few ulps of an axis onto it (a documented choice);
    # sampling the same direction keeps rays along a grid edge comparable.
    dx, dy = ray_direction(angle)
    px, py = x + t * dx, y + t * dy
    gx, gy = (px - grid.origin_m[0]) / res, (py - grid.origin_m[1]) / res
    inside = (gx >= 0) & (gx < grid.shape[1]) & (gy >= 0) & (gy < grid.shape[0])
    t, gx, gy = t[inside], gx[inside], gy[inside]
    if len(ray) == 0:
        assert t.size == 0
        return
    # Pieces are contiguous, increasing, cover every sample inside the grid and nothing else.
    assert np.all(np.diff(ray.entry_m) > 0)
    np.testing.assert_allclose(ray.entry_m[1:], ray.exit_m[:-1], rtol=0, atol=1e-12)
    assert ray.exit_m[-1] <= max_range + 1e-12
    k = np.searchsorted(ray.exit_m, t, side="right")
    assert np.all(k < len(ray)), "a sample beyond the last traversed cell"
    spacing = max_range / samples
    long_pieces = np.flatnonzero(ray.exit_m - ray.entry_m > 2.5 * spacing)
    assert set(long_pieces) <= set(np.unique(k)), "a traversed piece outside the grid"
    # Each sample lies in its piece's cell. A point within 1e-7 cells of a grid line that the ray
    # crosses at a slant is ambiguous in floating point; those points are left out.
    near = lambda v: np.minimum(v - np.floor(v), np.ceil(v) - v) < 1e-7  # noqa: E731
    clear = ~((near(gx) & (dx != 0.0)) | (near(gy) & (dy != 0.0)))
    np.testing.assert_array_equal(ray.rows[k[clear]], np.floor(gy[clear]).astype(int))
    np.testing.assert_array_equal(ray.cols[k[clear]], np.floor(gx[clear]).astype(int))
    # Consecutive cells are neighbours (8-connected).
    assert np.all(np.abs(np.diff(ray.rows)) <= 1) and np.all(np.abs(np.diff(ray.cols)) <= 1)
    # No cell twice: a straight ray enters a cell once.
    flat = ray.rows * grid.shape[1] + ray.cols
    assert np.unique(flat).size == flat.size


grids = st.builds(
    lambda rows, cols, res, ox, oy: OccupancyGrid((rows, cols), res, (ox, oy)),
    st.integers(1, 40),
    st.integers(1, 40),
    st.sampled_from([0.05, 0.1, 0.25, 1.0]),
    st.floats(-3, 3),
    st.floats(-3, 3),
)


@given(grids, st.floats(-0.2, 1.2), st.floats(-0.2, 1.2), st.floats(-4 * math.pi, 4 * math.pi), st.floats(0.01, 30))
@example(OccupancyGrid((1, 1), 0.05), 0.0, 0.0, -8.222459473361378e-247, 1.0)  # along the grid's lower edge
def test_traversal_equals_dense_sampling_random_rays(grid, u, v, angle, max_range):
    xmin, xmax, ymin, ymax = grid.extent_m
    dense_check(grid, xmin + u * (xmax - xmin), ymin + v * (ymax - ymin), angle, max_range)


@pytest.mark.parametrize("angle", [0.0, math.pi / 2, math.pi, -math.pi / 2, 3 * math.pi / 2])
@pytest.mark.parametrize("start", [(2.5, 3.5), (2.0, 3.5), (2.5, 3.0), (2.0, 3.0), (0.0, 0.0)])
def test_axis_aligned_rays_on_centres_and_boundaries(angle, start):
    grid = OccupancyGrid((8, 10), 1.0)
    dense_check(grid, start[0], start[1], angle, 12.0)


def test_axis_ray_exact_cells_and_distances():
    grid = OccupancyGrid((5, 10), 0.5)
    ray = traverse_ray(grid, 1.25, 0.75, 0.0, 2.0)  # from the centre of cell (1, 2), along +x
    np.testing.assert_array_equal(ray.rows, [1, 1, 1, 1, 1])
    np.testing.assert_array_equal(ray.cols, [2, 3, 4, 5, 6])
    np.testing.assert_allclose(ray.entry_m, [0.0, 0.25, 0.75, 1.25, 1.75], atol=1e-15)
    np.testing.assert_allclose(ray.exit_m, [0.25, 0.75, 1.25, 1.75, 2.0], atol=1e-15)


def test_start_on_outer_boundary_heading_in():
    grid = OccupancyGrid((8, 10), 1.0)
    ray = traverse_ray(grid, 10.0, 3.5, math.pi, 20.0)
    np.testing.assert_array_equal(ray.cols, np.arange(9, -1, -1))
    np.testing.assert_array_equal(ray.rows, np.full(10, 3))
    np.testing.assert_allclose(ray.entry_m, np.arange(10.0), atol=1e-12)
    assert len(traverse_ray(grid, 10.0, 3.5, 0.0, 20.0)) == 0


def test_start_on_boundary_heading_down_is_in_lower_cell():
    grid = OccupancyGrid((4, 4), 1.0)
    ray = traverse_ray(grid, 2.0, 1.5, math.pi, 1.5)  # x = 2 exactly, heading -x
    np.testing.assert_array_equal(ray.cols, [1, 0])
    np.testing.assert_allclose(ray.entry_m, [0.0, 1.0], atol=1e-15)


@pytest.mark.parametrize("angle", [math.pi / 4, 3 * math.pi / 4, -math.pi / 4, -3 * math.pi / 4])
def test_diagonal_through_corners_steps_diagonally(angle):
    grid = OccupancyGrid((6, 6), 1.0)
    ray = traverse_ray(grid, 3.0, 3.0, angle, 2.9)  # starts on a corner, runs through corners
    sx, sy = np.sign(math.cos(angle)), np.sign(math.sin(angle))
    assert len(ray) == 3
    np.testing.assert_array_equal(np.diff(ray.cols), [sx, sx])
    np.testing.assert_array_equal(np.diff(ray.rows), [sy, sy])
    np.testing.assert_allclose(np.diff(ray.entry_m), math.sqrt(2), rtol=1e-12)
    dense_check(grid, 3.0, 3.0, angle, 2.9)


def test_ray_leaving_map_stops_and_ray_from_outside_enters():
    grid = OccupancyGrid((4, 4), 1.0)
    ray = traverse_ray(grid, 3.5, 0.5, 0.0, 100.0)
    assert len(ray) == 1 and ray.exit_m[-1] == pytest.approx(0.5)
    ray = traverse_ray(grid, -2.0, 1.5, 0.0, 100.0)
    np.testing.assert_array_equal(ray.cols, [0, 1, 2, 3])
    np.testing.assert_allclose(ray.entry_m, [2.0, 3.0, 4.0, 5.0])
    assert len(traverse_ray(grid, -2.0, 1.5, math.pi, 100.0)) == 0
    assert len(traverse_ray(grid, -2.0, 1.5, 0.0, 1.0)) == 0


@given(grids, st.floats(0, 1), st.floats(0, 1), st.floats(-math.pi, math.pi), st.floats(0.05, 20))
def test_traversal_equals_numpy_crossing_merge(grid, u, v, angle, max_range):
    xmin, xmax, ymin, ymax = grid.extent_m
    x, y = xmin + u * (xmax - xmin), ymin + v * (ymax - ymin)
    ray = traverse_ray(grid, x, y, angle, max_range)
    rows, cols, entry, exit_ = traverse_ray_numpy(grid, x, y, angle, max_range)
    np.testing.assert_array_equal(ray.rows, rows)
    np.testing.assert_array_equal(ray.cols, cols)
    np.testing.assert_allclose(ray.entry_m, entry, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ray.exit_m, exit_, rtol=0, atol=1e-9)


@given(st.integers(0, 2**32 - 1))
def test_cast_ranges_first_occupied_entry(seed):
    rng = np.random.default_rng(seed)
    grid = OccupancyGrid((20, 25), 0.2, (-1.0, 0.5))
    occupied = rng.random(grid.shape) < 0.08
    x, y = rng.uniform(-1, 4), rng.uniform(0.5, 4.5)
    angles = rng.uniform(-math.pi, math.pi, 16)
    heading = rng.uniform(-math.pi, math.pi)
    got = cast_ranges(occupied, grid, (x, y, heading), angles, 3.0)
    for a, r in zip(angles, got):
        ray = traverse_ray(grid, x, y, heading + a, 3.0)
        hits = np.flatnonzero(occupied[ray.rows, ray.cols])
        expected = ray.entry_m[hits[0]] if hits.size else np.inf
        assert r == expected


def test_cast_ranges_rejects_bad_input():
    grid = OccupancyGrid((4, 4), 1.0)
    occ = np.zeros((4, 4), bool)
    with pytest.raises(TypeError, match="occupied"):
        cast_ranges(occ.astype(int), grid, (1, 1, 0), [0.0], 3.0)
    with pytest.raises(ValueError, match="occupied"):
        cast_ranges(np.zeros((3, 4), bool), grid, (1, 1, 0), [0.0], 3.0)
    with pytest.raises(ValueError, match="pose"):
        cast_ranges(occ, grid, (1, float("nan"), 0), [0.0], 3.0)
    with pytest.raises(ValueError, match="angles_rad"):
        cast_ranges(occ, grid, (1, 1, 0), [[0.0]], 3.0)
    with pytest.raises(ValueError, match="max_range_m"):
        cast_ranges(occ, grid, (1, 1, 0), [0.0], -1.0)
    with pytest.raises(ValueError, match="max_range_m"):
        traverse_ray(grid, 1, 1, 0.0, 0.0)


@pytest.mark.parametrize(
    "a, b", [(3 * math.pi / 2, -math.pi / 2), (math.pi, -math.pi), (math.pi / 2, -3 * math.pi / 2), (2 * math.pi, 0.0)]
)
def test_axis_ray_does_not_depend_on_how_the_angle_is_written(a, b):
    grid = OccupancyGrid((6, 6), 1.0)
    for start in [(2.0, 3.5), (3.5, 2.0), (2.0, 2.0)]:
        ra, rb = traverse_ray(grid, *start, a, 5.0), traverse_ray(grid, *start, b, 5.0)
        np.testing.assert_array_equal(ra.rows, rb.rows)
        np.testing.assert_array_equal(ra.cols, rb.cols)
        np.testing.assert_array_equal(ra.entry_m, rb.entry_m)
    wall = np.zeros((6, 6), bool)
    wall[:, 1] = True
    ranges = cast_ranges(wall, grid, (2.0, 3.5, 0.0), [3 * math.pi / 2, -math.pi / 2], 5.0)
    assert ranges[0] == ranges[1]
