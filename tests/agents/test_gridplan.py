"""The grid planner: Dijkstra against a heapq oracle, paths that keep off obstacles and corners."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.navigation.gridplan import PlanOptions, dijkstra, dijkstra_reference, extract_path, passable_cells


@pytest.mark.parametrize("seed", range(6))
def test_dijkstra_equals_the_reference(seed):
    rng = np.random.default_rng(seed)
    mask = rng.random((23, 31)) > 0.3
    start = (int(rng.integers(23)), int(rng.integers(31)))
    dist, parent = dijkstra(mask, start)
    np.testing.assert_allclose(dist, dijkstra_reference(mask, start), rtol=1e-12)
    assert dist[start] == 0.0 and parent[start] == -1
    # Every reached cell's parent is a neighbour one step closer.
    for cell in np.argwhere(np.isfinite(dist) & (parent >= 0)):
        pr, pc = divmod(int(parent[tuple(cell)]), mask.shape[1])
        step = math.hypot(cell[0] - pr, cell[1] - pc)
        assert dist[tuple(cell)] == pytest.approx(dist[pr, pc] + step)


def test_paths_avoid_obstacles_and_never_cut_corners():
    mask = np.ones((12, 12), dtype=bool)
    mask[2:10, 6] = False  # a wall with gaps at both ends
    mask[5, 3] = mask[6, 4] = False  # two cells touching at a corner
    dist, parent = dijkstra(mask, (6, 2))
    path = extract_path(parent, dist, (6, 10))
    with pytest.raises(ValueError, match="not reachable"):
        extract_path(parent, dist, (6, 6))  # a wall cell
    assert tuple(path[0]) == (6, 2) and tuple(path[-1]) == (6, 10)
    assert all(mask[r, c] for r, c in path)
    for (r0, c0), (r1, c1) in zip(path[:-1], path[1:]):
        assert max(abs(r1 - r0), abs(c1 - c0)) == 1
        if r1 != r0 and c1 != c0:
            assert mask[r0, c1] and mask[r1, c0]
    length = sum(math.hypot(r1 - r0, c1 - c0) for (r0, c0), (r1, c1) in zip(path[:-1], path[1:]))
    assert length == pytest.approx(dist[6, 10])


def test_an_unreachable_cell_stays_at_infinity_and_the_start_is_a_source_even_when_blocked():
    mask = np.ones((5, 5), dtype=bool)
    mask[:, 2] = False
    mask[0, 0] = False
    dist, _ = dijkstra(mask, (0, 0))
    assert np.isfinite(dist[1, 0]) and np.isinf(dist[:, 3:]).all()


def test_passable_cells_keep_the_robot_off_believed_obstacles():
    occupied = np.zeros((20, 20), dtype=bool)
    occupied[:, 10] = True
    free = ~occupied
    passable = passable_cells(occupied, free, 0.1, (0.0, 0.0), 0.15)
    # Cell centres within 0.15 m of the wall (its faces at x = 1.0 and 1.1) are not passable.
    assert not passable[:, 9:12].any()  # 8 and 12 touch the wall at exactly 0.15 m, up to rounding
    assert passable[2:-2, 7].all() and passable[2:-2, 13].all()
    assert not passable[0].any()  # beyond the grid counts as an obstacle
    unknown_free = free.copy()
    unknown_free[5, 5] = False
    assert not passable_cells(occupied, unknown_free, 0.1, (0.0, 0.0), 0.15)[5, 5]


def test_bad_planner_input():
    with pytest.raises(TypeError, match="passable must be a 2-D boolean array"):
        dijkstra(np.ones((3, 3)), (0, 0))
    with pytest.raises(ValueError, match="start must be a cell"):
        dijkstra(np.ones((3, 3), dtype=bool), (3, 0))
    with pytest.raises(ValueError, match="free_threshold must be below occupied_threshold"):
        PlanOptions(free_threshold=0.6, occupied_threshold=0.5)
    with pytest.raises(ValueError, match="stall_steps must be a positive integer"):
        PlanOptions(stall_steps=0)


def test_a_robot_tight_in_a_corner_can_step_out_diagonally():
    mask = np.zeros((6, 6), dtype=bool)
    mask[2:, 2:] = True  # the start (1, 1) and its orthogonal neighbours are too close to the walls
    dist, _ = dijkstra(mask, (1, 1))
    assert dist[2, 2] == pytest.approx(math.sqrt(2.0)) and np.isfinite(dist[5, 5])
    np.testing.assert_allclose(dist, dijkstra_reference(mask, (1, 1)))
