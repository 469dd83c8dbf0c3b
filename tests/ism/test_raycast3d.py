"""Voxel traversal against dense sampling along the ray, the 2-D traversal in a grid of one layer,
and the ground-truth cast."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from ism import OccupancyGrid, traverse_ray
from ism.grid3d import OccupancyGrid3D
from ism.raycast import ray_direction
from ism.raycast3d import cast_ranges3d, check_directions, traverse_ray3d


def unit(theta: float, phi: float) -> np.ndarray:
    """The unit vector at azimuth ``theta`` and elevation ``phi``."""
    return np.array([math.cos(phi) * math.cos(theta), math.cos(phi) * math.sin(theta), math.sin(phi)])


def dense_check(grid: OccupancyGrid3D, start, d: np.ndarray, max_range: float, samples: int = 20000) -> None:
    """Every sample point along the ray lies in the traversal voxel whose [entry, exit) holds it,
    and every traversed piece longer than two sample spacings holds at least one sample."""
    ray = traverse_ray3d(grid, start, d, max_range)
    res = grid.resolution_m
    t = (np.arange(samples) + 0.5) * (max_range / samples)
    d = np.where(np.abs(d) < 8 * 2.220446049250313e-16, 0.0, d)  # the traversal's own snap of residues
    g = [(start[i] + t * d[i] - grid.origin_m[i]) / res for i in range(3)]
    layers, rows, cols = grid.shape
    inside = (g[0] >= 0) & (g[0] < cols) & (g[1] >= 0) & (g[1] < rows) & (g[2] >= 0) & (g[2] < layers)
    t = t[inside]
    g = [v[inside] for v in g]
    if len(ray) == 0:
        assert t.size == 0
        return
    assert np.all(np.diff(ray.entry_m) > 0)
    np.testing.assert_allclose(ray.entry_m[1:], ray.exit_m[:-1], rtol=0, atol=1e-12)
    assert ray.exit_m[-1] <= max_range + 1e-12
    k = np.searchsorted(ray.exit_m, t, side="right")
    assert np.all(k < len(ray)), "a sample beyond the last traversed voxel"
    spacing = max_range / samples
    long_pieces = np.flatnonzero(ray.exit_m - ray.entry_m > 2.5 * spacing)
    assert set(long_pieces) <= set(np.unique(k)), "a traversed piece outside the grid"
    near = lambda v: np.minimum(v - np.floor(v), np.ceil(v) - v) < 1e-7  # noqa: E731
    clear = ~((near(g[0]) & (d[0] != 0)) | (near(g[1]) & (d[1] != 0)) | (near(g[2]) & (d[2] != 0)))
    np.testing.assert_array_equal(ray.cols[k[clear]], np.floor(g[0][clear]).astype(int))
    np.testing.assert_array_equal(ray.rows[k[clear]], np.floor(g[1][clear]).astype(int))
    np.testing.assert_array_equal(ray.layers[k[clear]], np.floor(g[2][clear]).astype(int))
    # Consecutive voxels are neighbours (26-connected), and none is crossed twice.
    for axis in (ray.layers, ray.rows, ray.cols):
        assert np.all(np.abs(np.diff(axis)) <= 1)
    flat = (ray.layers * rows + ray.rows) * cols + ray.cols
    assert np.unique(flat).size == flat.size


grids = st.builds(
    lambda layers, rows, cols, res, ox, oy, oz: OccupancyGrid3D((layers, rows, cols), res, (ox, oy, oz)),
    st.integers(1, 20),
    st.integers(1, 20),
    st.integers(1, 20),
    st.sampled_from([0.05, 0.1, 0.25, 1.0]),
    st.floats(-3, 3),
    st.floats(-3, 3),
    st.floats(-3, 3),
)


@given(
    grids,
    st.tuples(st.floats(-0.2, 1.2), st.floats(-0.2, 1.2), st.floats(-0.2, 1.2)),
    st.floats(-math.pi, math.pi),
    st.floats(-math.pi / 2, math.pi / 2),
    st.floats(0.01, 20),
)
@example(OccupancyGrid3D((1, 1, 1), 0.05), (0.0, 0.0, 0.0), 0.0, 0.0, 1.0)  # along the grid's lower edges
def test_traversal_equals_dense_sampling_random_rays(grid, uvw, theta, phi, max_range):
    x0, x1, y0, y1, z0, z1 = grid.extent_m
    start = (x0 + uvw[0] * (x1 - x0), y0 + uvw[1] * (y1 - y0), z0 + uvw[2] * (z1 - z0))
    dense_check(grid, start, unit(theta, phi), max_range)


@pytest.mark.parametrize("d", [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)])
@pytest.mark.parametrize("start", [(2.5, 2.5, 2.5), (2.0, 2.0, 2.0), (0.0, 3.0, 5.0)])
def test_axis_rays_on_centres_and_boundaries(d, start):
    dense_check(OccupancyGrid3D((6, 6, 6), 1.0), start, np.array(d, dtype=float), 12.0)


@pytest.mark.parametrize("d", [(1, 1, 1), (-1, 1, -1), (1, 1, 0), (0, -1, 1)])
def test_rays_through_edges_and_corners_step_diagonally(d):
    grid = OccupancyGrid3D((6, 6, 6), 1.0)
    v = np.array(d, dtype=float) / np.linalg.norm(d)
    ray = traverse_ray3d(grid, (3.0, 3.0, 3.0), v, 2.9)
    steps = np.abs(np.diff(np.stack([ray.layers, ray.rows, ray.cols]), axis=1))
    assert np.all(steps.sum(axis=0) == np.count_nonzero(d))  # every crossed axis at once
    dense_check(grid, (3.0, 3.0, 3.0), v, 2.9)


@given(
    st.integers(1, 30),
    st.integers(1, 30),
    st.sampled_from([0.05, 0.1, 0.25]),
    st.floats(-0.2, 1.2),
    st.floats(-0.2, 1.2),
    st.floats(0.0, 0.999),
    st.floats(-4 * math.pi, 4 * math.pi),
    st.floats(0.01, 10),
)
def test_one_layer_with_level_rays_is_the_2d_traversal_bit_for_bit(rows, cols, res, u, v, w, angle, max_range):
    flat = OccupancyGrid((rows, cols), res, (0.3, -0.2))
    voxels = OccupancyGrid3D((1, rows, cols), res, (0.3, -0.2, -0.5))
    x0, x1, y0, y1 = flat.extent_m
    x, y, z = x0 + u * (x1 - x0), y0 + v * (y1 - y0), -0.5 + w * res
    dx, dy = ray_direction(angle)
    two = traverse_ray(flat, x, y, angle, max_range)
    three = traverse_ray3d(voxels, (x, y, z), (dx, dy, 0.0), max_range)
    np.testing.assert_array_equal(three.layers, 0)
    np.testing.assert_array_equal(three.rows, two.rows)
    np.testing.assert_array_equal(three.cols, two.cols)
    assert three.entry_m.tobytes() == two.entry_m.tobytes() and three.exit_m.tobytes() == two.exit_m.tobytes()


@pytest.mark.parametrize("seed", range(5))
def test_cast_is_the_entry_of_the_first_occupied_voxel(seed):
    rng = np.random.default_rng(seed)
    grid = OccupancyGrid3D((8, 10, 12), 0.1, (-0.4, 0.2, 0.0))
    occupied = rng.random(grid.shape) < 0.05
    start = (0.2, 0.7, 0.4)
    dirs = np.stack([unit(t, p) for t, p in zip(rng.uniform(-3, 3, 50), rng.uniform(-1.5, 1.5, 50), strict=True)])
    got = cast_ranges3d(occupied, grid, start, dirs, 2.0)
    for r, d in enumerate(dirs):
        ray = traverse_ray3d(grid, start, d, 2.0)
        hit = np.flatnonzero(occupied[ray.layers, ray.rows, ray.cols])
        assert got[r] == (ray.entry_m[hit[0]] if hit.size else math.inf)


def test_bad_input_is_refused_by_name():
    grid = OccupancyGrid3D((2, 2, 2), 0.1)
    with pytest.raises(ValueError, match="unit vectors"):
        check_directions([[1.0, 1.0, 0.0]])
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        check_directions([[1.0, 0.0]])
    with pytest.raises(ValueError, match="finite"):
        check_directions([[math.nan, 0.0, 0.0]])
    with pytest.raises(ValueError, match="start_m"):
        traverse_ray3d(grid, (0.0, 0.0), (1.0, 0.0, 0.0), 1.0)
    with pytest.raises(ValueError, match="max_range_m"):
        traverse_ray3d(grid, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), -1.0)
    with pytest.raises(TypeError, match="OccupancyGrid3D"):
        traverse_ray3d(OccupancyGrid((2, 2), 0.1), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 1.0)
    with pytest.raises(ValueError, match="bool array"):
        cast_ranges3d(np.zeros((2, 2, 3), bool), grid, (0.0, 0.0, 0.0), [(1.0, 0.0, 0.0)], 1.0)
    with pytest.raises(ValueError, match="at most"):
        OccupancyGrid3D((2048, 2048, 2048), 0.1)
    with pytest.raises(ValueError, match="layers"):
        OccupancyGrid3D((0, 2, 2), 0.1)
