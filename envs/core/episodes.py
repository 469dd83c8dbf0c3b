"""What the simulator needs around the step kernel: the episodes it draws, the envs' spaces, the
decoding of actions, and the observation, info and frame of a state's slots.

:class:`envs.core.Simulator` and both env shells call these functions, so an env of one slot and
a slot of the batch draw the same episode from the same seed, read the same action the same way
and report the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from envs.config import EnvConfig
from envs.core.state import EpisodeState
from envs.core.step import INFO_COLUMNS, Workspace, info_table
from envs.generators import GENERATORS
from envs.loaders import MapFolder
from envs.maps import GridMap, ReachableRegion, check_start, draw_start, reachable_region
from envs.render import RobotDrawing, classify_rays, render_rgb
from envs.robot import Action, disk_fits
from envs.sources import MapSources, window_of
from ism import OccupancyGrid, cast_ranges
from ism.batch import method_kernel_args

__all__ = [
    "RESET_OPTIONS",
    "EpisodeSource",
    "decode_actions",
    "draw_frame",
    "frame_caption",
    "info_arrays",
    "observation_arrays",
    "ray_drawing",
    "render_frame",
    "slot_info",
]

#: The keys ``reset(options=...)`` accepts.
RESET_OPTIONS = ("map", "map_index", "start_pose")


class EpisodeSource:
    """Where episodes come from: a generator, a fixed map, a folder or several of them
    (``map_sources``, :class:`envs.sources.MapSources`), and the start and region.

    :param config: the env's settings.
    """

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        #: The sources of ``map_sources``, or None (then every map has the one shape of the canvas).
        self.sources = MapSources(config.map_sources) if config.map_sources is not None else None
        self.folder = MapFolder(config.map_dir, **config.map_dir_kwargs) if config.map_dir is not None else None
        self._mparams: dict[float, np.ndarray] = {}
        if self.sources is not None:
            #: ``(rows, cols)`` of the observation's map: every map's, or the canvas that holds them all.
            self.map_shape: tuple[int, int] = self.sources.canvas_shape
            # With map_sources these describe the mix, not one map: the lowest corner of any map and
            # the finest cells; each episode's own are its belief's (``grid.origin_m``, ``grid.resolution_m``).
            self.origin_m: tuple[float, float] = (self.sources.extent_m[0], self.sources.extent_m[2])
            self.resolution_m: float = min(self.sources.resolutions)
            self.extent_m = self.sources.extent_m
            return
        sample = self.pick_map(np.random.default_rng(0), None)
        self.map_shape = sample.shape
        self.origin_m = sample.origin_m
        self.resolution_m = sample.resolution_m
        self.extent_m = sample.extent_m

    @property
    def mixed(self) -> bool:
        """Whether maps may differ in shape, origin or resolution (``map_sources``)."""
        return self.sources is not None

    def pick_map(self, rng: np.random.Generator, options: dict | None) -> GridMap:
        """The map of an episode: the option's, the folder's (drawn or by index), the sources', or the config's."""
        cfg = self.config
        if options and options.get("map") is not None:
            return options["map"]
        if self.sources is not None:
            return self.sources.pick(rng)[1]
        if self.folder is not None:
            index = options.get("map_index") if options else None
            if index is None:
                index = int(rng.integers(len(self.folder)))
            return self.folder[index]
        if isinstance(cfg.map_source, GridMap):
            return cfg.map_source
        return GENERATORS[cfg.map_source](rng, **cfg.map_kwargs)

    def window(self, grid_map: GridMap) -> tuple[int, int]:
        """``(top, left)``: where ``grid_map`` lies in the observation's canvas (centred)."""
        return window_of(grid_map.shape, self.map_shape)

    def method_params(self, resolution_m: float) -> np.ndarray:
        """The update method's parameters for cells of ``resolution_m`` (:func:`ism.batch.method_kernel_args`)."""
        if resolution_m not in self._mparams:
            cfg = self.config
            self._mparams[resolution_m] = method_kernel_args(cfg.ism, resolution_m, **cfg.ism_options)[1]
        return self._mparams[resolution_m]

    def check_options(self, options: dict | None) -> dict:
        """``options`` checked (unknown keys, a map of another geometry, an index without a folder)."""
        if options is None:
            return {}
        if not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; allowed: {list(RESET_OPTIONS)}")
        index = options.get("map_index")
        if index is not None:
            if self.folder is None:
                raise ValueError("options['map_index'] needs a map folder (map_dir=...)")
            if isinstance(index, (bool, np.bool_)) or not isinstance(index, (int, np.integer)):
                raise TypeError(f"options['map_index'] must be an integer, got {index!r}")
            if not 0 <= index < len(self.folder):
                raise ValueError(
                    f"options['map_index'] must lie in [0, {len(self.folder) - 1}] (the folder has "
                    f"{len(self.folder)} maps), got {index}"
                )
        m = options.get("map")
        if m is not None:
            if not isinstance(m, GridMap):
                raise TypeError(f"options['map'] must be an envs.GridMap, got {type(m).__name__}")
            if self.mixed:
                if m.shape[0] > self.map_shape[0] or m.shape[1] > self.map_shape[1]:
                    raise ValueError(
                        f"options['map'] must fit the canvas of map_sources, {self.map_shape} cells, got {m.shape}"
                    )
            elif (m.shape, m.resolution_m, m.origin_m) != (self.map_shape, self.resolution_m, self.origin_m):
                raise ValueError(
                    f"options['map'] must have shape {self.map_shape}, resolution {self.resolution_m} m and origin "
                    f"{self.origin_m}, got {m.shape}, {m.resolution_m} m and {m.origin_m}"
                )
        return options

    def draw(
        self, rng: np.random.Generator, options: dict
    ) -> tuple[GridMap, tuple[float, float, float], ReachableRegion]:
        """The episode's map, start pose and reachable region, drawn from ``rng``."""
        grid_map = self.pick_map(rng, options)
        radius = self.config.robot_radius_m
        start = options.get("start_pose")
        if start is None:
            start = grid_map.start_pose or draw_start(grid_map, radius, rng)
        place = check_start(start)
        heading = place[2] if len(place) == 3 else float(rng.uniform(-math.pi, math.pi))  # a marker gives a place
        pose = (place[0], place[1], heading)
        if not disk_fits(grid_map, pose[0], pose[1], radius):
            raise ValueError(
                f"start pose {pose} of map {grid_map.name!r} puts the robot (radius {radius} m) into an obstacle"
            )
        return grid_map, pose, reachable_region(grid_map, radius, (pose[0], pose[1]))

    def spaces(self) -> tuple[spaces.Dict, spaces.Space]:
        """The single env's observation and action spaces."""
        x0, x1, y0, y1 = self.extent_m
        observation = spaces.Dict(
            {
                "map": spaces.Box(0.0, 1.0, (1, *self.map_shape), np.float32),
                "pose": spaces.Box(
                    np.array([x0, y0, -1.0, -1.0], np.float32),
                    np.array([x1, y1, 1.0, 1.0], np.float32),
                    dtype=np.float32,
                ),
            }
        )
        action: spaces.Space = spaces.Box(-1.0, 1.0, (2,), np.float32) if self.config.continuous else spaces.Discrete(3)
        return observation, action


def decode_actions(config: EnvConfig, actions: Any, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(distance_m, turn_rad)`` arrays of ``n`` actions: integers in {0, 1, 2} (:class:`envs.robot.Action`),
    or with ``continuous`` rows ``(linear, angular)`` in ``[-1, 1]`` mapped to the velocities held
    for ``dt_s``. Anything else is refused, naming the first bad action.
    """
    cfg = config
    if not cfg.continuous:
        a = np.asarray(actions)
        if a.dtype.kind not in "iu" or a.shape != (n,):
            raise TypeError(f"actions must be {n} integers in {{0, 1, 2}}, got {actions!r}")
        bad = np.flatnonzero((a < Action.FORWARD) | (a > Action.RIGHT))
        if bad.size:
            raise ValueError(f"action must be 0 (forward), 1 (turn left) or 2 (turn right), got {a[bad[0]]}")
        distance = np.where(a == Action.FORWARD, cfg.step_m, 0.0)
        turn = np.where(a == Action.LEFT, cfg.turn_rad, np.where(a == Action.RIGHT, -cfg.turn_rad, 0.0))
        return distance, turn
    a = np.asarray(actions, dtype=np.float64)
    if a.shape != (n, 2) or not np.all(np.isfinite(a)):
        raise ValueError(f"actions must be {n} pairs of finite numbers in [-1, 1] (linear, angular), got {actions!r}")
    out = np.abs(a) > 1.0 + 1e-6
    if np.any(out):
        raise ValueError(f"action must lie in [-1, 1]^2, got {a[np.flatnonzero(out.any(axis=1))[0]].tolist()}")
    a = np.clip(a, -1.0, 1.0)  # float32 rounding at the bounds
    v = cfg.v_min_mps + 0.5 * (a[:, 0] + 1.0) * (cfg.v_max_mps - cfg.v_min_mps)
    return v * cfg.dt_s, a[:, 1] * cfg.omega_max_radps * cfg.dt_s


def observation_arrays(state: EpisodeState, shape: tuple[int, int]) -> dict[str, np.ndarray]:
    """The observation of every slot, fresh arrays: ``"map"`` float32 ``(N, 1, rows, cols)``,
    ``"pose"`` float32 ``(N, 4)`` of ``(x_m, y_m, cos heading, sin heading)``."""
    pose = state.pose
    xy_cs = np.empty((state.n, 4), dtype=np.float32)
    xy_cs[:, 0], xy_cs[:, 1] = pose[:, 0], pose[:, 1]
    xy_cs[:, 2], xy_cs[:, 3] = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    return {"map": state.obs_map.reshape(state.n, 1, *shape).copy(), "pose": xy_cs}


def _info_table(state: EpisodeState, work: Workspace) -> np.ndarray:
    """Every slot's :data:`envs.core.step.INFO_COLUMNS` after a step kernel call (in ``work.info``)."""
    info_table(
        state.metrics,
        state.free_cells,
        state.region_cells,
        state.entropy_bits,
        work.removed,
        work.collided,
        state.collisions,
        state.path_length_m,
        state.steps,
        work.info,
    )
    return work.info


def info_arrays(state: EpisodeState, work: Workspace) -> dict[str, np.ndarray]:
    """The info of every slot after a step kernel call, as arrays with the single env's keys."""
    table = _info_table(state, work)
    info: dict[str, np.ndarray] = {key: table[:, k].copy() for k, key in enumerate(INFO_COLUMNS)}
    info["collided"] = info["collided"] > 0.0
    for key in ("collisions", "steps"):
        info[key] = info[key].astype(np.int64)
    info["map_name"] = np.array([m.name for m in state.maps], dtype=object)
    return info


def slot_info(state: EpisodeState, work: Workspace, i: int) -> dict[str, Any]:
    """Slot ``i``'s info as Python scalars (what the single env returns)."""
    row = _info_table(state, work)[i].tolist()
    info: dict[str, Any] = dict(zip(INFO_COLUMNS, row))
    info["collided"] = row[6] > 0.0
    info["collisions"], info["steps"] = int(row[7]), int(row[9])
    info["map_name"] = state.maps[i].name
    return info


def render_frame(state: EpisodeState, i: int, config: EnvConfig, trajectory: np.ndarray | None = None) -> np.ndarray:
    """Slot ``i`` as an RGB frame (:func:`envs.render.render_rgb`): the belief, the robot and its
    heading, its ``trajectory`` (world ``(x, y)`` points, oldest first) when given, the last scan's
    rays drawn to their readings (returns, spurious readings and max readings apart), the truth
    beside, a caption (map, step, coverage, region entropy) and a colour key."""
    x, y, th = (float(v) for v in state.pose[i])
    ends, kinds = ray_drawing(config, state.maps[i], state.belief(i), (x, y, th), state.readings_m[i])
    return draw_frame(state, i, config, [((x, y, th), ends, kinds, trajectory)], frame_caption(state, i))


def draw_frame(
    state: EpisodeState, i: int, config: EnvConfig, robots: Sequence[RobotDrawing], caption: str
) -> np.ndarray:
    """Slot ``i``'s belief and truth with ``robots`` on them (:data:`envs.render.RobotDrawing`, the
    first the env's robot, more a team's) and ``caption``: what :func:`render_frame` and a team's
    frame (:meth:`envs.multi.TeamEnv.render`) draw."""
    belief, grid_map = state.belief(i), state.maps[i]
    (pose, ends, kinds, trajectory), *teammates = robots
    return render_rgb(
        belief.prob,
        belief.origin_m,
        belief.resolution_m,
        pose,
        config.robot_radius_m,
        ends,
        kinds,
        grid_map.occupied if config.render_truth else None,
        config.render_cell_px,
        prior=config.prior,
        free_threshold=config.free_threshold,
        trajectory_m=trajectory,
        caption=caption,
        teammates=teammates,
    )


def frame_caption(state: EpisodeState, i: int) -> str:
    """The caption of slot ``i``'s frame: map, step, coverage and region entropy."""
    coverage = state.metrics[i, 4] / max(int(state.free_cells[i]), 1)
    return (
        f"map {state.maps[i].name!r}, step {int(state.steps[i])}, coverage {coverage:.2f}, "
        f"region entropy {state.metrics[i, 0]:.0f} bits"
    )


def ray_drawing(
    config: EnvConfig, grid_map: GridMap, belief: OccupancyGrid, pose: tuple[float, float, float], readings: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The world end points of a scan's rays (at ``z_max`` for a max reading) and each ray's kind
    (:func:`envs.render.classify_rays`), as a frame draws them."""
    sim = config.sim
    x, y, th = pose
    angles = sim.angles()
    is_max = sim.is_max_reading(readings)
    # The true first hits tell a return from a spurious reading; only a frame needs them, so they are cast here.
    first_hit = cast_ranges(grid_map.occupied, belief, (x, y, th), angles, sim.z_max_m)
    kinds = classify_rays(readings, first_hit, is_max, sim.sigma_m(np.minimum(first_hit, sim.z_max_m)))
    r = np.where(is_max, sim.z_max_m, readings)
    a = th + angles
    return np.stack([x + r * np.cos(a), y + r * np.sin(a)], axis=1), kinds
