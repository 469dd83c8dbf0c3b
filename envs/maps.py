"""Ground-truth maps: a boolean obstacle grid, its geometry, an optional start, and what a robot can reach.

Arrays are indexed ``[row, col] = [y, x]`` with row 0 at the lowest ``y`` (the convention of
:class:`ism.OccupancyGrid`); image files are stored the other way up and are flipped on load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from scipy import ndimage

from envs.robot import disk_fits, fits_mask, reachable_lattice
from ism import OccupancyGrid
from ism._checks import check_finite_scalar, check_pose

__all__ = ["MAX_MAP_CELLS", "GridMap", "MapFrame", "ReachableRegion", "check_cells", "reachable_region"]

#: The most cells a map may have (4096 x 4096). An env keeps about 40 bytes per cell (belief,
#: metrics, truth, scratch), 0.7 GB at this size, and a planner's Dijkstra a few times more; a
#: larger map is refused before anything of its size is allocated.
MAX_MAP_CELLS = 1 << 24


def check_cells(shape: tuple[int, int], what: str) -> None:
    """Refuse a map shape of more than :data:`MAX_MAP_CELLS` cells, naming ``what`` it is."""
    rows, cols = (int(v) for v in shape)
    if rows * cols > MAX_MAP_CELLS:
        raise ValueError(
            f"{what} would have {rows} x {cols} = {rows * cols} cells, more than the {MAX_MAP_CELLS} allowed "
            "(envs.maps.MAX_MAP_CELLS); use coarser cells or a smaller map"
        )


@dataclass(frozen=True, eq=False)
class GridMap:
    """A ground-truth map.

    :param occupied: boolean array ``(rows, cols)``, True where a cell is an obstacle.
    :param resolution_m: side of a cell in metres, > 0.
    :param origin_m: world ``(x, y)`` of the outer corner of cell ``(0, 0)``.
    :param start_pose: where to start: ``(x_m, y_m, heading_rad)``, or ``(x_m, y_m)`` to let the
        env draw the heading (a start marker gives only a place), or None to draw both.
    :param name: a label for plots and tables.
    """

    occupied: np.ndarray
    resolution_m: float
    origin_m: tuple[float, float] = (0.0, 0.0)
    start_pose: tuple[float, ...] | None = None
    name: str = "map"
    _free_cells: int = field(init=False, repr=False, default=0)

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupied)
        if occ.dtype != np.bool_:
            raise TypeError(f"occupied must be a boolean array, got dtype {occ.dtype}")
        if occ.ndim != 2 or occ.shape[0] < 1 or occ.shape[1] < 1:
            raise ValueError(f"occupied must be a 2-D array with at least one cell, got shape {occ.shape}")
        check_cells(occ.shape, "occupied")
        occ = np.ascontiguousarray(occ).copy()
        occ.setflags(write=False)  # a map is shared by resets; nobody may edit it in place
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "resolution_m", check_finite_scalar(self.resolution_m, "resolution_m", positive=True))
        try:
            ox, oy = (check_finite_scalar(v, "origin_m") for v in self.origin_m)
        except (TypeError, ValueError) as err:
            raise ValueError(f"origin_m must be a pair (x, y) of finite numbers, got {self.origin_m!r}") from err
        object.__setattr__(self, "origin_m", (ox, oy))
        free = int(occ.size - np.count_nonzero(occ))
        if free == 0:
            raise ValueError(f"map {self.name!r} has no free cell")
        object.__setattr__(self, "_free_cells", free)
        if self.start_pose is not None:
            object.__setattr__(self, "start_pose", check_start(self.start_pose))

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        rows, cols = self.occupied.shape
        return rows, cols

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` in metres."""
        rows, cols = self.shape
        ox, oy = self.origin_m
        return (ox, ox + cols * self.resolution_m, oy, oy + rows * self.resolution_m)

    def blank_grid(self, prior: float, **grid_options) -> OccupancyGrid:
        """An :class:`ism.OccupancyGrid` with this map's geometry at ``prior`` everywhere."""
        return OccupancyGrid(self.shape, self.resolution_m, self.origin_m, prior=prior, **grid_options)

    def padded(self, shape: tuple[int, int]) -> GridMap:
        """This map centred in a larger canvas of obstacles whose corner is this map's origin.

        Maps of one folder padded to one shape share their extent, so one observation space fits all.
        """
        rows, cols = self.shape
        if shape[0] < rows or shape[1] < cols:
            raise ValueError(f"shape must be at least the map's {self.shape}, got {tuple(shape)}")
        top, left = (shape[0] - rows) // 2, (shape[1] - cols) // 2
        canvas = np.ones(shape, dtype=bool)
        canvas[top : top + rows, left : left + cols] = self.occupied
        res = self.resolution_m
        start = self.start_pose
        if start is not None:
            start = (start[0] + left * res, start[1] + top * res, *start[2:])
        return GridMap(canvas, res, self.origin_m, start, self.name)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GridMap):
            return NotImplemented
        return (
            np.array_equal(self.occupied, other.occupied)
            and self.resolution_m == other.resolution_m
            and self.origin_m == other.origin_m
            and self.start_pose == other.start_pose
        )

    __hash__ = None  # type: ignore[assignment]


class MapFrame(NamedTuple):
    """Where an episode's map lies: in the observation's canvas (cells) and in the world (metres).

    The map's cell ``(r, c)`` is the observation's ``(top + r, left + c)``; its cell ``(0, 0)``
    has its outer corner at ``origin_m`` and cells of ``resolution_m``. A map that fills the
    observation has ``top = left = 0`` (every env without ``map_sources``).
    """

    top: int
    left: int
    rows: int
    cols: int
    origin_m: tuple[float, float]
    resolution_m: float

    @property
    def window(self) -> tuple[slice, slice]:
        """The map's cells in the observation: ``obs["map"][0][frame.window]``."""
        return slice(self.top, self.top + self.rows), slice(self.left, self.left + self.cols)


@dataclass(frozen=True, eq=False)
class ReachableRegion:
    """What a disk robot can reach from its start, and the cells that define "explored".

    :param lattice: bool ``(2 rows + 1, 2 cols + 1)``, the half-cell lattice points the robot's
        centre reaches by collision-free straight moves (:func:`envs.robot.reachable_lattice`).
    :param free: bool ``(rows, cols)``, free cells the robot's body can touch from there (cell
        centres within the radius plus one cell of a reached point): coverage counts these.
    :param region: bool, ``free`` plus the obstacle cells that border it: the cells whose
        entropy, Brier score and log-loss the env reports.
    """

    lattice: np.ndarray
    free: np.ndarray
    region: np.ndarray


def reachable_region(grid_map: GridMap, radius_m: float, start_xy: tuple[float, float]) -> ReachableRegion:
    """The region reachable from ``start_xy`` by a disk robot of ``radius_m``.

    :raises ValueError: when the robot does not fit at the start.
    """
    radius_m = check_finite_scalar(radius_m, "radius_m", positive=True)
    x, y = (check_finite_scalar(v, "start_xy") for v in start_xy)
    row, col = cell_of(grid_map, x, y)
    rows, cols = grid_map.shape
    if not (0 <= row < rows and 0 <= col < cols):
        raise ValueError(f"start {start_xy} lies outside map {grid_map.name!r} with extent {grid_map.extent_m}")
    if not disk_fits(grid_map, x, y, radius_m):
        raise ValueError(
            f"start {start_xy} of map {grid_map.name!r} is inside an obstacle or closer than the robot's radius "
            f"{radius_m} m to one"
        )
    res = grid_map.resolution_m
    lattice = reachable_lattice(grid_map, radius_m, x, y)
    # Distance from every lattice point to the nearest reached one; cell centres are the odd points.
    dist = ndimage.distance_transform_edt(~lattice, sampling=0.5 * res)[1::2, 1::2]
    cy, cx = (np.arange(rows) + 0.5) * res + grid_map.origin_m[1], (np.arange(cols) + 0.5) * res + grid_map.origin_m[0]
    near_start = np.hypot(cy[:, None] - y, cx[None, :] - x)
    # The body reaches radius_m beyond its centre; one more cell takes in cells it only grazes.
    free = (np.minimum(dist, near_start) <= radius_m + res) & ~grid_map.occupied
    region = ndimage.binary_dilation(free, structure=np.ones((3, 3), dtype=bool))
    return ReachableRegion(lattice, free, region)


def check_start(start: object) -> tuple[float, ...]:
    """``start`` as ``(x_m, y_m)`` or ``(x_m, y_m, heading_rad)``, all finite."""
    try:
        items: tuple[Any, ...] = tuple(start)  # type: ignore[arg-type]  # checked: TypeError below
    except TypeError:
        items = ()
    if len(items) == 2:
        return tuple(check_finite_scalar(v, "start_pose") for v in items)
    if len(items) == 3:
        return check_pose(items)
    raise ValueError(f"start_pose must be (x_m, y_m) or (x_m, y_m, heading_rad), got {start!r}")


def cell_of(grid_map: GridMap, x_m: float, y_m: float) -> tuple[int, int]:
    """``(row, col)`` of the cell holding ``(x_m, y_m)`` (may lie outside the map)."""
    res = grid_map.resolution_m
    return (math.floor((y_m - grid_map.origin_m[1]) / res), math.floor((x_m - grid_map.origin_m[0]) / res))


def draw_start(grid_map: GridMap, radius_m: float, rng: np.random.Generator) -> tuple[float, float, float]:
    """A seeded start pose: a random cell centre in the largest region the robot fits, random heading.

    :raises ValueError: when the robot fits nowhere in the map.
    """
    fits = fits_mask(grid_map, radius_m)
    labels, n = ndimage.label(fits)  # 4-connected: a diagonal step may clip a corner
    if n == 0:
        raise ValueError(f"map {grid_map.name!r} has no free space wide enough for a robot of radius {radius_m} m")
    sizes = np.bincount(labels.ravel())[1:]
    cells = np.flatnonzero(labels.ravel() == 1 + int(np.argmax(sizes)))
    flat = int(cells[rng.integers(cells.size)])
    row, col = divmod(flat, grid_map.shape[1])
    res = grid_map.resolution_m
    x = grid_map.origin_m[0] + (col + 0.5) * res
    y = grid_map.origin_m[1] + (row + 0.5) * res
    return (x, y, float(rng.uniform(-math.pi, math.pi)))
