"""The occupancy grid: conventions, entropy, copies and files."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ism import OccupancyGrid, cell_entropy_bits, entropy_bits


def test_world_cell_round_trip_and_convention():
    grid = OccupancyGrid((4, 6), 0.5, origin_m=(-1.0, 2.0))
    assert grid.world_to_cell(-1.0, 2.0) == (0, 0)
    assert grid.world_to_cell(-0.51, 2.49) == (0, 0)
    row, col = grid.world_to_cell(0.0, 3.2)  # x picks the column, y the row
    assert (row, col) == (2, 2)
    x, y = grid.cell_to_world(2, 2)
    assert (x, y) == (0.25, 3.25)
    rows, cols = np.meshgrid(np.arange(4), np.arange(6), indexing="ij")
    back = grid.world_to_cell(*grid.cell_to_world(rows, cols))
    np.testing.assert_array_equal(back[0], rows)
    np.testing.assert_array_equal(back[1], cols)
    assert grid.extent_m == (-1.0, 2.0, 2.0, 4.0)
    assert grid.contains(1.99, 3.99) and not grid.contains(2.0, 3.0) and not grid.contains(-1.01, 3.0)


def test_entropy_in_bits():
    grid = OccupancyGrid((3, 5), 0.1, prior=0.5)
    assert grid.entropy() == pytest.approx(15.0)
    grid.prob[0, 0] = 0.1
    h = -(0.1 * math.log2(0.1) + 0.9 * math.log2(0.9))
    assert grid.cell_entropy()[0, 0] == pytest.approx(h)
    assert grid.entropy() == pytest.approx(14.0 + h)
    assert entropy_bits(np.array([0.0, 1.0, 0.5])) == 1.0
    np.testing.assert_allclose(cell_entropy_bits(np.array([[0.5, 0.1]])), [[1.0, h]])
    with pytest.raises(ValueError, match="prob"):
        entropy_bits(np.array([0.2, 1.5]))


def test_prior_is_clamped_and_can_be_an_array():
    grid = OccupancyGrid((2, 2), 1.0, prior=np.array([[0.0, 1.0], [0.3, 0.7]]))
    np.testing.assert_array_equal(grid.prob, [[1e-4, 1 - 1e-4], [0.3, 0.7]])
    assert grid.prob.dtype == np.float64 and grid.prob.flags.c_contiguous


def test_copy_is_independent_and_equal():
    grid = OccupancyGrid((3, 3), 0.2, prior=0.4)
    twin = grid.copy()
    assert twin == grid
    twin.prob[1, 1] = 0.9
    assert grid.prob[1, 1] == 0.4 and twin != grid


def test_save_load_round_trip(tmp_path):
    grid = OccupancyGrid((5, 7), 0.05, origin_m=(1.5, -2.0), prior=0.2, p_min=1e-3, p_max=0.99)
    grid.prob[2, 3] = 0.75
    path = grid.save(tmp_path / "map")
    assert path.name == "map.npz" and path.exists()
    assert not list(tmp_path.glob("*.tmp*"))
    loaded = OccupancyGrid.load(path)
    assert loaded == grid
    assert (loaded.p_min, loaded.p_max, loaded.origin_m) == (1e-3, 0.99, (1.5, -2.0))


def test_load_rejects_foreign_files(tmp_path):
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="missing arrays"):
        OccupancyGrid.load(tmp_path / "other.npz")
    np.savez(
        tmp_path / "bad.npz",
        format_version=1,
        prob=np.full((2, 2), 2.0),
        resolution_m=0.1,
        origin_m=np.zeros(2),
        clamps=np.array([1e-4, 0.9999]),
    )
    with pytest.raises(ValueError, match="prior"):
        OccupancyGrid.load(tmp_path / "bad.npz")


@pytest.mark.parametrize(
    "kwargs, exc, name",
    [
        (dict(shape=(0, 3), resolution_m=0.1), ValueError, "shape"),
        (dict(shape=(2.5, 3), resolution_m=0.1), TypeError, "shape"),
        (dict(shape=(True, 3), resolution_m=0.1), TypeError, "shape"),
        (dict(shape=(2, 3, 4), resolution_m=0.1), ValueError, "shape"),
        (dict(shape=(2, 3), resolution_m=0.1, prior="0.3"), TypeError, "prior"),
        (dict(shape=(2, 3), resolution_m=0.1, origin_m=3), ValueError, "origin_m"),
        (dict(shape=(2, 3), resolution_m=0.0), ValueError, "resolution_m"),
        (dict(shape=(2, 3), resolution_m=-1.0), ValueError, "resolution_m"),
        (dict(shape=(2, 3), resolution_m=float("nan")), ValueError, "resolution_m"),
        (dict(shape=(2, 3), resolution_m="1"), TypeError, "resolution_m"),
        (dict(shape=(2, 3), resolution_m=0.1, prior=1.5), ValueError, "prior"),
        (dict(shape=(2, 3), resolution_m=0.1, prior=float("nan")), ValueError, "prior"),
        (dict(shape=(2, 3), resolution_m=0.1, prior=np.zeros((3, 2))), ValueError, "prior"),
        (dict(shape=(2, 3), resolution_m=0.1, p_min=0.6, p_max=0.4), ValueError, "p_min"),
        (dict(shape=(2, 3), resolution_m=0.1, origin_m=(0.0,)), ValueError, "origin_m"),
    ],
)
def test_bad_grid_arguments(kwargs, exc, name):
    with pytest.raises(exc, match=name):
        OccupancyGrid(**kwargs)


def test_version_1_files_load_with_nothing_outside(tmp_path):
    np.savez(
        tmp_path / "v1.npz",
        format_version=1,
        prob=np.full((2, 3), 0.25),
        resolution_m=0.1,
        origin_m=np.array([1.0, 2.0]),
        clamps=np.array([1e-4, 0.9999]),
    )
    grid = OccupancyGrid.load(tmp_path / "v1")
    assert grid.outside_prior == 0.0 and grid.shape == (2, 3) and grid.origin_m == (1.0, 2.0)


def test_outside_prior_round_trips(tmp_path):
    grid = OccupancyGrid((2, 2), 0.5, prior=0.2, outside_prior=0.37)
    assert OccupancyGrid.load(grid.save(tmp_path / "g")).outside_prior == 0.37
    assert grid.copy().outside_prior == 0.37
