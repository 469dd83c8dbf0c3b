"""Seeded map generators: rooms joined by doors and corridors, an open hall with obstacles, a maze,
and the paper's 2-D scenario.

Every generator takes a :class:`numpy.random.Generator` and returns a :class:`envs.maps.GridMap`
whose border is wall, so the grid is the whole world.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from envs.maps import GridMap
from ism._checks import check_finite_scalar, check_positive_int

__all__ = ["GENERATORS", "hall_map", "maze_map", "paper_map", "rooms_map"]


def _check_shape(shape: object, minimum: int) -> tuple[int, int]:
    try:
        rows, cols = (check_positive_int(v, "shape") for v in shape)  # type: ignore[attr-defined]  # checked: TypeError below
    except TypeError as err:
        raise TypeError(f"shape must be a pair (rows, cols) of integers, got {shape!r}") from err
    if rows < minimum or cols < minimum:
        raise ValueError(f"shape must be at least ({minimum}, {minimum}) cells, got {(rows, cols)}")
    return rows, cols


def _walled(rows: int, cols: int) -> np.ndarray:
    occ = np.zeros((rows, cols), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return occ


def _cells(length_m: float, resolution_m: float, name: str) -> int:
    return max(1, round(check_finite_scalar(length_m, name, positive=True) / resolution_m))


def rooms_map(
    rng: np.random.Generator,
    shape: tuple[int, int] = (64, 64),
    resolution_m: float = 0.1,
    min_room_m: float = 1.6,
    door_m: float = 0.8,
    corridor_m: float = 0.9,
    corridor_prob: float = 0.3,
    extra_door_prob: float = 0.3,
) -> GridMap:
    """Rooms from a binary space partition, each wall with a door; some splits are corridors
    (:func:`rooms_plan`'s map)."""
    return rooms_plan(rng, shape, resolution_m, min_room_m, door_m, corridor_m, corridor_prob, extra_door_prob)[0]


def rooms_plan(
    rng: np.random.Generator,
    shape: tuple[int, int] = (64, 64),
    resolution_m: float = 0.1,
    min_room_m: float = 1.6,
    door_m: float = 0.8,
    corridor_m: float = 0.9,
    corridor_prob: float = 0.3,
    extra_door_prob: float = 0.3,
) -> tuple[GridMap, np.ndarray]:
    """Rooms from a binary space partition, each wall with a door; some splits are corridors; the
    map and its doors, bool ``(rows, cols)``, True on the cells of every door opening.

    Every split draws a one-cell wall with a door ``door_m`` wide (the whole wall if it is
    shorter), so all rooms are connected; a later wall never ends inside an earlier door, so no
    door is narrowed. With probability ``corridor_prob`` a split is a corridor ``corridor_m`` wide
    between two walls, each with a door. With probability ``extra_door_prob`` a wall gets a second
    door, which makes loops.

    :param shape: ``(rows, cols)`` in cells, at least 16 each.
    :param resolution_m: cell side in metres.
    :param min_room_m: no room is split below twice this side.
    :param door_m: door width (the robot's diameter plus a margin).
    """
    rows, cols = _check_shape(shape, 16)
    res = check_finite_scalar(resolution_m, "resolution_m", positive=True)
    min_room = _cells(min_room_m, res, "min_room_m")
    door = _cells(door_m, res, "door_m")
    corridor = _cells(corridor_m, res, "corridor_m")
    occ = _walled(rows, cols)
    # Door openings as (horizontal wall?, wall index, first cell, end cell).
    doors: list[tuple[bool, int, int, int]] = []

    def wall(horizontal: bool, at: int, lo: int, hi: int) -> None:
        if horizontal:
            occ[at, lo:hi] = True
        else:
            occ[lo:hi, at] = True
        width = min(door, hi - lo)
        for _ in range(2 if rng.random() < extra_door_prob else 1):
            start = int(rng.integers(lo, hi - width + 1))
            doors.append((horizontal, at, start, start + width))
            if horizontal:
                occ[at, start : start + width] = False
            else:
                occ[start : start + width, at] = False

    def cuts_a_door(horizontal: bool, at: int, lo: int, hi: int) -> bool:
        # A new wall at `at` ends against the perpendicular walls at lo - 1 and hi.
        return any(h != horizontal and w in (lo - 1, hi) and d0 <= at < d1 for h, w, d0, d1 in doors)

    # Each box is (r0, r1, c0, c1), the free interior between walls, half-open.
    boxes = [(1, rows - 1, 1, cols - 1)]
    while boxes:
        r0, r1, c0, c1 = boxes.pop()
        h, w = r1 - r0, c1 - c0
        horizontal = h > w if h != w else bool(rng.random() < 0.5)
        span = h if horizontal else w
        use_corridor = rng.random() < corridor_prob and span >= 2 * min_room + corridor + 2
        gap = corridor + 1 if use_corridor else 0
        if span < 2 * min_room + 1 + gap:
            continue
        first = r0 if horizontal else c0
        lo, hi = (c0, c1) if horizontal else (r0, r1)
        options = [
            first + k
            for k in range(min_room, span - min_room - gap)
            if not cuts_a_door(horizontal, first + k, lo, hi)
            and not (gap and cuts_a_door(horizontal, first + k + gap, lo, hi))
        ]
        if not options:
            continue  # every place would narrow a door: the box stays one room
        at = options[int(rng.integers(len(options)))]
        wall(horizontal, at, lo, hi)
        if use_corridor:
            wall(horizontal, at + gap, lo, hi)
        far = at + gap + 1
        boxes += [(r0, at, c0, c1), (far, r1, c0, c1)] if horizontal else [(r0, r1, c0, at), (r0, r1, far, c1)]
    door_cells = np.zeros_like(occ)
    for horizontal, at, d0, d1 in doors:
        if horizontal:
            door_cells[at, d0:d1] = True
        else:
            door_cells[d0:d1, at] = True
    return GridMap(occ, res, name="rooms"), door_cells & ~occ


def hall_map(
    rng: np.random.Generator,
    shape: tuple[int, int] = (64, 64),
    resolution_m: float = 0.1,
    n_obstacles: int = 12,
    size_m: tuple[float, float] = (0.3, 1.2),
) -> GridMap:
    """An open hall with ``n_obstacles`` random obstacles: boxes (each side drawn from ``size_m``) or
    discs (diameter drawn from ``size_m``), half of each on average.

    An obstacle that would leave less than half of the hall's floor free is left out (its draws
    still made, so the stream does not depend on it): on a small hall the default obstacles would
    otherwise fill it. At the default shape no draw comes near that limit."""
    rows, cols = _check_shape(shape, 8)
    res = check_finite_scalar(resolution_m, "resolution_m", positive=True)
    n = int(n_obstacles)
    if n < 0 or n != n_obstacles:
        raise ValueError(f"n_obstacles must be an integer >= 0, got {n_obstacles!r}")
    lo_m, hi_m = (check_finite_scalar(v, "size_m", positive=True) for v in size_m)
    if lo_m > hi_m:
        raise ValueError(f"size_m must be (smallest, largest), got {size_m!r}")
    occ = _walled(rows, cols)
    floor = int(occ.size - np.count_nonzero(occ))
    yy, xx = np.mgrid[0:rows, 0:cols] + 0.5
    for _ in range(n):
        height, width = rng.uniform(lo_m, hi_m, 2) / res
        cy, cx = rng.uniform(1, rows - 1), rng.uniform(1, cols - 1)
        if rng.random() < 0.5:
            shape_mask = (np.abs(yy - cy) <= height / 2) & (np.abs(xx - cx) <= width / 2)
        else:
            shape_mask = (yy - cy) ** 2 + (xx - cx) ** 2 <= (height / 2) ** 2
        placed = occ | shape_mask
        if 2 * (placed.size - np.count_nonzero(placed)) >= floor:
            occ = placed
    return GridMap(occ, res, name="hall")


def maze_map(
    rng: np.random.Generator, shape: tuple[int, int] = (64, 64), resolution_m: float = 0.1, corridor_m: float = 0.7
) -> GridMap:
    """A perfect maze (depth-first backtracker) of corridors ``corridor_m`` wide and one-cell walls."""
    rows, cols = _check_shape(shape, 8)
    res = check_finite_scalar(resolution_m, "resolution_m", positive=True)
    pitch = _cells(corridor_m, res, "corridor_m") + 1
    n_r, n_c = (rows - 1) // pitch, (cols - 1) // pitch
    if n_r < 1 or n_c < 1:
        raise ValueError(f"shape {shape} is too small for corridors of {corridor_m} m at {res} m per cell")
    occ = np.ones((rows, cols), dtype=bool)
    visited = np.zeros((n_r, n_c), dtype=bool)

    def carve(i: int, j: int) -> None:
        occ[1 + i * pitch : (i + 1) * pitch, 1 + j * pitch : (j + 1) * pitch] = False

    stack = [(int(rng.integers(n_r)), int(rng.integers(n_c)))]
    visited[stack[0]] = True
    carve(*stack[0])
    while stack:
        i, j = stack[-1]
        nbrs = [(i + di, j + dj) for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))]
        nbrs = [(a, b) for a, b in nbrs if 0 <= a < n_r and 0 <= b < n_c and not visited[a, b]]
        if not nbrs:
            stack.pop()
            continue
        a, b = nbrs[int(rng.integers(len(nbrs)))]
        visited[a, b] = True
        carve(a, b)
        # Open the wall between the two corridor cells.
        r_lo, r_hi = 1 + min(i, a) * pitch, (max(i, a) + 1) * pitch
        c_lo, c_hi = 1 + min(j, b) * pitch, (max(j, b) + 1) * pitch
        occ[r_lo:r_hi, c_lo:c_hi] = False
        stack.append((a, b))
    return GridMap(occ, res, name="maze")


#: The paper scenario's wall edges as ((x0, y0), (x1, y1)) in metres for a 5 m x 5 m room: the
#: four sides of the room and two triangles, one inside each loop of the figure-eight.
PAPER_WALLS_M = (
    ((0.0, 0.0), (5.0, 0.0)),
    ((5.0, 0.0), (5.0, 5.0)),
    ((5.0, 5.0), (0.0, 5.0)),
    ((0.0, 5.0), (0.0, 0.0)),
    ((1.1, 2.2), (1.9, 2.2)),
    ((1.9, 2.2), (1.5, 2.9)),
    ((1.5, 2.9), (1.1, 2.2)),
    ((3.1, 2.8), (3.9, 2.8)),
    ((3.9, 2.8), (3.5, 2.1)),
    ((3.5, 2.1), (3.1, 2.8)),
)


def paper_map(rng: np.random.Generator | None = None, resolution_m: float = 0.05, cells: int = 100) -> GridMap:
    """The paper's 2-D scenario: 100 x 100 cells with ten wall edges (ism.md section 8).

    The paper's cells are 1 cm, which makes the room 1 m across, less than a Kinect's 0.5 m
    minimum range on two sides. We keep the cells and the ten edges and scale the room to
    ``cells * resolution_m`` (default 100 cells of 5 cm: 5 m x 5 m). The edges are
    :data:`PAPER_WALLS_M`, given for a 5 m room and scaled with it; a cell is a wall when its
    centre lies within half a cell's diagonal of an edge, so walls have no diagonal gaps. The
    figure-eight of the paper loops around the two triangles, centred at 30 % and 70 % of the
    width, mid-height. The start is the centre of the room facing 45 deg. ``rng`` is accepted for
    a uniform generator signature and not used.
    """
    res = check_finite_scalar(resolution_m, "resolution_m", positive=True)
    n = check_positive_int(cells, "cells")
    if n < 20:
        raise ValueError(f"cells must be >= 20, got {n}")
    scale = n * res / 5.0
    yy, xx = (np.mgrid[0:n, 0:n] + 0.5) * res
    occ = np.zeros((n, n), dtype=bool)
    for (x0, y0), (x1, y1) in PAPER_WALLS_M:
        ax, ay, bx, by = x0 * scale, y0 * scale, x1 * scale, y1 * scale
        vx, vy = bx - ax, by - ay
        t = np.clip(((xx - ax) * vx + (yy - ay) * vy) / (vx * vx + vy * vy), 0.0, 1.0)
        occ |= np.hypot(ax + t * vx - xx, ay + t * vy - yy) <= 0.5 * res * math.sqrt(2.0)
    return GridMap(occ, res, start_pose=(2.5 * scale, 2.5 * scale, math.pi / 4), name="paper")


#: Generator name -> function(rng, **kwargs) -> GridMap, for ``ActiveMappingEnv(map_source=...)``.
GENERATORS: dict[str, Callable[..., GridMap]] = {
    "rooms": rooms_map,
    "hall": hall_map,
    "maze": maze_map,
    "paper": paper_map,
}
