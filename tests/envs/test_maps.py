"""Generators, validation and the reachable region."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.generators import GENERATORS, PAPER_WALLS_M, paper_map, rooms_map
from envs.maps import GridMap, draw_start, reachable_region
from envs.robot import disk_fits, move


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_generators_are_seeded_closed_and_connected(name):
    make = GENERATORS[name]
    a, b = make(np.random.default_rng(4)), make(np.random.default_rng(4))
    assert a == b
    occ = a.occupied
    assert occ[0].all() and occ[-1].all() and occ[:, 0].all() and occ[:, -1].all()
    start = a.start_pose or draw_start(a, 0.15, np.random.default_rng(0))
    region = reachable_region(a, 0.15, start[:2])
    # Nearly all free space is reachable: generators connect everything wider than the robot.
    assert region.free.sum() >= 0.9 * (~occ).sum()
    assert not (region.free & occ).any() and (region.region >= region.free).all()


@pytest.mark.parametrize("name", ["rooms", "hall", "maze"])
def test_generators_vary_with_the_seed_and_take_their_size(name):
    make = GENERATORS[name]
    a = make(np.random.default_rng(1), shape=(48, 80), resolution_m=0.05)
    b = make(np.random.default_rng(2), shape=(48, 80), resolution_m=0.05)
    assert a.shape == (48, 80) and a.resolution_m == 0.05 and a != b


def test_rooms_have_doors_the_robot_passes():
    # Seed 187 once lost a fifth of its rooms to a wall that cut a door (review finding).
    for seed in [*range(30), 187]:
        m = rooms_map(np.random.default_rng(seed))
        labels_free = reachable_region(m, 0.15, draw_start(m, 0.15, np.random.default_rng(seed))[:2]).free
        assert labels_free.sum() >= 0.95 * (~m.occupied).sum()


def test_the_paper_map_has_100_by_100_cells_and_ten_wall_edges():
    m = paper_map()
    assert m.shape == (100, 100) and m.resolution_m == 0.05 and len(PAPER_WALLS_M) == 10
    # Every wall edge is drawn: sample points along each edge fall in wall cells.
    for (x0, y0), (x1, y1) in PAPER_WALLS_M:
        t = np.linspace(0.0, 1.0, 50)
        x, y = np.clip(x0 + t * (x1 - x0), 0, 4.999), np.clip(y0 + t * (y1 - y0), 0, 4.999)
        assert m.occupied[(y / 0.05).astype(int), (x / 0.05).astype(int)].all()
    # The figure-eight (two 1 m circles about the triangles' centres) is free for the robot.
    for cx in (1.5, 3.5):
        for a in np.linspace(0, 2 * math.pi, 90):
            assert disk_fits(m, cx + math.cos(a), 2.5 + math.sin(a), 0.15)
    assert disk_fits(m, *m.start_pose[:2], 0.15)


def test_a_map_without_free_space_is_rejected():
    with pytest.raises(ValueError, match="no free cell"):
        GridMap(np.ones((5, 5), dtype=bool), 0.1)
    with pytest.raises(ValueError, match="no free space wide enough"):
        draw_start(GridMap(np.pad(np.zeros((1, 1), bool), 2, constant_values=True), 0.1), 0.15, np.random.default_rng())


def test_a_start_in_an_obstacle_is_rejected():
    m = rooms_map(np.random.default_rng(0))
    with pytest.raises(ValueError, match="inside an obstacle"):
        reachable_region(m, 0.15, (0.05, 0.05))
    with pytest.raises(ValueError, match="outside map"):
        reachable_region(m, 0.15, (-1.0, 0.5))


def test_bad_maps_are_rejected_with_the_parameter_named():
    with pytest.raises(TypeError, match="occupied must be a boolean"):
        GridMap(np.zeros((4, 4)), 0.1)
    with pytest.raises(ValueError, match="resolution_m"):
        GridMap(np.zeros((4, 4), bool), 0.0)
    with pytest.raises(ValueError, match="shape"):
        rooms_map(np.random.default_rng(), shape=(8, 8))


def test_the_region_excludes_a_closet_behind_a_narrow_gap():
    occ = np.zeros((30, 30), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 15] = True
    occ[14:16, 15] = False  # a 0.2 m gap: too narrow for a 0.3 m robot
    m = GridMap(occ, 0.1)
    r = reachable_region(m, 0.15, (0.7, 1.5))
    assert r.free[:, :14].sum() > 0.9 * (~occ[:, :14]).sum() and not r.free[:, 17:].any()
    r_small = reachable_region(m, 0.05, (0.7, 1.5))
    assert r_small.free[:, 17:].any()


def test_padding_keeps_the_start_and_the_origin():
    occ = np.pad(np.zeros((6, 8), bool), 1, constant_values=True)
    occ[3, 2] = True  # a marker obstacle beside the start, to tell rows from columns
    m = GridMap(occ, 0.1, start_pose=(0.45, 0.35, 0.0))
    p = m.padded((20, 30))  # 12 rows above and below in total, 20 columns: top 6, left 10
    assert p.shape == (20, 30) and p.origin_m == m.origin_m
    assert p.start_pose == pytest.approx((0.45 + 1.0, 0.35 + 0.6, 0.0))
    assert p.occupied[3 + 6, 2 + 10] and not p.occupied[3 + 6, 3 + 10]
    np.testing.assert_array_equal(p.occupied[6:14, 10:20], occ)
    with pytest.raises(ValueError, match="at least"):
        m.padded((4, 4))


def test_rooms_doors_stay_inside_their_wall_and_never_narrow():
    m = rooms_map(np.random.default_rng(0), min_room_m=0.8, door_m=2.0)
    assert m.occupied[0].all() and m.occupied[-1].all() and m.occupied[:, 0].all() and m.occupied[:, -1].all()
    for seed in range(40):
        n = rooms_map(np.random.default_rng(seed), door_m=0.5)
        start = draw_start(n, 0.12, np.random.default_rng(seed))
        assert reachable_region(n, 0.12, start[:2]).free.sum() >= 0.97 * (~n.occupied).sum(), seed


def closed_diagonal(gap_cells: int = 0) -> GridMap:
    """A 30 x 30 room cut by an anti-diagonal wall of corner-touching cells (with a gap in the middle)."""
    occ = np.zeros((30, 30), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    for k in range(30):
        if not (15 - gap_cells // 2 <= k < 15 + (gap_cells + 1) // 2):
            occ[k, 29 - k] = True
    return GridMap(occ, 0.1)


def test_the_region_does_not_leak_through_corner_touching_walls():
    r = reachable_region(closed_diagonal(), 0.04, (0.5, 0.5))
    rows, cols = np.nonzero(r.free)
    assert (rows + cols < 29).all() and r.free.sum() > 300


def test_the_region_passes_a_gap_exactly_when_the_robot_does():
    m = closed_diagonal(gap_cells=2)  # a diagonal gap 2 * sqrt(2) cells = 0.28 m wide
    wide = reachable_region(m, 0.15, (0.5, 0.5))
    # Only the cells a body pressed into the gap can touch lie beyond it; hundreds would if it leaked.
    assert (np.add(*np.nonzero(wide.free)) > 30).sum() < 10
    _, hit = move(m, (1.0, 1.0, math.pi / 4), 2.5, 0.0, 0.15)
    assert hit
    narrow = reachable_region(m, 0.1, (0.5, 0.5))
    assert (np.add(*np.nonzero(narrow.free)) > 30).sum() > 300


def test_an_even_gap_as_wide_as_the_robot_is_passable():
    occ = np.zeros((30, 30), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 15] = True
    occ[13:17, 15] = False  # 0.4 m: the gap's centre line is a cell edge, no cell centre fits
    m = GridMap(occ, 0.1)
    start = (0.75, 1.5, 0.0)
    pose, hit = start, False
    for _ in range(6):
        pose, hit = move(m, pose, 0.2, 0.0, 0.19)
        assert not hit
    assert pose[0] > 1.7  # drove through
    r = reachable_region(m, 0.19, start[:2])
    assert r.free[:, 17:].sum() > 100


def test_a_start_whose_cell_centre_is_too_close_to_a_wall_is_fine():
    occ = np.zeros((30, 30), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    m = GridMap(occ, 0.1)
    # The disk fits at x = 0.258 (0.158 m from the wall) but not at its cell centre x = 0.25.
    assert disk_fits(m, 0.258, 1.5, 0.155) and not disk_fits(m, 0.25, 1.55, 0.155)
    r = reachable_region(m, 0.155, (0.258, 1.5))
    assert r.free.sum() > 0.8 * (~occ).sum()


def test_a_small_hall_keeps_half_its_floor_free():
    """The default obstacles would fill a small hall; those that would take more than half are left out."""
    from envs.generators import hall_map

    for seed in range(100):
        m = hall_map(np.random.default_rng(seed), shape=(16, 16))
        floor = (m.shape[0] - 2) * (m.shape[1] - 2)
        assert 2 * (m.occupied.size - np.count_nonzero(m.occupied)) >= floor, seed
