"""Generators, validation and the reachable region."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.generators import GENERATORS, PAPER_WALLS_M, paper_map, rooms_map
from envs.maps import GridMap, draw_start, reachable_region
from envs.robot import disk_fits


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
    for seed in range(10):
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
    m = GridMap(np.pad(np.zeros((6, 8), bool), 1, constant_values=True), 0.1, start_pose=(0.45, 0.35, 0.0))
    p = m.padded((20, 20))
    assert p.shape == (20, 20) and p.origin_m == m.origin_m
    assert disk_fits(p, *p.start_pose[:2], 0.05) and p.occupied.sum() > m.occupied.sum()
    with pytest.raises(ValueError, match="at least"):
        m.padded((4, 4))
