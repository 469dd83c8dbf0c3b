"""Env settings as run files record them: JSON, stable, and comparable between reruns.

``run.json`` (:func:`agents.evaluation.runner.evaluate`) and ``config.json`` (:func:`agents.rl.training.train`)
keep the settings a run was made with, and a rerun into the same folder is refused when they
differ. A setting that holds a map is recorded by what it is, not by the object: a
:class:`envs.GridMap` by its content hash, a map file (``map_path``) or folder (``map_dir``) by
its path and the hash of its files. Two records match when everything but the paths matches, so
a folder of maps that was moved, with the same files, still continues its runs.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from envs import GridMap
from envs.loaders import IMAGE_SUFFIXES, ROS_SUFFIXES
from ism import BeamModel

__all__ = ["comparable", "describe_settings", "map_digest", "path_digest"]

_MAP_SUFFIXES = IMAGE_SUFFIXES + ROS_SUFFIXES


def _short(h: hashlib._Hash) -> str:
    return "sha256:" + h.hexdigest()[:16]


def map_digest(grid_map: GridMap) -> str:
    """``sha256:<16 hex>`` of a map's content: obstacles, shape, resolution, origin and start."""
    h = hashlib.sha256()
    h.update(np.packbits(grid_map.occupied).tobytes())
    h.update(json.dumps([grid_map.shape, grid_map.resolution_m, grid_map.origin_m, grid_map.start_pose]).encode())
    return _short(h)


def _ros_image(path: Path) -> Path | None:
    """The image a ROS map file names (hashed with it: the YAML alone is not the map)."""
    try:
        image = yaml.safe_load(path.read_text()).get("image")
    except (OSError, yaml.YAMLError, AttributeError):
        return None
    if not isinstance(image, str):
        return None
    p = Path(image)
    return p if p.is_absolute() else path.parent / p


def path_digest(path: str | os.PathLike) -> str:
    """``sha256:<16 hex>`` of a map file (a ROS YAML together with its image), or of every map file
    of a folder (names and bytes, in sorted order)."""
    p = Path(path)
    h = hashlib.sha256()
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in _MAP_SUFFIXES)
    else:
        files = [p]
        image = _ros_image(p) if p.suffix.lower() in ROS_SUFFIXES else None
        if image is not None and image.is_file():
            files.append(image)
    for f in files:
        h.update(f.name.encode() + b"\0")
        h.update(f.read_bytes())
    return _short(h)


def _describe(key: str, value: Any) -> Any:
    if key == "map_sources" and isinstance(value, (list, tuple)):
        # Each source as the env's own map settings are recorded: folders and files by their hash too.
        return [{k: _describe(k, v) for k, v in s.items()} if isinstance(s, dict) else _describe(key, s) for s in value]
    if key in ("map_path", "map_dir") and value is not None:
        return {"path": os.fspath(value), "sha256": path_digest(value)}
    if isinstance(value, GridMap):
        return {
            "grid_map": value.name,
            "shape": list(value.shape),
            "resolution_m": value.resolution_m,
            "origin_m": list(value.origin_m),
            "start_pose": None if value.start_pose is None else list(value.start_pose),
            "sha256": map_digest(value),
        }
    if isinstance(value, BeamModel):
        return {"beam_model": {f.name: getattr(value, f.name) for f in dataclasses.fields(value) if f.init}}
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    try:
        return json.loads(json.dumps(value))  # as it reads back: tuples become lists
    except (TypeError, ValueError):
        raise TypeError(
            f"env setting {key!r} holds a {type(value).__name__}, which a run file cannot record; pass it as "
            "plain numbers, strings, lists and dicts (a map as a GridMap, map_path or map_dir; a sensor as a "
            "BeamModel or a preset dict)"
        ) from None


def describe_settings(settings: dict[str, Any] | None) -> dict[str, Any]:
    """The JSON record of env settings (module docstring); raises ``TypeError`` for a value it
    cannot record faithfully, naming the setting."""
    return {key: _describe(key, value) for key, value in (settings or {}).items()}


def comparable(record: Any) -> Any:
    """``record`` without the paths of its map descriptions: what must match for a rerun to continue."""
    if isinstance(record, dict):
        return {k: comparable(v) for k, v in record.items() if not (k == "path" and "sha256" in record)}
    if isinstance(record, list):
        return [comparable(v) for v in record]
    return record
