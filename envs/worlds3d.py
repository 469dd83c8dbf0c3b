"""Ground-truth worlds of voxels: a seeded generator of indoor rooms with furniture, and a 2-D map
extruded to a height.

:class:`VoxelWorld` is :class:`envs.GridMap` in 3-D: a bool array ``(layers, rows, cols)`` =
``(z, y, x)``, True where a voxel is solid, with its voxel side and the world position of its
outer corner. :func:`generate_world3d` builds the rooms of :func:`envs.generators.rooms_map`
(a binary space partition, a door in every wall) in 3-D: each room gets its own ceiling height,
each door a lintel, and the rooms hold furniture that a 2-D slice misses: tables and desks (a top
on legs or on a panel at each end, open underneath), and shelves (boards at several heights
between two end panels, open between the boards).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from envs.generators import rooms_plan
from envs.maps import GridMap
from ism import OccupancyGrid3D
from ism._checks import check_finite_scalar
from ism.grid3d import MAX_VOXELS

__all__ = ["VoxelWorld", "extrude", "generate_world3d"]


@dataclass(frozen=True)
class VoxelWorld:
    """A ground-truth world of voxels.

    :param occupied: bool ``(layers, rows, cols)``, True where a voxel is solid; at most
        :data:`ism.grid3d.MAX_VOXELS` voxels, at least one of them free.
    :param resolution_m: side of a voxel in metres, > 0.
    :param origin_m: world ``(x, y, z)`` of the outer corner of voxel ``(0, 0, 0)``.
    :param name: a label for plots and tables.
    """

    occupied: np.ndarray
    resolution_m: float
    origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "world"

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupied)
        if occ.dtype != np.bool_:
            raise TypeError(f"occupied must be a boolean array, got dtype {occ.dtype}")
        if occ.ndim != 3 or min(occ.shape) < 1:
            raise ValueError(f"occupied must be a 3-D array (layers, rows, cols) with a voxel, got shape {occ.shape}")
        if occ.size > MAX_VOXELS:
            raise ValueError(f"occupied must hold at most {MAX_VOXELS:,} voxels, got {occ.size:,}")
        if occ.all():
            raise ValueError(f"world {self.name!r} has no free voxel")
        occ = np.ascontiguousarray(occ).copy()
        occ.setflags(write=False)  # a world is shared by resets; nobody may edit it in place
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "resolution_m", check_finite_scalar(self.resolution_m, "resolution_m", positive=True))
        try:
            ox, oy, oz = (check_finite_scalar(v, "origin_m") for v in self.origin_m)
        except (TypeError, ValueError) as err:
            raise ValueError(f"origin_m must be (x, y, z), three finite numbers, got {self.origin_m!r}") from err
        object.__setattr__(self, "origin_m", (ox, oy, oz))

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(layers, rows, cols)``."""
        layers, rows, cols = self.occupied.shape
        return layers, rows, cols

    @property
    def extent_m(self) -> tuple[float, float, float, float, float, float]:
        """``(x_min, x_max, y_min, y_max, z_min, z_max)`` in metres."""
        layers, rows, cols = self.shape
        ox, oy, oz = self.origin_m
        res = self.resolution_m
        return ox, ox + cols * res, oy, oy + rows * res, oz, oz + layers * res

    def blank_grid(self, prior: float, **grid_options: float) -> OccupancyGrid3D:
        """An :class:`ism.OccupancyGrid3D` with this world's geometry at ``prior`` everywhere."""
        return OccupancyGrid3D(self.shape, self.resolution_m, self.origin_m, prior=prior, **grid_options)

    def slice_at(self, z_m: float) -> GridMap:
        """The 2-D map at height ``z_m``: what a planar sensor at that height would map."""
        layer = int(np.floor((check_finite_scalar(z_m, "z_m") - self.origin_m[2]) / self.resolution_m))
        if not 0 <= layer < self.shape[0]:
            raise ValueError(f"z_m must lie within the world's height {self.extent_m[4:]}, got {z_m}")
        return GridMap(self.occupied[layer].copy(), self.resolution_m, self.origin_m[:2], name=f"{self.name}@{z_m:g}m")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, VoxelWorld):
            return NotImplemented
        return (
            np.array_equal(self.occupied, other.occupied)
            and self.resolution_m == other.resolution_m
            and self.origin_m == other.origin_m
        )

    __hash__ = None  # type: ignore[assignment]


def _layers(height_m: float, resolution_m: float) -> int:
    return max(1, round(height_m / resolution_m))


def extrude(
    grid_map: GridMap, height_m: float, floor: bool = True, ceiling: bool = True, z0_m: float = 0.0
) -> VoxelWorld:
    """``grid_map``'s obstacles as walls of ``height_m``, on a floor and under a ceiling (each one
    voxel thick, inside the height) if asked; the voxels are the map's cells."""
    height = check_finite_scalar(height_m, "height_m", positive=True)
    res = grid_map.resolution_m
    layers = _layers(height, res)
    if layers < 1 + int(floor) + int(ceiling):
        raise ValueError(
            f"height_m must leave a free layer between floor and ceiling, got {height_m} m of {res} m voxels"
        )
    rows, cols = grid_map.shape
    if layers * rows * cols > MAX_VOXELS:
        raise ValueError(f"height_m makes {layers * rows * cols:,} voxels, more than {MAX_VOXELS:,}")
    occ = np.broadcast_to(grid_map.occupied, (layers, rows, cols)).copy()
    if floor:
        occ[0] = True
    if ceiling:
        occ[-1] = True
    ox, oy = grid_map.origin_m
    return VoxelWorld(occ, res, (ox, oy, check_finite_scalar(z0_m, "z0_m")), name=grid_map.name)


def _table(occ: np.ndarray, rng: np.random.Generator, room: np.ndarray, res: float, desk: bool) -> bool:
    """A table (a top on four legs) or a desk (a top on a panel at each end) inside ``room`` (its
    free floor cells); False when none fits."""
    top = _layers(rng.uniform(0.7, 0.8), res)
    side_r, side_c = (_layers(rng.uniform(0.8, 1.6), res) for _ in range(2))
    spot = _spot(rng, room, side_r, side_c)
    if spot is None or top + 1 >= occ.shape[0]:
        return False
    r, c = spot
    occ[top, r : r + side_r, c : c + side_c] = True
    if desk:  # a panel under each end, open between them
        occ[1:top, r : r + side_r, c] = True
        occ[1:top, r : r + side_r, c + side_c - 1] = True
    else:
        for rr, cc in ((r, c), (r, c + side_c - 1), (r + side_r - 1, c), (r + side_r - 1, c + side_c - 1)):
            occ[1:top, rr, cc] = True
    return True


def _shelf(occ: np.ndarray, rng: np.random.Generator, room: np.ndarray, res: float, ceiling: int) -> bool:
    """A shelf: two posts and boards at several heights, open between the boards; False when none fits."""
    length = _layers(rng.uniform(0.8, 1.4), res)
    along_rows = bool(rng.random() < 0.5)
    spot = _spot(rng, room, length if along_rows else 2, 2 if along_rows else length)
    if spot is None:
        return False
    r, c = spot
    rows = slice(r, r + (length if along_rows else 2))
    cols = slice(c, c + (2 if along_rows else length))
    height = min(ceiling - 1, _layers(rng.uniform(1.4, 2.0), res))
    step = max(2, _layers(0.4, res))
    for layer in range(1, height + 1, step):
        occ[layer, rows, cols] = True
    ends = (r, r + length - 1) if along_rows else (c, c + length - 1)
    for end in ends:
        if along_rows:
            occ[1 : height + 1, end, cols] = True
        else:
            occ[1 : height + 1, rows, end] = True
    return True


def _spot(rng: np.random.Generator, room: np.ndarray, side_r: int, side_c: int) -> tuple[int, int] | None:
    """A corner ``(row, col)`` where a ``side_r`` x ``side_c`` piece lies on free floor of ``room``
    with a cell of clearance all round (furniture never blocks a door or a corridor), or None."""
    clear = ndimage.binary_erosion(room, np.ones((3, 3), bool), border_value=0)
    rows, cols = clear.shape
    if side_r > rows or side_c > cols:
        return None
    # Clear cells in every side_r x side_c window, from the summed-area table.
    table = np.zeros((rows + 1, cols + 1), dtype=np.int64)
    table[1:, 1:] = clear.cumsum(axis=0).cumsum(axis=1)
    window = table[side_r:, side_c:] - table[:-side_r, side_c:] - table[side_r:, :-side_c] + table[:-side_r, :-side_c]
    where = np.argwhere(window == side_r * side_c)
    if where.size == 0:
        return None
    r, c = where[rng.integers(len(where))]
    return int(r), int(c)


def generate_world3d(
    rng: np.random.Generator,
    shape: tuple[int, int] = (64, 64),
    resolution_m: float = 0.1,
    heights_m: tuple[float, float] = (2.2, 3.0),
    door_height_m: float = 2.0,
    furniture_per_room: tuple[int, int] = (1, 3),
) -> VoxelWorld:
    """A seeded indoor world: :func:`envs.generators.rooms_map`'s rooms in 3-D (the module's docstring).

    :param rng: the generator the layout, heights and furniture are drawn from.
    :param shape: ``(rows, cols)`` of the floor plan.
    :param resolution_m: side of a voxel.
    :param heights_m: each room's ceiling height is drawn uniformly from this range; the world is
        as tall as the highest room, with a ceiling over each room at its own height.
    :param door_height_m: the top of every door (its lintel above, up to the ceiling).
    :param furniture_per_room: each room holds this many pieces at least and at most (tables,
        desks and shelves, where they fit with a cell of clearance).
    """
    low, high = (check_finite_scalar(h, "heights_m", positive=True) for h in heights_m)
    if not low <= high:
        raise ValueError(f"heights_m must be (low, high) with low <= high, got {heights_m!r}")
    door = check_finite_scalar(door_height_m, "door_height_m", positive=True)
    if not door < low:
        raise ValueError(f"door_height_m must be below the lowest ceiling {low} m, got {door_height_m}")
    least, most = (int(n) for n in furniture_per_room)
    if not 0 <= least <= most:
        raise ValueError(
            f"furniture_per_room must be (least, most) with 0 <= least <= most, got {furniture_per_room!r}"
        )
    plan, doors = rooms_plan(rng, shape, resolution_m)
    res = plan.resolution_m
    layers = _layers(high, res) + 1  # the ceiling's voxel above the highest room
    rows, cols = plan.shape
    occ = np.broadcast_to(plan.occupied, (layers, rows, cols)).copy()
    occ[0] = True  # the floor
    occ[_layers(door, res) :, doors] = True  # the lintels
    rooms, n_rooms = ndimage.label(~plan.occupied & ~doors)
    for label in range(1, n_rooms + 1):
        room = rooms == label
        ceiling = _layers(rng.uniform(low, high), res)
        occ[ceiling:, room] = True  # the room's ceiling, solid to the top of the world
        for _ in range(int(rng.integers(least, most + 1))):
            kind = int(rng.integers(3))
            placed = _shelf(occ, rng, room, res, ceiling) if kind == 2 else _table(occ, rng, room, res, kind == 1)
            if placed:  # the piece's footprint is no longer free floor for the next
                room = room & ~occ[1:ceiling].any(axis=0)
    return VoxelWorld(occ, res, (*plan.origin_m, 0.0), name="rooms3d")
