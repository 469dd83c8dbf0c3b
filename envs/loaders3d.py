"""Voxel worlds from files: a voxel array (``.npy``, ``.npz``), any 2-D map extruded to a height, or
a triangle mesh (``.obj``, ``.stl``, ``.ply``) voxelised with ``trimesh``.

:func:`load_world` takes any of them by suffix. Every loader checks what it reads before it
builds anything and returns a whole :class:`envs.worlds3d.VoxelWorld` or raises: nothing is
half-loaded. A file that would make more than :data:`MAX_WORLD_VOXELS` voxels is refused before
they are made.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from envs.loaders import IMAGE_SUFFIXES, ROS_SUFFIXES
from envs.mapfiles import load_map
from envs.worlds3d import VoxelWorld, extrude
from ism._checks import check_finite_scalar

__all__ = [
    "MAX_MESH_BYTES",
    "MAX_WORLD_VOXELS",
    "MESH_SUFFIXES",
    "VOXEL_SUFFIXES",
    "load_mesh",
    "load_voxels",
    "load_world",
]

#: The most voxels a loaded world may have (2^27, 128 MiB of bools): a 51 m cube of 10 cm voxels.
MAX_WORLD_VOXELS = 1 << 27
#: The largest mesh file read (256 MiB).
MAX_MESH_BYTES = 1 << 28
VOXEL_SUFFIXES = (".npy", ".npz")
MESH_SUFFIXES = (".obj", ".stl", ".ply")


def _file(path: str | os.PathLike, what: str) -> Path:
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{what} {str(p)!r} does not exist or is not a file")
    return p


def _checked_voxels(shape: tuple[int, ...], where: str) -> None:
    if len(shape) != 3 or min(shape) < 1:
        raise ValueError(f"{where} must be a 3-D array (layers, rows, cols) with a voxel, got shape {shape}")
    count = int(np.prod(shape, dtype=np.int64))
    if count > MAX_WORLD_VOXELS:
        raise ValueError(
            f"{where} has {count:,} voxels, more than the {MAX_WORLD_VOXELS:,} allowed "
            "(envs.loaders3d.MAX_WORLD_VOXELS)"
        )


def _as_occupied(array: np.ndarray, where: str) -> np.ndarray:
    """A voxel array as bools: bools as they are, integers of 0 and 1 only."""
    if array.dtype == np.bool_:
        return array
    if np.issubdtype(array.dtype, np.integer):
        if array.size and (array.min() < 0 or array.max() > 1):
            raise ValueError(
                f"{where} must hold 0 and 1 only (or bools), found values in [{array.min()}, {array.max()}]"
            )
        return array.astype(bool)
    raise ValueError(f"{where} must be bool or integers of 0 and 1 (1: solid), got dtype {array.dtype}")


def _header_shape(f: Any) -> tuple[int, ...]:
    """The shape in an open ``.npy`` stream's header, read before any of its data."""
    version = np.lib.format.read_magic(f)
    read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
    shape, _, _ = read(f)
    return tuple(shape)


def _read_voxels(p: Path) -> tuple[np.ndarray, dict[str, Any]]:
    """The array of a ``.npy`` or the ``occupied`` of an ``.npz`` (and its stored scale), the shape
    checked from the header before the data is read."""
    if p.suffix.lower() == ".npy":
        with p.open("rb") as f:
            _checked_voxels(_header_shape(f), f"{p.name}'s array")
        return np.load(p, allow_pickle=False), {}
    stored: dict[str, Any] = {}
    with np.load(p, allow_pickle=False) as data:
        if "occupied" not in data.files:
            raise ValueError(f"{p.name} must hold an array 'occupied', found {sorted(data.files)}")
        with zipfile.ZipFile(p) as archive, archive.open("occupied.npy") as f:
            _checked_voxels(_header_shape(f), f"{p.name}'s 'occupied'")
        for key in ("resolution_m", "origin_m"):
            if key in data.files:
                stored[key] = data[key].tolist()
        return data["occupied"], stored


def load_voxels(
    path: str | os.PathLike, resolution_m: float | None = None, origin_m: tuple[float, float, float] | None = None
) -> VoxelWorld:
    """A voxel array: ``.npy`` holds the array alone (``resolution_m`` is then required), ``.npz``
    holds ``occupied`` and may hold ``resolution_m`` and ``origin_m`` (the arguments override them).

    The array is ``(layers, rows, cols)`` = ``(z, y, x)``, bool or 0/1 integers, True (1) solid.
    Nothing is unpickled (``allow_pickle=False``); the shape is checked from the file's header first.
    """
    p = _file(path, "path")
    if p.suffix.lower() not in VOXEL_SUFFIXES:
        raise ValueError(f"path must be a voxel array ({', '.join(VOXEL_SUFFIXES)}), got {p.name!r}")
    try:
        array, stored = _read_voxels(p)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as err:
        raise ValueError(f"cannot read the voxel array {str(p)!r}: {err}") from err
    occupied = _as_occupied(np.asarray(array), f"{p.name}'s array")
    res = resolution_m if resolution_m is not None else stored.get("resolution_m")
    if res is None:
        raise ValueError(f"resolution_m is required for {p.name} (a .npy holds no scale; an .npz may hold one)")
    origin = origin_m if origin_m is not None else tuple(stored.get("origin_m", (0.0, 0.0, 0.0)))
    return VoxelWorld(occupied, check_finite_scalar(res, "resolution_m", positive=True), origin, name=p.stem)


def load_mesh(path: str | os.PathLike, resolution_m: float, fill: bool = True) -> VoxelWorld:
    """A triangle mesh (``.obj``, ``.stl``, ``.ply``; metres, ``z`` up) voxelised with ``trimesh``:
    every voxel a face passes through is solid, and with ``fill`` every voxel inside a closed
    surface too. The world is the mesh's bounds rounded out to whole voxels with one free voxel
    all round; its origin is the corner of its first voxel."""
    import trimesh  # deferred: only mesh files need it

    p = _file(path, "path")
    if p.suffix.lower() not in MESH_SUFFIXES:
        raise ValueError(f"path must be a mesh ({', '.join(MESH_SUFFIXES)}), got {p.name!r}")
    if p.stat().st_size > MAX_MESH_BYTES:
        raise ValueError(f"{p.name} has {p.stat().st_size:,} bytes, more than the {MAX_MESH_BYTES:,} a mesh may have")
    res = check_finite_scalar(resolution_m, "resolution_m", positive=True)
    try:
        mesh = trimesh.load(p, force="mesh")
    except Exception as err:  # noqa: BLE001  (trimesh raises many kinds for a bad file)
        raise ValueError(f"cannot read the mesh {str(p)!r}: {err}") from err
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{p.name} holds no triangles")
    if not np.all(np.isfinite(mesh.vertices)):
        raise ValueError(f"{p.name} has vertices that are not finite")
    lo, hi = mesh.bounds
    shape = tuple(int(v) for v in np.ceil((hi - lo) / res).astype(np.int64)[::-1] + 3)
    _checked_voxels(shape, f"{p.name} at {res} m voxels")
    grid = mesh.voxelized(pitch=res)
    if fill:
        grid = grid.fill()
    matrix = np.asarray(grid.matrix, dtype=bool)  # (x, y, z)
    # One free voxel all round, so that an object's world has space about it; trimesh's
    # translation is the centre of its first voxel.
    corner = np.asarray(grid.translation, dtype=np.float64) - res / 2.0 - res
    occupied = np.pad(matrix.transpose(2, 1, 0), 1)
    _checked_voxels(occupied.shape, f"{p.name} at {res} m voxels")
    x0, y0, z0 = (float(v) for v in corner)
    return VoxelWorld(np.ascontiguousarray(occupied), res, (x0, y0, z0), name=p.stem)


def load_world(path: str | os.PathLike, **options: Any) -> VoxelWorld:
    """A voxel world from any file this module reads, by its suffix:

    - ``.npy``, ``.npz``: :func:`load_voxels` (``resolution_m``, ``origin_m``);
    - ``.obj``, ``.stl``, ``.ply``: :func:`load_mesh` (``resolution_m``, ``fill``);
    - a 2-D map (a ROS map YAML or an image, :func:`envs.mapfiles.load_map`'s options): extruded
      by :func:`envs.worlds3d.extrude` to ``height_m`` (required), with ``floor`` and ``ceiling``.
    """
    p = _file(path, "path")
    suffix = p.suffix.lower()
    if suffix in VOXEL_SUFFIXES:
        return load_voxels(p, **options)
    if suffix in MESH_SUFFIXES:
        return load_mesh(p, **options)
    if suffix in ROS_SUFFIXES or suffix in IMAGE_SUFFIXES:
        extruding = {k: options.pop(k) for k in ("height_m", "floor", "ceiling") if k in options}
        if "height_m" not in extruding:
            raise ValueError(f"height_m is required to extrude the 2-D map {p.name} into a world")
        return extrude(load_map(p, **options), **extruding)
    raise ValueError(
        f"path must be a voxel array ({', '.join(VOXEL_SUFFIXES)}), a mesh ({', '.join(MESH_SUFFIXES)}) or a 2-D "
        f"map ({', '.join(ROS_SUFFIXES + IMAGE_SUFFIXES)}), got {p.name!r}"
    )
