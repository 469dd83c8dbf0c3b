"""Exact grid traversal of rays (Amanatides & Woo 1987) and the ground-truth range cast.

A ray starts at a world point and runs at a world angle up to a maximum range. The traversal
lists the cells it crosses with a positive length, in order, with the distances (metres, from
the ray's start) at which it enters and leaves each. A ray that starts outside the grid is
clipped to the grid first; a ray that leaves the grid stops there. (The scan updates can also
run a ray through the grid's continuation, see :func:`traverse`.)

Cells are half-open (``[k, k+1)`` in cell units, see :mod:`ism.grid`). A ray that passes exactly
through a cell corner steps diagonally: the two cells that touch the corner only in a point are
not crossed. Pieces shorter than ``1e-9`` cells, which floating point creates next to corners,
are dropped for the same reason. Direction components within a few ulps of the angle of 0 (the
rounding residue of ``cos(3 pi / 2)``, say) are taken as exactly 0, so that axis rays are exact
however the angle was written.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ism._checks import check_finite_scalar, check_pose, check_vector
from ism.grid import OccupancyGrid, to_grid_units

__all__ = ["RayCells", "traverse_ray", "cast_ranges", "max_cells_per_ray"]

# Pieces shorter than this (in cells) are corner slivers of floating point, not crossings.
_SLIVER = 1e-9
NO_STOP = np.zeros(1, dtype=np.bool_)  # the stop mask of traversals that never stop early


# Direction components below this many ulps of the angle are rounding residues of axis angles
# (cos(3 pi / 2) is -1.8e-16, cos(-pi / 2 + 20 pi) is -4.2e-15); they are set to 0 so that an
# axis ray does not depend on how its angle was written.
_AXIS_SNAP_ULPS = 8.0 * 2.220446049250313e-16


@njit(cache=True, error_model="numpy")
def max_cells_per_ray(rows: int, cols: int, max_range_cells: float, outside: bool) -> int:
    """An upper bound on the cells a ray of ``max_range_cells`` crosses (inside the grid, or
    with ``outside`` also beyond it)."""
    bound = math.sqrt(2.0) * max_range_cells + 3.0  # in float: a huge range must not overflow an int
    if not outside:
        bound = min(bound, rows + cols + 1.0)
    return int(bound)


@njit(cache=True, error_model="numpy")
def ray_buffers(geometry: tuple, max_range_m: float, outside: bool) -> tuple:
    """``(cells, entry, exit)`` scratch for :func:`traverse`, large enough for any ray of ``max_range_m``."""
    rows, cols, _, _, res = geometry
    m = max_cells_per_ray(rows, cols, max_range_m / res, outside)
    return np.empty(m, dtype=np.int64), np.empty(m, dtype=np.float64), np.empty(m, dtype=np.float64)


@njit(cache=True, inline="always")
def _slab(g: float, d: float, size: int, t_lo: float, t_hi: float) -> tuple:
    """``[t_lo, t_hi]`` cut to where ``g + t d`` lies in ``[0, size)``; empty (``t_hi <= t_lo``) if nowhere."""
    if d == 0.0:
        if g < 0.0 or g >= size:
            return 0.0, -1.0
        return t_lo, t_hi
    ta = (0.0 - g) / d
    tb = (size - g) / d
    if ta > tb:
        ta, tb = tb, ta
    return max(t_lo, ta), min(t_hi, tb)


@njit(cache=True, inline="always")
def ray_direction(angle_rad: float) -> tuple:
    """``(cos, sin)`` of the angle, with rounding residues of axis directions set to 0."""
    dx = math.cos(angle_rad)
    dy = math.sin(angle_rad)
    snap = _AXIS_SNAP_ULPS * max(1.0, abs(angle_rad))
    if abs(dx) < snap:
        return 0.0, 1.0 if dy > 0.0 else -1.0
    if abs(dy) < snap:
        return 1.0 if dx > 0.0 else -1.0, 0.0
    return dx, dy


@njit(cache=True, error_model="numpy")
def traverse(
    x_m: float,
    y_m: float,
    angle_rad: float,
    max_range_m: float,
    geometry: tuple,
    stop: np.ndarray,
    use_stop: bool,
    outside: bool,
    cells: np.ndarray,
    entry_m: np.ndarray,
    exit_m: np.ndarray,
) -> int:
    """Fill ``cells`` (flat indices ``row*cols + col``), ``entry_m`` and ``exit_m``; return the count.

    Without ``outside`` the ray is clipped to the grid. With it, the ray runs its whole length
    through the grid's infinite continuation, and cells beyond the grid get index -1.
    With ``use_stop``, the traversal ends after the first cell whose ``stop`` flag (flat array of
    the grid's size) is set. ``geometry`` is :meth:`ism.OccupancyGrid.geometry`. The buffers need
    :func:`max_cells_per_ray` entries.
    """
    rows, cols, origin_x, origin_y, resolution_m = geometry
    dx, dy = ray_direction(angle_rad)
    gx, gy = to_grid_units(x_m, y_m, origin_x, origin_y, resolution_m)
    t_lo = 0.0
    t_hi = max_range_m / resolution_m
    # The part of the ray inside the grid box [0, cols] x [0, rows] (slab method). A ray that
    # never meets the grid has no cell to report, even through the grid's continuation.
    in_lo, in_hi = _slab(gx, dx, cols, t_lo, t_hi)
    in_lo, in_hi = _slab(gy, dy, rows, in_lo, in_hi)
    if not in_hi > in_lo:
        return 0
    if not outside:
        t_lo, t_hi = in_lo, in_hi

    px = gx + t_lo * dx if t_lo > 0.0 else gx
    py = gy + t_lo * dy if t_lo > 0.0 else gy
    col = int(math.floor(px))
    row = int(math.floor(py))
    # A start on a boundary, heading to lower indices, lies in the lower cell.
    if dx < 0.0 and px == col:
        col -= 1
    if dy < 0.0 and py == row:
        row -= 1
    if not outside:
        col = min(max(col, 0), cols - 1)
        row = min(max(row, 0), rows - 1)

    step_x = 1 if dx > 0.0 else -1
    step_y = 1 if dy > 0.0 else -1
    next_x = 1 if dx > 0.0 else 0  # the cell's next boundary: col + 1 heading up, col heading down
    next_y = 1 if dy > 0.0 else 0
    inv_dx = 1.0 / dx if dx != 0.0 else math.inf
    inv_dy = 1.0 / dy if dy != 0.0 else math.inf
    # Boundary crossings are computed from integer boundaries, never accumulated, so they do not drift.
    t_x = (col + next_x - gx) * inv_dx if dx != 0.0 else math.inf
    t_y = (row + next_y - gy) * inv_dy if dy != 0.0 else math.inf
    # Clipped to the grid, the ray leaves it when a step reaches the column or row past the edge it
    # heads to (a clipped start lies inside, and every step moves by one).
    end_col = cols if step_x > 0 else -1
    end_row = rows if step_y > 0 else -1

    n = 0
    t = t_lo
    while True:
        t_next = min(t_x, t_y, t_hi)
        if t_next - t > _SLIVER:
            idx = row * cols + col
            if outside and not (0 <= col < cols and 0 <= row < rows):
                idx = -1
            cells[n] = idx
            entry_m[n] = t * resolution_m
            exit_m[n] = t_next * resolution_m
            n += 1
            if use_stop and idx >= 0 and stop[idx]:
                break
        if t_next >= t_hi:
            break
        if t_x < t_y:
            col += step_x
            t_x = (col + next_x - gx) * inv_dx
        elif t_y < t_x:
            row += step_y
            t_y = (row + next_y - gy) * inv_dy
        else:
            col += step_x
            row += step_y
            t_x = (col + next_x - gx) * inv_dx
            t_y = (row + next_y - gy) * inv_dy
        if not outside and (col == end_col or row == end_row):
            break
        t = t_next
    return n


@njit(cache=True, error_model="numpy")
def cast_scan(
    occupied: np.ndarray,
    geometry: tuple,
    x_m: float,
    y_m: float,
    heading_rad: float,
    angles_rad: np.ndarray,
    max_range_m: float,
    out: np.ndarray,
) -> None:
    """True first-hit range of every ray (entry distance of its first occupied cell), inf if none."""
    cells, entry, exit_ = ray_buffers(geometry, max_range_m, False)
    for r in range(angles_rad.size):
        n = traverse(
            x_m, y_m, heading_rad + angles_rad[r], max_range_m, geometry, occupied, True, False, cells, entry, exit_
        )
        out[r] = math.inf
        if n > 0 and occupied[cells[n - 1]]:
            out[r] = entry[n - 1]


class RayCells:
    """The cells a ray crosses: ``rows``, ``cols``, ``entry_m``, ``exit_m`` (arrays of equal length)."""

    __slots__ = ("rows", "cols", "entry_m", "exit_m")

    def __init__(self, rows: np.ndarray, cols: np.ndarray, entry_m: np.ndarray, exit_m: np.ndarray) -> None:
        self.rows, self.cols, self.entry_m, self.exit_m = rows, cols, entry_m, exit_m

    def __len__(self) -> int:
        return int(self.rows.size)

    def __repr__(self) -> str:
        return f"RayCells(n={len(self)})"


def _check_grid(grid: object) -> OccupancyGrid:
    if not isinstance(grid, OccupancyGrid):
        raise TypeError(f"grid must be an ism.OccupancyGrid, got {type(grid).__name__}")
    return grid


def traverse_ray(grid: OccupancyGrid, x_m: float, y_m: float, angle_rad: float, max_range_m: float) -> RayCells:
    """Cells of ``grid`` crossed by the ray from ``(x_m, y_m)`` at world ``angle_rad`` up to ``max_range_m``."""
    _check_grid(grid)
    x_m = check_finite_scalar(x_m, "x_m")
    y_m = check_finite_scalar(y_m, "y_m")
    angle_rad = check_finite_scalar(angle_rad, "angle_rad")
    max_range_m = check_finite_scalar(max_range_m, "max_range_m", positive=True)
    cols = grid.shape[1]
    cells, entry, exit_ = ray_buffers(grid.geometry(), max_range_m, False)
    n = traverse(x_m, y_m, angle_rad, max_range_m, grid.geometry(), NO_STOP, False, False, cells, entry, exit_)
    flat = cells[:n]
    return RayCells(flat // cols, flat % cols, entry[:n].copy(), exit_[:n].copy())


def cast_ranges(
    occupied: np.ndarray,
    grid: OccupancyGrid,
    pose: tuple[float, float, float],
    angles_rad: np.ndarray,
    max_range_m: float,
) -> np.ndarray:
    """True first-hit range of each ray over a boolean ground-truth map (``np.inf`` where none).

    :param occupied: boolean array of the grid's shape, True where a cell is occupied.
    :param grid: supplies the geometry (shape, resolution, origin).
    :param pose: sensor ``(x_m, y_m, heading_rad)``.
    :param angles_rad: ray angles relative to the heading.
    :param max_range_m: rays end here; a hit at or beyond it is reported as ``np.inf``.
    """
    _check_grid(grid)
    occ = np.asarray(occupied)
    if occ.dtype != np.bool_:
        raise TypeError(f"occupied must be a boolean array, got dtype {occ.dtype}")
    if occ.shape != grid.shape:
        raise ValueError(f"occupied must have the grid's shape {grid.shape}, got {occ.shape}")
    x, y, heading = check_pose(pose)
    angles = check_vector(angles_rad, "angles_rad")
    max_range_m = check_finite_scalar(max_range_m, "max_range_m", positive=True)
    out = np.empty(angles.size, dtype=np.float64)
    cast_scan(np.ascontiguousarray(occ).ravel(), grid.geometry(), x, y, heading, angles, max_range_m, out)
    return out
