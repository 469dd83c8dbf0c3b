"""A disk robot that moves on a ground-truth grid without ever overlapping an obstacle cell.

The check is exact for straight moves: the disk swept along a segment is a capsule, and a
capsule meets a square cell exactly when the segment comes closer than the radius to it. An arc
is cut into chords, and each chord's capsule is grown by the arc's sagitta, which keeps the
check conservative. Space beyond the grid counts as an obstacle.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

if TYPE_CHECKING:  # envs.maps uses this module for the region a robot can reach
    from envs.maps import GridMap

__all__ = ["MAX_CHORD_RAD", "Action", "disk_fits", "fits_mask", "move", "reachable_lattice"]


class Action(IntEnum):
    """The discrete actions of the envs (``Discrete(3)``), shared by the env and the planners."""

    FORWARD = 0  #: drive ``step_m`` straight ahead
    LEFT = 1  #: turn left (counter-clockwise) by ``turn_rad``
    RIGHT = 2  #: turn right by ``turn_rad``


#: Largest heading change of one chord of an arc; its sagitta is below 0.04 % of the chord.
MAX_CHORD_RAD = 0.05


@njit(cache=True, error_model="numpy")
def _point_box_dist2(px: float, py: float, x0: float, y0: float, x1: float, y1: float) -> float:
    dx = max(x0 - px, 0.0, px - x1)
    dy = max(y0 - py, 0.0, py - y1)
    return dx * dx + dy * dy


@njit(cache=True, error_model="numpy")
def _point_segment_dist2(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    vx, vy = bx - ax, by - ay
    ll = vx * vx + vy * vy
    t = 0.0 if ll == 0.0 else min(max(((px - ax) * vx + (py - ay) * vy) / ll, 0.0), 1.0)
    dx, dy = ax + t * vx - px, ay + t * vy - py
    return dx * dx + dy * dy


@njit(cache=True, error_model="numpy")
def _segment_meets_box(ax: float, ay: float, bx: float, by: float, x0: float, y0: float, x1: float, y1: float) -> bool:
    # Liang-Barsky clipping of the segment against the closed box.
    t_lo, t_hi = 0.0, 1.0
    for d, a, lo, hi in ((bx - ax, ax, x0, x1), (by - ay, ay, y0, y1)):
        if d == 0.0:
            if a < lo or a > hi:
                return False
        else:
            t0, t1 = (lo - a) / d, (hi - a) / d
            if t0 > t1:
                t0, t1 = t1, t0
            t_lo, t_hi = max(t_lo, t0), min(t_hi, t1)
            if t_lo > t_hi:
                return False
    return True


@njit(cache=True, error_model="numpy")
def segment_box_dist2(ax: float, ay: float, bx: float, by: float, x0: float, y0: float, x1: float, y1: float) -> float:
    """Squared distance between segment ``a b`` and the box ``[x0, x1] x [y0, y1]``."""
    if _segment_meets_box(ax, ay, bx, by, x0, y0, x1, y1):
        return 0.0
    # Two disjoint convex sets in the plane are closest at a vertex of one of them.
    d = min(_point_box_dist2(ax, ay, x0, y0, x1, y1), _point_box_dist2(bx, by, x0, y0, x1, y1))
    d = min(d, _point_segment_dist2(x0, y0, ax, ay, bx, by), _point_segment_dist2(x1, y0, ax, ay, bx, by))
    return min(d, _point_segment_dist2(x0, y1, ax, ay, bx, by), _point_segment_dist2(x1, y1, ax, ay, bx, by))


@njit(cache=True, error_model="numpy")
def capsule_hits(
    occ_flat: np.ndarray, geometry: tuple, ax: float, ay: float, bx: float, by: float, radius: float
) -> bool:
    """True when a disk of ``radius`` swept from ``a`` to ``b`` overlaps an obstacle cell or leaves the grid."""
    rows, cols, ox, oy, res = geometry
    c_lo = math.floor((min(ax, bx) - radius - ox) / res)
    c_hi = math.floor((max(ax, bx) + radius - ox) / res)
    r_lo = math.floor((min(ay, by) - radius - oy) / res)
    r_hi = math.floor((max(ay, by) + radius - oy) / res)
    r2 = radius * radius
    for row in range(r_lo, r_hi + 1):
        for col in range(c_lo, c_hi + 1):
            if 0 <= row < rows and 0 <= col < cols and not occ_flat[row * cols + col]:
                continue
            x0, y0 = ox + col * res, oy + row * res
            if segment_box_dist2(ax, ay, bx, by, x0, y0, x0 + res, y0 + res) < r2:
                return True
    return False


@njit(cache=True, error_model="numpy")
def move_kernel(
    occ_flat: np.ndarray,
    geometry: tuple,
    x: float,
    y: float,
    heading: float,
    distance: float,
    turn: float,
    radius: float,
    max_chord_rad: float,
) -> tuple:
    """Drive an arc of length ``distance`` that turns by ``turn``; return ``(x, y, heading, collided)``.

    A collision anywhere along the arc leaves the pose unchanged.
    """
    n = max(1, math.ceil(abs(turn) / max_chord_rad))
    step, dturn = distance / n, turn / n
    px, py, th = x, y, heading
    for _ in range(n):
        # The chord of the sub-arc: length step * sin(d/2) / (d/2), along the mean heading; this
        # form stays exact for tiny turns, where r * (sin - sin) would cancel.
        half = 0.5 * dturn
        chord = step * (math.sin(half) / half if half != 0.0 else 1.0)
        nx, ny = px + chord * math.cos(th + half), py + chord * math.sin(th + half)
        sagitta = abs(step / dturn) * 2.0 * math.sin(0.5 * half) ** 2 if dturn != 0.0 else 0.0
        if capsule_hits(occ_flat, geometry, px, py, nx, ny, radius + sagitta):
            return x, y, heading, True
        px, py, th = nx, ny, th + dturn
    return px, py, math.atan2(math.sin(th), math.cos(th)), False


@njit(cache=True, error_model="numpy")
def _fits_cells(occ_flat: np.ndarray, geometry: tuple, radius: float, out: np.ndarray) -> None:
    rows, cols, ox, oy, res = geometry
    # capsule_hits at a cell centre reads cells within floor(0.5 + radius / res) of it; one more
    # absorbs its rounding. Where that box is inside the grid and holds no obstacle (a summed-area
    # count says so in O(1)), the disk fits without the exact test.
    k = int(math.floor(0.5 + radius / res)) + 1
    counts = np.zeros((rows + 1, cols + 1), dtype=np.int32)
    for row in range(rows):
        for col in range(cols):
            counts[row + 1, col + 1] = (
                counts[row, col + 1] + counts[row + 1, col] - counts[row, col] + occ_flat[row * cols + col]
            )
    for row in range(rows):
        y = oy + (row + 0.5) * res
        r0, r1 = row - k, row + k + 1
        for col in range(cols):
            i = row * cols + col
            if occ_flat[i]:
                out[i] = False
                continue
            c0, c1 = col - k, col + k + 1
            if r0 >= 0 and c0 >= 0 and r1 <= rows and c1 <= cols:
                if counts[r1, c1] - counts[r0, c1] - counts[r1, c0] + counts[r0, c0] == 0:
                    out[i] = True
                    continue
            x = ox + (col + 0.5) * res
            out[i] = not capsule_hits(occ_flat, geometry, x, y, x, y, radius)


def fits_mask(grid_map: GridMap, radius_m: float) -> np.ndarray:
    """Bool ``(rows, cols)``: True where a disk of ``radius_m`` centred on the cell's centre fits (exact)."""
    out = np.empty(grid_map.occupied.size, dtype=np.bool_)
    _fits_cells(grid_map.occupied.ravel(), geometry_of(grid_map), float(radius_m), out)
    return out.reshape(grid_map.shape)


@njit(cache=True, error_model="numpy")
def _flood(occ_flat: np.ndarray, geometry: tuple, radius: float, sx: float, sy: float, reach: np.ndarray) -> None:
    rows, cols, ox, oy, res = geometry
    h = 0.5 * res
    n_i, n_j = reach.shape
    fit = np.full((n_i, n_j), -1, dtype=np.int8)  # -1 not checked yet, 0 collides, 1 fits
    queue = np.empty(n_i * n_j, dtype=np.int64)
    head = tail = 0
    i0, j0 = math.floor((sy - oy) / h), math.floor((sx - ox) / h)
    for i in range(max(i0, 0), min(i0 + 2, n_i)):
        for j in range(max(j0, 0), min(j0 + 2, n_j)):
            if not capsule_hits(occ_flat, geometry, sx, sy, ox + j * h, oy + i * h, radius):
                reach[i, j] = True
                fit[i, j] = 1
                queue[tail] = i * n_j + j
                tail += 1
    while head < tail:
        i, j = divmod(queue[head], n_j)
        head += 1
        px, py = ox + j * h, oy + i * h
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                a, b = i + di, j + dj
                if (di == 0 and dj == 0) or a < 0 or a >= n_i or b < 0 or b >= n_j or reach[a, b]:
                    continue
                qx, qy = ox + b * h, oy + a * h
                if fit[a, b] < 0:
                    fit[a, b] = 0 if capsule_hits(occ_flat, geometry, qx, qy, qx, qy, radius) else 1
                # The whole straight move must be free: corner-touching walls block a diagonal step.
                if fit[a, b] == 1 and not capsule_hits(occ_flat, geometry, px, py, qx, qy, radius):
                    reach[a, b] = True
                    queue[tail] = a * n_j + b
                    tail += 1


def reachable_lattice(grid_map: GridMap, radius_m: float, x_m: float, y_m: float) -> np.ndarray:
    """Bool ``(2 rows + 1, 2 cols + 1)``: the points of a half-cell lattice the robot's centre can reach.

    Point ``(i, j)`` lies at ``origin + (j, i) * resolution / 2``, so cell centres and cell edges
    are both lattice points and a gap exactly as wide as the robot is found whether it spans an
    even or an odd number of cells. A point is reached when a straight move from a reached point
    (or from the start, for the points of the lattice square around it) is free of collisions.
    """
    rows, cols = grid_map.shape
    reach = np.zeros((2 * rows + 1, 2 * cols + 1), dtype=np.bool_)
    _flood(grid_map.occupied.ravel(), geometry_of(grid_map), float(radius_m), float(x_m), float(y_m), reach)
    return reach


def geometry_of(grid_map: GridMap) -> tuple[int, int, float, float, float]:
    """``(rows, cols, origin_x, origin_y, resolution_m)`` as the kernels take it."""
    rows, cols = grid_map.shape
    return rows, cols, grid_map.origin_m[0], grid_map.origin_m[1], grid_map.resolution_m


def disk_fits(grid_map: GridMap, x_m: float, y_m: float, radius_m: float) -> bool:
    """True when a disk of ``radius_m`` at ``(x_m, y_m)`` overlaps no obstacle cell and stays in the grid."""
    return not capsule_hits(grid_map.occupied.ravel(), geometry_of(grid_map), x_m, y_m, x_m, y_m, radius_m)


def move(
    grid_map: GridMap, pose: tuple[float, float, float], distance_m: float, turn_rad: float, radius_m: float
) -> tuple[tuple[float, float, float], bool]:
    """Drive from ``pose`` along an arc; return the new pose (heading in ``(-pi, pi]``) and whether it collided."""
    x, y, th, hit = move_kernel(
        grid_map.occupied.ravel(), geometry_of(grid_map), *pose, distance_m, turn_rad, radius_m, MAX_CHORD_RAD
    )
    return (x, y, th), bool(hit)
