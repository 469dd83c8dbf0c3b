"""A user's own map file, whatever its kind: a ROS ``map_server`` YAML or an image with its scale.

:func:`load_map` is what ``map_path=`` of the env (and ``--map`` of the scripts) reads;
:func:`describe_map_source` says, in one line, which loader read which file with which scale, so
that a run never resamples a map silently.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from envs.keys import check_keys, keyword_names
from envs.loaders import IMAGE_SUFFIXES, ROS_SUFFIXES, MapFolder, load_image_map, load_ros_map
from envs.maps import GridMap

__all__ = ["MAP_FILE_OPTIONS", "describe_map_source", "load_map", "map_file_kind", "map_geometry"]

#: Kind -> the options its loader takes (``pixel_m`` is required for an image: it carries no scale).
MAP_FILE_OPTIONS: dict[str, list[str]] = {
    "ros": keyword_names(load_ros_map, skip=1),
    "image": keyword_names(load_image_map, skip=1),
}


def map_file_kind(path: str | os.PathLike) -> str:
    """``"ros"`` for a YAML file, ``"image"`` for an image; a folder or another suffix is refused."""
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"map_path must be one map file, got the folder {str(p)!r}; pass a folder as map_dir")
    if not p.is_file():
        raise ValueError(f"map_path {str(p)!r} does not exist")
    suffix = p.suffix.lower()
    if suffix in ROS_SUFFIXES:
        return "ros"
    if suffix in IMAGE_SUFFIXES:
        return "image"
    raise ValueError(
        f"map_path must be a ROS map_server file ({', '.join(ROS_SUFFIXES)}) or an image "
        f"({', '.join(IMAGE_SUFFIXES)}), got {str(p)!r}"
    )


def load_map(path: str | os.PathLike, **options: Any) -> GridMap:
    """The map in ``path``: a ROS ``map_server`` YAML (:func:`envs.load_ros_map`, its own scale,
    origin and thresholds; option ``unknown_is_obstacle``) or an image (:func:`envs.load_image_map`;
    options ``pixel_m`` (required), ``resolution_m``, ``threshold``, ``origin_m``, ``marker_rgb``).

    :raises TypeError: for an option the file's loader does not take (with the allowed ones).
    :raises ValueError: for a missing file, a folder, an unknown suffix, or an image without ``pixel_m``.
    """
    kind = map_file_kind(path)
    check_keys(options, MAP_FILE_OPTIONS[kind], f"option(s) of a {'ROS map file' if kind == 'ros' else 'map image'}")
    if kind == "ros":
        return load_ros_map(path, **options)
    if "pixel_m" not in options:
        raise ValueError(
            f"the map image {str(path)!r} needs its scale: pass pixel_m (metres per pixel), e.g. "
            "map_kwargs={'pixel_m': 0.05} (a ROS YAML file carries its own)"
        )
    return load_image_map(path, **options)


def describe_map_source(config: Any, folder: MapFolder | None = None, sources: Any = None) -> str:
    """One line on where an env's maps come from and how they were read (a line per source of a mix).

    :param config: the env's :class:`envs.EnvConfig`.
    :param folder: the env's :class:`envs.MapFolder` when it has ``map_dir``.
    :param sources: the env's :class:`envs.sources.MapSources` when it has ``map_sources``.
    """
    if sources is not None:
        return "a mix of map sources, drawn by weight at each reset:\n" + sources.describe()
    if folder is not None:
        return folder.describe()
    source = config.map_source
    if config.map_path is not None:
        kind = map_file_kind(config.map_path)
        how = (
            "ROS map_server file (resolution, origin and thresholds from the YAML)"
            if kind == "ros"
            else f"map image ({', '.join(f'{k}={v}' for k, v in config.map_kwargs.items())})"
        )
        return (
            f"{str(config.map_path)!r} read as a {how}: {source.shape[0]} x {source.shape[1]} cells of "
            f"{source.resolution_m} m, origin {source.origin_m}"
        )
    if isinstance(source, GridMap):
        return f"the fixed map {source.name!r}: {source.shape[0]} x {source.shape[1]} cells of {source.resolution_m} m"
    return f"the {source!r} generator ({config.map_kwargs or 'its defaults'}), a new map at every reset"


def map_geometry(env: Any) -> list[dict[str, Any]]:
    """Where the maps of ``env`` (an env, or the view env over one or two) come from and their
    geometry, as fields a run records beside :func:`describe_map_source`'s line: one dict per base
    env, with ``source`` (``"generator"``, ``"fixed"``, ``"map_path"``, ``"map_dir"`` or
    ``"map_sources"``), its name, path or files, and ``shape`` (rows, cols), ``resolution_m`` and
    ``origin_m`` of the maps the observation holds (a folder's or a mix's common canvas). A 3-D
    env gives its worlds' (:meth:`envs.explore3d.Explore3DEnv.world_geometry`)."""
    base = getattr(env, "unwrapped", env)
    if hasattr(base, "world_geometry"):  # a 3-D env (envs.explore3d): its worlds, in voxels
        return [base.world_geometry()]
    bases = list(getattr(base, "bases", [base]))
    out = []
    for b in bases:
        config, folder, sources = b.config, b.folder, b.episodes.sources
        geometry = {"shape": list(b.map_shape), "resolution_m": float(b.resolution_m), "origin_m": list(b.origin_m)}
        if sources is not None:
            entry: dict[str, Any] = {"source": "map_sources", "sources": sources.describe().splitlines()}
        elif folder is not None:
            entry = {"source": "map_dir", "path": str(folder.path), "kind": folder.kind,
                     "files": [f.name for f in folder.files]}  # fmt: skip
        elif config.map_path is not None:
            entry = {"source": "map_path", "path": str(config.map_path)}
        elif isinstance(config.map_source, GridMap):
            entry = {"source": "fixed", "name": config.map_source.name}
        else:
            entry = {"source": "generator", "generator": str(config.map_source), "map_kwargs": dict(config.map_kwargs)}
        out.append({**entry, **geometry})
    return out
