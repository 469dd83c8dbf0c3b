"""Exact voxel traversal of rays (Amanatides & Woo 1987 in 3-D) and the ground-truth range cast.

:mod:`ism.raycast`'s traversal with a third axis, under the same rules: voxels are half-open; a
ray through an edge or a corner steps every axis it crosses there at once, so the voxels that
touch it only along that edge or in that point are not crossed; pieces shorter than ``1e-9``
voxels are dropped; a ray that starts outside the grid is clipped to it first, and one that
leaves it stops there (the scan updates can also run a ray on through the grid's continuation).

A ray is given by its start and a unit direction ``(dx, dy, dz)`` in world coordinates (a
depth camera's pixel rays, :meth:`ism.camera.DepthCamera.directions`). Components within a few
ulps of 0 (rounding residues of a rotation) are taken as exactly 0. A ray with ``dz = 0`` in a
grid of one layer crosses the cells the 2-D traversal finds for ``(dx, dy)``, at the same
distances, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ism._checks import check_finite_scalar
from ism.grid3d import OccupancyGrid3D, check_voxel_grid
from ism.raycast import _SLIVER, _slab

__all__ = ["VoxelCells", "cast_ranges3d", "check_directions", "traverse_ray3d"]

# Components below this are rounding residues of an axis direction (8 ulps of 1).
_SNAP = 8.0 * 2.220446049250313e-16
#: How far from 1 the norm of a direction may be.
UNIT_TOLERANCE = 1e-9
NO_STOP = np.zeros(1, dtype=np.bool_)


@njit(cache=True, error_model="numpy")
def max_voxels_per_ray(layers: int, rows: int, cols: int, max_range_voxels: float, outside: bool) -> int:
    """An upper bound on the voxels a ray of ``max_range_voxels`` crosses (inside the grid, or
    with ``outside`` also beyond it): at most one per boundary it crosses on each axis, plus one."""
    bound = math.sqrt(3.0) * max_range_voxels + 4.0  # in float: a huge range must not overflow an int
    if not outside:
        bound = min(bound, layers + rows + cols + 1.0)
    return int(bound)


@njit(cache=True, error_model="numpy")
def voxel_buffers(geometry: tuple, max_range_m: float, outside: bool) -> tuple:
    """``(cells, entry, exit)`` scratch for :func:`traverse3d`, large enough for any ray of ``max_range_m``."""
    layers, rows, cols, _, _, _, res = geometry
    m = max_voxels_per_ray(layers, rows, cols, max_range_m / res, outside)
    return np.empty(m, dtype=np.int64), np.empty(m, dtype=np.float64), np.empty(m, dtype=np.float64)


@njit(cache=True, inline="always")
def _snap(d: float) -> float:
    return 0.0 if abs(d) < _SNAP else d


@njit(cache=True, inline="always")
def _first_index(p: float, d: float, size: int, outside: bool) -> int:
    """The voxel index along one axis of a start ``p`` (grid units): a start on a boundary,
    heading to lower indices, lies in the lower voxel."""
    i = int(math.floor(p))
    if d < 0.0 and p == i:
        i -= 1
    if not outside:
        i = min(max(i, 0), size - 1)
    return i


@njit(cache=True, error_model="numpy")
def traverse3d(
    x_m: float,
    y_m: float,
    z_m: float,
    dx: float,
    dy: float,
    dz: float,
    max_range_m: float,
    geometry: tuple,
    stop: np.ndarray,
    use_stop: bool,
    outside: bool,
    cells: np.ndarray,
    entry_m: np.ndarray,
    exit_m: np.ndarray,
) -> int:
    """Fill ``cells`` (flat indices ``(layer*rows + row)*cols + col``), ``entry_m`` and ``exit_m``
    for the ray from ``(x_m, y_m, z_m)`` along the unit vector ``(dx, dy, dz)``; return the count.

    ``outside``, ``stop`` and ``use_stop`` are :func:`ism.raycast.traverse`'s (voxels beyond the
    grid get index -1); ``geometry`` is :meth:`ism.OccupancyGrid3D.geometry`; the buffers need
    :func:`max_voxels_per_ray` entries.
    """
    layers, rows, cols, origin_x, origin_y, origin_z, res = geometry
    dx, dy, dz = _snap(dx), _snap(dy), _snap(dz)
    gx = (x_m - origin_x) / res
    gy = (y_m - origin_y) / res
    gz = (z_m - origin_z) / res
    t_lo = 0.0
    t_hi = max_range_m / res
    in_lo, in_hi = _slab(gx, dx, cols, t_lo, t_hi)
    in_lo, in_hi = _slab(gy, dy, rows, in_lo, in_hi)
    in_lo, in_hi = _slab(gz, dz, layers, in_lo, in_hi)
    if not in_hi > in_lo:
        return 0
    if not outside:
        t_lo, t_hi = in_lo, in_hi

    px = gx + t_lo * dx if t_lo > 0.0 else gx
    py = gy + t_lo * dy if t_lo > 0.0 else gy
    pz = gz + t_lo * dz if t_lo > 0.0 else gz
    col = _first_index(px, dx, cols, outside)
    row = _first_index(py, dy, rows, outside)
    layer = _first_index(pz, dz, layers, outside)

    step_x = 1 if dx > 0.0 else -1
    step_y = 1 if dy > 0.0 else -1
    step_z = 1 if dz > 0.0 else -1
    next_x = 1 if dx > 0.0 else 0
    next_y = 1 if dy > 0.0 else 0
    next_z = 1 if dz > 0.0 else 0
    inv_dx = 1.0 / dx if dx != 0.0 else math.inf
    inv_dy = 1.0 / dy if dy != 0.0 else math.inf
    inv_dz = 1.0 / dz if dz != 0.0 else math.inf
    # Crossings from integer boundaries, never accumulated, as in 2-D.
    t_x = (col + next_x - gx) * inv_dx if dx != 0.0 else math.inf
    t_y = (row + next_y - gy) * inv_dy if dy != 0.0 else math.inf
    t_z = (layer + next_z - gz) * inv_dz if dz != 0.0 else math.inf
    end_col = cols if step_x > 0 else -1
    end_row = rows if step_y > 0 else -1
    end_layer = layers if step_z > 0 else -1

    n = 0
    t = t_lo
    while True:
        t_cross = min(t_x, t_y, t_z)
        t_next = min(t_cross, t_hi)
        if t_next - t > _SLIVER:
            idx = (layer * rows + row) * cols + col
            if outside and not (0 <= col < cols and 0 <= row < rows and 0 <= layer < layers):
                idx = -1
            cells[n] = idx
            entry_m[n] = t * res
            exit_m[n] = t_next * res
            n += 1
            if use_stop and idx >= 0 and stop[idx]:
                break
        if t_next >= t_hi:
            break
        # Every axis crossed at this distance steps (an edge or a corner: diagonally).
        if t_x == t_cross:
            col += step_x
            t_x = (col + next_x - gx) * inv_dx
        if t_y == t_cross:
            row += step_y
            t_y = (row + next_y - gy) * inv_dy
        if t_z == t_cross:
            layer += step_z
            t_z = (layer + next_z - gz) * inv_dz
        if not outside and (col == end_col or row == end_row or layer == end_layer):
            break
        t = t_next
    return n


@njit(cache=True, error_model="numpy")
def cast_scan3d(
    occupied: np.ndarray,
    geometry: tuple,
    x_m: float,
    y_m: float,
    z_m: float,
    directions: np.ndarray,
    max_range_m: float,
    out: np.ndarray,
) -> None:
    """True first-hit range of every ray (entry distance of its first occupied voxel), inf if none."""
    cells, entry, exit_ = voxel_buffers(geometry, max_range_m, False)
    for r in range(directions.shape[0]):
        n = traverse3d(
            x_m, y_m, z_m, directions[r, 0], directions[r, 1], directions[r, 2], max_range_m, geometry,
            occupied, True, False, cells, entry, exit_,
        )  # fmt: skip
        out[r] = math.inf
        if n > 0 and occupied[cells[n - 1]]:
            out[r] = entry[n - 1]


class VoxelCells:
    """The voxels a ray crosses: ``layers``, ``rows``, ``cols``, ``entry_m``, ``exit_m`` (arrays of equal length)."""

    __slots__ = ("layers", "rows", "cols", "entry_m", "exit_m")

    def __init__(
        self, layers: np.ndarray, rows: np.ndarray, cols: np.ndarray, entry_m: np.ndarray, exit_m: np.ndarray
    ) -> None:
        self.layers, self.rows, self.cols, self.entry_m, self.exit_m = layers, rows, cols, entry_m, exit_m

    def __len__(self) -> int:
        return int(self.rows.size)

    def __repr__(self) -> str:
        return f"VoxelCells(n={len(self)})"


def check_point(point: object, name: str) -> tuple[float, float, float]:
    """``point`` as three finite floats ``(x, y, z)``, or a ValueError naming ``name``."""
    try:
        x, y, z = (check_finite_scalar(v, name) for v in point)  # type: ignore[attr-defined]
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be (x, y, z), three finite numbers in metres, got {point!r}") from err
    return x, y, z


@njit(cache=True)
def first_not_unit(d: np.ndarray, tolerance: float) -> tuple:
    """The first row of ``d`` ``(n, 3)`` that is not finite (kind 1) or not of norm 1 within
    ``tolerance`` (kind 2), as ``(row, kind, norm)``; ``(-1, 0, 1.0)`` when every row is a unit
    vector. One pass, nothing allocated: it runs before every scan."""
    for r in range(d.shape[0]):
        x, y, z = d[r, 0], d[r, 1], d[r, 2]
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            return r, 1, math.nan
        norm = math.sqrt(x * x + y * y + z * z)
        if abs(norm - 1.0) > tolerance:
            return r, 2, norm
    return -1, 0, 1.0


def check_directions(directions: object, name: str = "directions") -> np.ndarray:
    """``directions`` as a C-contiguous float64 ``(n, 3)`` array of unit vectors, or a ValueError
    naming ``name`` (a norm off 1 by more than :data:`UNIT_TOLERANCE` is refused, not rescaled,
    so that a ray's distances are the caller's)."""
    try:
        d = np.ascontiguousarray(directions, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be an (n, 3) array of unit vectors, got {type(directions).__name__}") from err
    if d.ndim == 1 and d.size == 3:
        d = d.reshape(1, 3)
    if d.ndim != 2 or d.shape[1] != 3:
        raise ValueError(f"{name} must be an (n, 3) array of unit vectors, got shape {d.shape}")
    row, kind, norm = first_not_unit(d, UNIT_TOLERANCE)
    if kind == 1:
        raise ValueError(f"{name} must be finite, found {d[row]} at row {row}")
    if kind == 2:
        raise ValueError(f"{name} must be unit vectors (norm 1 within {UNIT_TOLERANCE}), row {row} has norm {norm}")
    return d


def traverse_ray3d(grid: OccupancyGrid3D, start_m: object, direction: object, max_range_m: float) -> VoxelCells:
    """Voxels of ``grid`` crossed by the ray from ``start_m`` along the unit vector ``direction``,
    up to ``max_range_m``."""
    check_voxel_grid(grid)
    x, y, z = check_point(start_m, "start_m")
    d = check_directions(direction, "direction")
    if d.shape[0] != 1:
        raise ValueError(f"direction must be one unit vector (dx, dy, dz), got {d.shape[0]}")
    max_range_m = check_finite_scalar(max_range_m, "max_range_m", positive=True)
    geometry = grid.geometry()
    cells, entry, exit_ = voxel_buffers(geometry, max_range_m, False)
    n = traverse3d(
        x, y, z, d[0, 0], d[0, 1], d[0, 2], max_range_m, geometry, NO_STOP, False, False, cells, entry, exit_
    )
    flat = cells[:n]
    _, rows, cols = grid.shape
    return VoxelCells(flat // (rows * cols), (flat // cols) % rows, flat % cols, entry[:n].copy(), exit_[:n].copy())


def cast_ranges3d(
    occupied: np.ndarray, grid: OccupancyGrid3D, start_m: object, directions: object, max_range_m: float
) -> np.ndarray:
    """The true first-hit range of every ray through the voxel truth ``occupied`` (bool, the
    grid's shape): the entry distance of its first occupied voxel, ``inf`` where none lies within
    ``max_range_m`` (outside the grid counts as free)."""
    check_voxel_grid(grid)
    truth = np.asarray(occupied)
    if truth.dtype != np.bool_ or truth.shape != grid.shape:
        raise ValueError(
            f"occupied must be a bool array of the grid's shape {grid.shape}, got {truth.dtype} {truth.shape}"
        )
    x, y, z = check_point(start_m, "start_m")
    d = check_directions(directions)
    max_range_m = check_finite_scalar(max_range_m, "max_range_m", positive=True)
    out = np.empty(d.shape[0], dtype=np.float64)
    cast_scan3d(np.ascontiguousarray(truth).reshape(-1), grid.geometry(), x, y, z, d, max_range_m, out)
    return out
