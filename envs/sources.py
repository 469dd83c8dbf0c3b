"""Where an episode's map comes from: the map settings of one source, and a weighted mix of them.

One source is what the env's own map settings name: a generator (``map_source`` and
``map_kwargs``), a fixed :class:`envs.GridMap`, one map file (``map_path``) or a folder
(``map_dir`` and ``map_dir_kwargs``). :func:`resolve_map_settings` checks them, for the env's
settings and for each entry of ``map_sources`` alike.

:class:`MapSources` draws from several (``map_sources=[{...}, {...}]``): each reset picks a source
with probability proportional to its ``weight`` (one draw of the slot's generator, none when
there is one source), then a map from it. Every map keeps its own shape, origin and resolution (a
folder's maps are not padded to a common shape); the env observes them in a canvas as large as
the largest (:class:`envs.core.state.EpisodeState`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from envs.generators import GENERATORS
from envs.keys import check_keys, keyword_names
from envs.loaders import MapFolder
from envs.mapfiles import load_map
from envs.maps import GridMap, check_cells
from ism._checks import check_finite_scalar

__all__ = ["SOURCE_KEYS", "MapSources", "check_map_sources", "resolve_map_settings", "window_of"]

#: The keys an entry of ``map_sources`` takes: the env's map settings and a weight.
SOURCE_KEYS = ("map_source", "map_kwargs", "map_dir", "map_dir_kwargs", "map_path", "weight")


def resolve_map_settings(
    map_source: Any = "rooms",
    map_kwargs: Any = None,
    map_dir: Any = None,
    map_dir_kwargs: Any = None,
    map_path: Any = None,
    where: str = "",
) -> str | GridMap:
    """The map settings checked; returns the ``map_source`` they come to (a ``map_path`` read into
    a :class:`envs.GridMap`). ``where`` prefixes the names in messages (``"map_sources[1]."``).

    :raises ValueError, TypeError: naming the setting and what is allowed.
    """
    map_kwargs = {} if map_kwargs is None else map_kwargs
    map_dir_kwargs = {} if map_dir_kwargs is None else map_dir_kwargs
    if isinstance(map_source, str) and map_source not in GENERATORS:
        raise ValueError(f"{where}map_source must be one of {sorted(GENERATORS)} or a GridMap, got {map_source!r}")
    if not isinstance(map_source, (str, GridMap)):
        raise TypeError(f"{where}map_source must be a generator name or a GridMap, got {type(map_source).__name__}")
    for name, value in (("map_kwargs", map_kwargs), ("map_dir_kwargs", map_dir_kwargs)):
        if not isinstance(value, dict):
            raise TypeError(f"{where}{name} must be a dict, got {type(value).__name__}")
    # ``pad`` is the env's to set: a folder of map_dir is padded, one of map_sources is not.
    folder_keys = [k for k in keyword_names(MapFolder, skip=1) if k != "pad"]
    check_keys(map_dir_kwargs, folder_keys, f"key(s) of {where}map_dir_kwargs")
    if map_dir is not None and not isinstance(map_dir, (str, os.PathLike)):
        raise TypeError(f"{where}map_dir must be a path to a folder, got {type(map_dir).__name__}")
    if map_path is not None:
        if not isinstance(map_path, (str, os.PathLike)):
            raise TypeError(f"{where}map_path must be a path to a map file, got {type(map_path).__name__}")
        if map_dir is not None:
            raise ValueError(f"pass {where}map_path or {where}map_dir, not both (got {map_path!r} and {map_dir!r})")
        return load_map(os.fspath(map_path), **map_kwargs)
    if map_kwargs and map_dir is not None:
        raise ValueError(
            f"{where}map_kwargs do not apply to a map folder; pass the folder's options as {where}map_dir_kwargs"
        )
    if map_kwargs and isinstance(map_source, GridMap):
        raise ValueError(f"{where}map_kwargs do not apply to a fixed GridMap map_source (they are generator arguments)")
    if isinstance(map_source, str):
        check_keys(
            map_kwargs,
            keyword_names(GENERATORS[map_source], skip=1),
            f"key(s) of {where}map_kwargs for the {map_source!r} generator",
        )
    return map_source


def check_map_sources(specs: object) -> list[dict[str, Any]]:
    """``map_sources`` checked, key by key (:func:`resolve_map_settings` for each entry); returns
    the entries as new dicts, ``weight`` filled in (1 by default).

    :raises ValueError, TypeError: naming the entry and the key.
    """
    if isinstance(specs, (str, bytes, dict)) or not isinstance(specs, Sequence):
        raise TypeError(f"map_sources must be a list of dicts (one per map source), got {specs!r}")
    if len(specs) == 0:
        raise ValueError("map_sources must hold at least one source, got an empty list")
    out = []
    for k, spec in enumerate(specs):
        where = f"map_sources[{k}]."
        if not isinstance(spec, dict):
            raise TypeError(f"map_sources[{k}] must be a dict of {list(SOURCE_KEYS)}, got {spec!r}")
        check_keys(spec, list(SOURCE_KEYS), f"key(s) of map_sources[{k}]")
        given = [key for key in ("map_source", "map_dir", "map_path") if spec.get(key) is not None]
        if len(given) != 1:
            raise ValueError(
                f"map_sources[{k}] must name one source, one of map_source, map_dir or map_path; got {given or 'none'}"
            )
        weight = check_finite_scalar(spec.get("weight", 1.0), f"{where}weight", positive=True)
        resolve_map_settings(
            spec.get("map_source", "rooms"),
            spec.get("map_kwargs"),
            spec.get("map_dir"),
            spec.get("map_dir_kwargs"),
            spec.get("map_path"),
            where,
        )
        out.append({**spec, "weight": weight})
    return out


class MapSources:
    """Several map sources, each with a weight: the maps of ``map_sources`` (module docstring).

    :param specs: entries of :data:`SOURCE_KEYS`, each naming one source (``map_source``, ``map_dir``
        or ``map_path``) with its options, and a ``weight`` > 0 (1 by default).
    """

    def __init__(self, specs: Sequence[dict[str, Any]]) -> None:
        self.specs = check_map_sources(specs)
        weights = np.array([s["weight"] for s in self.specs], dtype=np.float64)
        #: Each source's probability of being drawn.
        self.probabilities = weights / weights.sum()
        #: Each source, as the map it is (a GridMap), a generator name or a :class:`envs.MapFolder`.
        self.sources: list[str | GridMap | MapFolder] = []
        self._kwargs: list[dict[str, Any]] = []
        shapes: list[tuple[int, int]] = []
        extents: list[tuple[float, float, float, float]] = []
        resolutions: list[float] = []
        for k, spec in enumerate(self.specs):
            where = f"map_sources[{k}]."
            if spec.get("map_dir") is not None:
                folder = MapFolder(spec["map_dir"], pad=False, **spec.get("map_dir_kwargs", {}))
                self.sources.append(folder)
                self._kwargs.append({})
                shapes.append(folder.shape)
                extents.append(folder.extent_m)
                resolutions.append(folder.resolution_m)
                continue
            source = resolve_map_settings(
                spec.get("map_source", "rooms"), spec.get("map_kwargs"), None, None, spec.get("map_path"), where
            )
            kwargs = {} if spec.get("map_path") is not None else dict(spec.get("map_kwargs", {}))
            # A generator's shape and extent follow from its arguments: one map, drawn here, shows them.
            sample = source if isinstance(source, GridMap) else GENERATORS[source](np.random.default_rng(0), **kwargs)
            self.sources.append(source)
            self._kwargs.append(kwargs)
            shapes.append(sample.shape)
            extents.append(sample.extent_m)
            resolutions.append(sample.resolution_m)
        #: Each source's cell side (a ROS folder's finest, when they differ).
        self.resolutions = resolutions
        #: Each source's map shape: a generator's, a fixed map's, or the most rows and columns of a folder's.
        self.shapes = shapes
        #: ``(rows, cols)`` of the canvas: the most rows and the most columns of any map.
        self.canvas_shape: tuple[int, int] = (max(r for r, _ in shapes), max(c for _, c in shapes))
        check_cells(self.canvas_shape, "the canvas of map_sources")
        #: ``(x_min, x_max, y_min, y_max)`` holding every map's extent.
        self.extent_m = (
            min(e[0] for e in extents),
            max(e[1] for e in extents),
            min(e[2] for e in extents),
            max(e[3] for e in extents),
        )

    def __len__(self) -> int:
        return len(self.sources)

    def pick(self, rng: np.random.Generator) -> tuple[int, GridMap]:
        """``(source index, map)`` drawn from ``rng``: the source by weight (no draw when there is
        one), then the map as the source draws it (a folder's at random, a generator's seeded)."""
        k = 0 if len(self.sources) == 1 else int(rng.choice(len(self.sources), p=self.probabilities))
        source = self.sources[k]
        if isinstance(source, GridMap):
            return k, source
        if isinstance(source, MapFolder):
            return k, source[int(rng.integers(len(source)))]
        return k, GENERATORS[source](rng, **self._kwargs[k])

    def describe(self) -> str:
        """One line per source: what it is and its weight (scripts print it)."""
        lines = []
        for p, source, (rows, cols), res in zip(self.probabilities, self.sources, self.shapes, self.resolutions):
            if isinstance(source, MapFolder):
                what = source.describe()
            elif isinstance(source, GridMap):
                what = f"the map {source.name!r}, {rows} x {cols} cells of {res} m"
            else:
                what = f"the {source!r} generator, {rows} x {cols} cells of {res} m"
            lines.append(f"{100.0 * p:.3g} %: {what}")
        rows, cols = self.canvas_shape
        return "\n".join([*lines, f"observed in a canvas of {rows} x {cols} cells"])


def window_of(shape: tuple[int, int], canvas: tuple[int, int]) -> tuple[int, int]:
    """``(top, left)`` of a map of ``shape`` centred in ``canvas`` (as a folder pads its maps)."""
    return (canvas[0] - shape[0]) // 2, (canvas[1] - shape[1]) // 2
