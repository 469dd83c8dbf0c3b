"""The active-mapping environment: a disk robot with a range sensor, mapping with the exact ISM."""

from __future__ import annotations

import copy
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.config import EnvConfig
from envs.generators import GENERATORS
from envs.loaders import MapFolder
from envs.maps import GridMap, check_start, draw_start, reachable_region
from envs.metrics import MapMetrics, map_metrics
from envs.render import HumanViewer, render_rgb
from envs.robot import disk_fits, move
from ism import OccupancyGrid, cast_ranges, update_scan_cells

__all__ = ["ActiveMappingEnv"]

#: Discrete actions.
FORWARD, LEFT, RIGHT = 0, 1, 2


class ActiveMappingEnv(gym.Env):
    """Explore an unknown map; the observation is the exact-ISM belief, the reward the entropy removed.

    Each step moves the robot (a blocked move leaves it in place and counts a collision), takes one
    scan (the true first-hit range of every ray on the ground truth, a reading sampled from the
    simulation sensor with the env's ``np_random``), and updates the belief with the chosen ISM.
    ``reset`` also takes one scan, unrewarded.

    **Observation** ``Dict``:

    - ``"map"``: the posterior occupancy probabilities, float32 ``(1, rows, cols)``, row 0 at the
      lowest ``y``; the ISM map itself, nothing thresholded.
    - ``"pose"``: float32 ``(x_m, y_m, cos heading, sin heading)``.

    **Actions**: ``Discrete(3)`` (0 forward ``step_m``, 1 turn left, 2 turn right by ``turn_rad``),
    or with ``continuous=True`` a ``Box([-1, 1]^2)`` of normalised linear and angular velocity
    (see :class:`envs.EnvConfig`).

    **Reward**: ``reward_scale * entropy_removed_bits - collision_penalty * collided``.

    **Termination**: when ``coverage >= coverage_goal`` or the reachable region's entropy falls
    below ``entropy_goal_fraction`` of its prior entropy. **Truncation**: after ``max_steps``.

    **Info** (every step and at reset): ``entropy_bits`` (whole map), ``entropy_removed_bits``
    (this step, whole map), ``region_entropy_bits``, ``coverage``, ``brier`` (mean over the
    region), ``log_loss_bits`` (mean over the region's observed cells), ``collided``,
    ``collisions``, ``path_length_m``, ``steps``, ``map_name``. The region is the reachable free
    cells and the obstacle cells that border them (:class:`envs.maps.ReachableRegion`).

    **Reset options**: ``{"map": GridMap}`` (same shape as the observation), ``{"map_index": i}``
    (with ``map_dir``), ``{"start_pose": (x_m, y_m, heading_rad)}``.

    :param render_mode: None, ``"rgb_array"`` or ``"human"``.
    :param config: an :class:`envs.EnvConfig` or a dict of its fields; keyword arguments override it.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, config: EnvConfig | dict | None = None, **settings: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.config = cfg = EnvConfig.from_kwargs(config, **settings)
        self.folder = MapFolder(cfg.map_dir, **cfg.map_dir_kwargs) if cfg.map_dir is not None else None
        sample = self._pick_map(np.random.default_rng(0), None)
        self.map_shape = sample.shape
        self.origin_m = sample.origin_m
        self.resolution_m = sample.resolution_m
        x0, x1, y0, y1 = sample.extent_m
        self.observation_space = spaces.Dict(
            {
                "map": spaces.Box(0.0, 1.0, (1, *self.map_shape), np.float32),
                "pose": spaces.Box(
                    np.array([x0, y0, -1.0, -1.0], np.float32),
                    np.array([x1, y1, 1.0, 1.0], np.float32),
                    dtype=np.float32,
                ),
            }
        )
        if cfg.continuous:
            self.action_space: spaces.Space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        else:
            self.action_space = spaces.Discrete(3)
        self.angles_rad = cfg.sim.angles()
        self.grid: OccupancyGrid | None = None
        self._viewer: HumanViewer | None = None

    # ------------------------------------------------------------------ maps
    def _pick_map(self, rng: np.random.Generator, options: dict | None) -> GridMap:
        cfg = self.config
        if options and options.get("map") is not None:
            return options["map"]
        if self.folder is not None:
            index = options.get("map_index") if options else None
            if index is None:
                index = int(rng.integers(len(self.folder)))
            return self.folder[index]
        if isinstance(cfg.map_source, GridMap):
            return cfg.map_source
        return GENERATORS[cfg.map_source](rng, **cfg.map_kwargs)

    _OPTIONS = ("map", "map_index", "start_pose")

    def _check_options(self, options: dict | None) -> dict:
        if options is None:
            return {}
        if not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        unknown = sorted(set(options) - set(self._OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; allowed: {list(self._OPTIONS)}")
        if options.get("map_index") is not None and self.folder is None:
            raise ValueError("options['map_index'] needs a map folder (map_dir=...)")
        m = options.get("map")
        if m is not None:
            if not isinstance(m, GridMap):
                raise TypeError(f"options['map'] must be an envs.GridMap, got {type(m).__name__}")
            if (m.shape, m.resolution_m, m.origin_m) != (self.map_shape, self.resolution_m, self.origin_m):
                raise ValueError(
                    f"options['map'] must have shape {self.map_shape}, resolution {self.resolution_m} m and origin "
                    f"{self.origin_m}, got {m.shape}, {m.resolution_m} m and {m.origin_m}"
                )
        return options

    def _draw_episode(self, options: dict) -> tuple:
        """The episode's map, start pose and reachable region, drawn from ``np_random``."""
        grid_map = self._pick_map(self.np_random, options)
        radius = self.config.robot_radius_m
        start = options.get("start_pose")
        if start is None:
            start = grid_map.start_pose or draw_start(grid_map, radius, self.np_random)
        start = check_start(start)
        if len(start) == 2:  # a place without a heading (a start marker)
            start = (*start, float(self.np_random.uniform(-math.pi, math.pi)))
        if not disk_fits(grid_map, start[0], start[1], radius):
            raise ValueError(
                f"start pose {start} of map {grid_map.name!r} puts the robot (radius {radius} m) into an obstacle"
            )
        return grid_map, start, reachable_region(grid_map, radius, start[:2])

    # ----------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Draw a map and a start (from ``np_random``), clear the belief, take the first scan.

        A rejected reset (bad options, a start inside an obstacle) leaves the env as it was,
        random state included.
        """
        options = self._check_options(options)
        saved = (self._np_random, self._np_random_seed)
        if saved[0] is not None:
            saved = (copy.deepcopy(saved[0]), saved[1])
        super().reset(seed=seed)
        try:
            grid_map, start, region = self._draw_episode(options)
        except Exception:
            self._np_random, self._np_random_seed = saved
            raise
        cfg = self.config
        self.map, self.region = grid_map, region
        self._region_idx = np.flatnonzero(region.region).astype(np.int64)
        self._free_idx = np.flatnonzero(region.free).astype(np.int64)
        self.grid = grid_map.blank_grid(cfg.prior, p_min=cfg.p_min, p_max=cfg.p_max)
        self.observed = np.zeros(grid_map.shape, dtype=bool)
        self.pose = start
        self.steps = 0
        self.collisions = 0
        self.path_length_m = 0.0
        self.entropy_bits = self.grid.entropy()
        self.prior_region_entropy_bits = self._metrics().region_entropy_bits
        removed = self._scan()
        info = self._info(removed, False, self._metrics())
        if self.render_mode == "human":
            self.render()
        return self._obs(), info

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        """Move, scan, update the belief; return ``(obs, reward, terminated, truncated, info)``."""
        if self.grid is None:
            raise RuntimeError("call reset() before step()")
        cfg = self.config
        distance, turn = self._motion(action)
        pose, collided = move(self.map, self.pose, distance, turn, cfg.robot_radius_m)
        if collided:
            self.collisions += 1
        else:
            self.pose = pose
            self.path_length_m += abs(distance)
        self.steps += 1
        removed = self._scan()
        metrics = self._metrics()
        reward = cfg.reward_scale * removed - (cfg.collision_penalty if collided else 0.0)
        terminated = bool(
            metrics.coverage >= cfg.coverage_goal
            or metrics.region_entropy_bits <= cfg.entropy_goal_fraction * self.prior_region_entropy_bits
        )
        truncated = bool(self.steps >= cfg.max_steps and not terminated)
        if self.render_mode == "human":
            self.render()
        return self._obs(), float(reward), terminated, truncated, self._info(removed, collided, metrics)

    def render(self) -> np.ndarray | None:
        """``"rgb_array"``: an RGB frame (belief, robot, last rays, truth beside); ``"human"``: a window."""
        if self.render_mode is None:
            gym.logger.warn("render() was called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.grid is None:
            raise RuntimeError("call reset() before render()")
        frame = render_rgb(
            self.grid.prob,
            self.grid.origin_m,
            self.grid.resolution_m,
            self.pose,
            self.config.robot_radius_m,
            self._ray_ends(),
            ~self.config.sim.is_max_reading(self.readings_m),
            self.map.occupied if self.config.render_truth else None,
            self.config.render_cell_px,
        )
        if self.render_mode == "rgb_array":
            return frame
        if self._viewer is None:
            self._viewer = HumanViewer()
        self._viewer.show(frame, self.metadata["render_fps"])
        return None

    def close(self) -> None:
        """Close the human-mode window, if any."""
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    # ------------------------------------------------------------- internals
    def _motion(self, action: Any) -> tuple[float, float]:
        """``(distance_m, turn_rad)`` of one action."""
        cfg = self.config
        if not cfg.continuous:
            if (
                isinstance(action, (bool, np.bool_))
                or not isinstance(action, (int, np.integer))
                and not (
                    isinstance(action, np.ndarray) and action.shape == () and np.issubdtype(action.dtype, np.integer)
                )
            ):
                raise TypeError(f"action must be an integer in {{0, 1, 2}}, got {action!r}")
            a = int(action)
            if a not in (FORWARD, LEFT, RIGHT):
                raise ValueError(f"action must be 0 (forward), 1 (turn left) or 2 (turn right), got {a}")
            return (cfg.step_m, 0.0) if a == FORWARD else (0.0, cfg.turn_rad if a == LEFT else -cfg.turn_rad)
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be two finite numbers in [-1, 1] (linear, angular), got {action!r}")
        if np.any(np.abs(a) > 1.0 + 1e-6):
            raise ValueError(f"action must lie in [-1, 1]^2, got {a.tolist()}")
        a = np.clip(a, -1.0, 1.0)  # float32 rounding at the bounds
        v = cfg.v_min_mps + 0.5 * (a[0] + 1.0) * (cfg.v_max_mps - cfg.v_min_mps)
        return float(v * cfg.dt_s), float(a[1] * cfg.omega_max_radps * cfg.dt_s)

    def _scan(self) -> float:
        """One scan at the current pose; return the entropy it removed (bits, whole map)."""
        cfg = self.config
        sim = cfg.sim
        first_hit = cast_ranges(self.map.occupied, self.grid, self.pose, self.angles_rad, sim.z_max_m)
        self.readings_m = sim.sample(first_hit, self.np_random)
        update = update_scan_cells(
            self.grid, self.pose, self.angles_rad, self.readings_m, cfg.sensor, cfg.ism, **cfg.ism_options
        )
        self.observed.ravel()[update.flat_cells] = True
        self.last_scan_cells = update.flat_cells
        self.entropy_bits += update.entropy_change_bits
        return -update.entropy_change_bits

    def _metrics(self) -> MapMetrics:
        return map_metrics(
            self.grid.prob,
            self.map.occupied,
            self.observed,
            self._region_idx,
            self._free_idx,
            self.config.free_threshold,
        )

    def _obs(self) -> dict[str, np.ndarray]:
        x, y, th = self.pose
        return {
            "map": self.grid.prob.astype(np.float32)[None],
            "pose": np.array([x, y, math.cos(th), math.sin(th)], dtype=np.float32),
        }

    def _info(self, removed: float, collided: bool, m: MapMetrics) -> dict[str, Any]:
        return {
            "entropy_bits": float(self.entropy_bits),
            "entropy_removed_bits": float(removed),
            "region_entropy_bits": m.region_entropy_bits,
            "coverage": m.coverage,
            "brier": m.brier,
            "log_loss_bits": m.log_loss_bits,
            "collided": bool(collided),
            "collisions": self.collisions,
            "path_length_m": self.path_length_m,
            "steps": self.steps,
            "map_name": self.map.name,
        }

    def _ray_ends(self) -> np.ndarray:
        x, y, th = self.pose
        z_max = self.config.sim.z_max_m
        r = np.minimum(np.nan_to_num(self.readings_m, nan=z_max), z_max)
        a = th + self.angles_rad
        return np.stack([x + r * np.cos(a), y + r * np.sin(a)], axis=1)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_viewer"] = None  # a window does not travel
        return state
