"""Active mapping in 3-D: a ground robot with a tilting depth camera, or a drone, in a world of
voxels, mapped by the exact ISM (:func:`ism.update_scan3d`).

:class:`Explore3DEnv` is a Gymnasium env (``exactmap/Explore3D-v0``, ``exactmap/ExploreDrone-v0``):

- **World**: a seeded indoor world at every reset (:func:`envs.worlds3d.generate_world3d`: rooms of
  their own heights, doors with lintels, tables, desks and shelves), or one world from a file
  (``world_path``, any file :func:`envs.loaders3d.load_world` reads, its options in ``world_kwargs``).
- **Platform** ``"ground"``: a cylinder of ``robot_radius_m`` standing on the floor (the world's
  lowest, and it keeps to that height), up to ``robot_height_m``, its camera at
  ``camera_height_m``, which tilts (pitch in ``[-max_tilt_rad,
  max_tilt_rad]``, positive down). Discrete actions: 0 forward ``step_m``, 1 turn left, 2 turn
  right (``turn_rad``), 3 tilt up, 4 tilt down (``tilt_rad``); continuous ``[v, omega, tilt rate]``
  in ``[-1, 1]^3`` for ``dt_s``.
- **Platform** ``"drone"``: a sphere of ``robot_radius_m`` at any height, the camera level.
  Discrete: 0 forward, 1 left, 2 right, 3 up, 4 down (``climb_m``); continuous ``[v, omega, climb
  rate]``.
- **Collisions** with the voxel truth: a move whose body, swept along it in steps of a quarter
  voxel, would overlap a solid voxel (or leave the world) is not made; the pose stays, the step
  counts a collision and pays ``collision_penalty``.
- **Observation**: ``{"map": float32 (layers, rows, cols), "pose": float32 (x, y, z, cos yaw, sin
  yaw, pitch)}``. **Reward**: the map's entropy removed by the step's depth image, in bits, times
  ``reward_scale``, minus the collision penalty.
- **Region** (coverage and termination): the free voxels the robot's start connects to (faces
  touching) and the solid voxels bordering them. ``info["coverage"]`` is the fraction of it some
  image has updated; the episode terminates at ``coverage_goal`` and truncates after ``max_steps``.
  The info holds the region's entropy, the belief's Brier score over it and its log-loss over the
  region's observed voxels (against the truth), as the 2-D env's does.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numba import njit
from scipy import ndimage

from envs.loaders3d import load_world
from envs.step3d import image_scratch, image_slot
from envs.worlds3d import VoxelWorld, generate_world3d
from ism import DepthCamera, OccupancyGrid3D, density_prior, kinect_depth
from ism._checks import check_finite_scalar, check_fraction, check_positive_int
from ism.batch import method_kernel_args
from ism.sampling import pcg64_state, set_pcg64_state
from ism.scan3d import METHODS3D

__all__ = ["PLATFORMS", "Explore3DConfig", "Explore3DEnv", "body_hits"]

PLATFORMS = ("ground", "drone")


@dataclass(frozen=True)
class Explore3DConfig:
    """The settings of :class:`Explore3DEnv` (the module's docstring says what each does).

    :param platform: ``"ground"`` or ``"drone"``.
    :param world_path: a world file, or None for a generated world at every reset.
    :param world_kwargs: the loader's options (``resolution_m``, ``height_m``, ...) with a file, or
        :func:`envs.worlds3d.generate_world3d`'s (``shape``, ``heights_m``, ...) without.
    :param resolution_m: the generated worlds' voxel side.
    :param camera_width: depth image columns.
    :param camera_height: depth image rows.
    :param max_range_m: the camera's maximum range (the Kinect's optics and noise otherwise).
    :param prior: every voxel's prior; None: the first author's obstacle density at the voxel side.
    :param method: the update (:data:`ism.METHODS3D`).
    """

    platform: str = "ground"
    world_path: str | None = None
    world_kwargs: dict[str, Any] = field(default_factory=dict)
    resolution_m: float = 0.1
    camera_width: int = 32
    camera_height: int = 24
    max_range_m: float = 4.0
    prior: float | None = None
    method: str = "exact"
    robot_radius_m: float = 0.2
    robot_height_m: float = 0.6
    camera_height_m: float = 0.5
    drone_start_height_m: float = 1.0
    step_m: float = 0.2
    turn_rad: float = math.pi / 6
    tilt_rad: float = math.pi / 12
    max_tilt_rad: float = math.pi / 3
    climb_m: float = 0.2
    continuous: bool = False
    dt_s: float = 0.5
    v_max_mps: float = 0.4
    omega_max_radps: float = math.pi / 3
    tilt_rate_max_radps: float = math.pi / 6
    climb_rate_max_mps: float = 0.4
    max_steps: int = 400
    reward_scale: float = 0.01
    collision_penalty: float = 0.1
    coverage_goal: float = 0.9

    def __post_init__(self) -> None:
        if self.platform not in PLATFORMS:
            raise ValueError(f"platform must be one of {PLATFORMS}, got {self.platform!r}")
        if self.method not in METHODS3D:
            raise ValueError(f"method must be one of {sorted(METHODS3D)}, got {self.method!r}")
        if not isinstance(self.world_kwargs, dict):
            raise ValueError(f"world_kwargs must be a dict of the world's options, got {self.world_kwargs!r}")
        for name in ("resolution_m", "max_range_m", "robot_radius_m", "robot_height_m", "camera_height_m",
                     "drone_start_height_m", "step_m", "climb_m", "dt_s", "v_max_mps", "max_tilt_rad"):  # fmt: skip
            check_finite_scalar(getattr(self, name), name, positive=True)
        for name in ("turn_rad", "tilt_rad", "omega_max_radps", "tilt_rate_max_radps", "climb_rate_max_mps",
                     "reward_scale", "collision_penalty"):  # fmt: skip
            check_finite_scalar(getattr(self, name), name, nonnegative=True)
        check_positive_int(self.camera_width, "camera_width")
        check_positive_int(self.camera_height, "camera_height")
        check_positive_int(self.max_steps, "max_steps")
        check_fraction(self.coverage_goal, "coverage_goal", open_low=True)
        if self.prior is not None:
            check_fraction(self.prior, "prior", open_low=True, open_high=True)
        if not self.camera_height_m < self.robot_height_m:
            raise ValueError(
                f"camera_height_m must be below robot_height_m {self.robot_height_m}, got {self.camera_height_m}"
            )
        if not isinstance(self.continuous, bool):
            raise ValueError(f"continuous must be True or False, got {self.continuous!r}")


@njit(cache=True)
def body_hits(
    occupied: np.ndarray,
    origin: np.ndarray,
    res: float,
    x: float,
    y: float,
    z_lo: float,
    z_hi: float,
    radius: float,
    sphere: bool,
) -> bool:
    """Whether a body overlaps a solid voxel of ``occupied`` (bool ``(layers, rows, cols)``) or
    leaves the world: a vertical cylinder of ``radius`` about ``(x, y)`` from ``z_lo`` to ``z_hi``,
    or with ``sphere`` the ball of ``radius`` about ``(x, y, z_lo)``. A body that only touches a
    voxel does not overlap it."""
    layers, rows, cols = occupied.shape
    ox, oy, oz = origin[0], origin[1], origin[2]
    top = z_lo + radius if sphere else z_hi
    bottom = z_lo - radius if sphere else z_lo
    if (x - radius < ox or y - radius < oy or bottom < oz or x + radius > ox + cols * res
            or y + radius > oy + rows * res or top > oz + layers * res):  # fmt: skip
        return True
    c0, c1 = int(math.floor((x - radius - ox) / res)), int(math.floor((x + radius - ox) / res))
    r0, r1 = int(math.floor((y - radius - oy) / res)), int(math.floor((y + radius - oy) / res))
    k0, k1 = int(math.floor((bottom - oz) / res)), int(math.floor((top - oz) / res))
    for k in range(max(k0, 0), min(k1, layers - 1) + 1):
        vz0 = oz + k * res
        dz = 0.0
        if sphere:
            dz = max(vz0 - z_lo, 0.0, z_lo - (vz0 + res))
        elif not (vz0 < z_hi and vz0 + res > z_lo):
            continue
        for r in range(max(r0, 0), min(r1, rows - 1) + 1):
            vy0 = oy + r * res
            dy = max(vy0 - y, 0.0, y - (vy0 + res))
            for c in range(max(c0, 0), min(c1, cols - 1) + 1):
                if not occupied[k, r, c]:
                    continue
                vx0 = ox + c * res
                dx = max(vx0 - x, 0.0, x - (vx0 + res))
                if dx * dx + dy * dy + dz * dz < radius * radius:
                    return True
    return False


def _scores(p: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each voxel's entropy (bits), squared error and log-loss (bits) of belief ``p`` against ``truth``."""
    q = 1.0 - p
    h = -(p * np.log2(p) + q * np.log2(q))
    return h, (p - truth) ** 2, -np.log2(np.where(truth, p, q))


def _prior(config: Explore3DConfig, resolution_m: float) -> float:
    return config.prior if config.prior is not None else density_prior(resolution_m)


class Explore3DEnv(gym.Env):
    """Active mapping in a world of voxels (the module's docstring; the settings are
    :class:`Explore3DConfig`'s, given as keywords)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, render_mode: str | None = None, **settings: Any) -> None:
        self.config = Explore3DConfig(**settings)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        cfg = self.config
        self._file_world = None if cfg.world_path is None else load_world(cfg.world_path, **cfg.world_kwargs)
        shape, extent = self._world_geometry()
        self.camera: DepthCamera = kinect_depth(cfg.camera_width, cfg.camera_height, max_range_m=cfg.max_range_m)
        n_actions = 5
        self.action_space: spaces.Space = (
            spaces.Box(-1.0, 1.0, (3,), np.float32) if cfg.continuous else spaces.Discrete(n_actions)
        )
        x0, x1, y0, y1, z0, z1 = extent
        low = np.array([x0, y0, z0, -1.0, -1.0, -math.pi / 2], dtype=np.float32)
        high = np.array([x1, y1, z1, 1.0, 1.0, math.pi / 2], dtype=np.float32)
        self.observation_space = spaces.Dict(
            {"map": spaces.Box(0.0, 1.0, shape, np.float32), "pose": spaces.Box(low, high, dtype=np.float32)}
        )
        self.world: VoxelWorld | None = None
        self.grid: OccupancyGrid3D | None = None
        #: The height of the floor the robot started on (the ground robot stands on it).
        self.floor_z = 0.0
        self._scratch: tuple[np.ndarray, ...] | None = None

    @classmethod
    def like(cls, other: Explore3DEnv) -> Explore3DEnv:
        """A new env of ``other``'s settings, sharing its file world (read, never written) and
        camera, with its own spaces and random stream, not yet reset (the batch's slots)."""
        env = cls.__new__(cls)
        env.config, env.render_mode, env._file_world, env.camera = other.config, None, other._file_world, other.camera
        env.action_space = copy.deepcopy(other.action_space)
        env.observation_space = copy.deepcopy(other.observation_space)
        env.world, env.grid, env.floor_z, env._scratch = None, None, 0.0, None
        return env

    def world_geometry(self) -> dict[str, Any]:
        """Where the worlds come from and their geometry, as a run records them (``source``
        ``"generator"`` with its options, or ``"world_path"`` with the file; ``shape`` (layers,
        rows, cols), ``resolution_m``, ``origin_m``)."""
        cfg = self.config
        if self._file_world is not None:
            world = self._file_world
            entry: dict[str, Any] = {"source": "world_path", "path": str(cfg.world_path)}
        else:
            world = generate_world3d(np.random.default_rng(0), resolution_m=cfg.resolution_m, **cfg.world_kwargs)
            entry = {"source": "generator", "generator": "envs.worlds3d.generate_world3d",
                     "world_kwargs": dict(cfg.world_kwargs)}  # fmt: skip
        return {**entry, "shape": list(world.shape), "resolution_m": float(world.resolution_m),
                "origin_m": [float(v) for v in world.origin_m]}  # fmt: skip

    def describe_worlds(self) -> str:
        """One line: the worlds' source and geometry (:meth:`world_geometry`)."""
        g = self.world_geometry()
        options = f" ({g['world_kwargs']})" if g.get("world_kwargs") else ""
        source = g["path"] if g["source"] == "world_path" else f"a generated world per reset{options}"
        layers, rows, cols = g["shape"]
        return f"{source}, {layers} x {rows} x {cols} voxels of {g['resolution_m']} m"

    def _world_geometry(self) -> tuple[tuple[int, int, int], tuple[float, ...]]:
        """The observation's shape and the world's extent: the file's, or the generator's for its settings."""
        if self._file_world is not None:
            return self._file_world.shape, self._file_world.extent_m
        sample = generate_world3d(
            np.random.default_rng(0), resolution_m=self.config.resolution_m, **self.config.world_kwargs
        )  # fmt: skip  (every seed makes this shape)
        return sample.shape, sample.extent_m

    # ------------------------------------------------------------------ the API
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """A new episode: a world (generated from the env's stream, or the file's), a seeded start,
        the map at its prior and the first depth image. No reset options are taken."""
        super().reset(seed=seed)
        if options:
            raise ValueError(f"options are not taken by {type(self).__name__}, got {sorted(options)}")
        cfg = self.config
        world = self._file_world or generate_world3d(self.np_random, resolution_m=cfg.resolution_m,
                                                     **cfg.world_kwargs)  # fmt: skip
        self.world = world
        self.grid = world.blank_grid(_prior(cfg, world.resolution_m))
        x, y, z = self._draw_start(world)
        self.pose = np.array([x, y, z, float(self.np_random.uniform(-math.pi, math.pi)), 0.0])  # x y z yaw pitch
        self.region = self._region(world, (x, y, z))
        self._region_flat = self.region.reshape(-1)
        self._region_size = int(self.region.sum())
        self.observed = np.zeros(world.occupied.size, dtype=bool)
        self._covered = 0
        self._start_metrics(world)
        self._start_image()
        self.steps = self.collisions = 0
        self.path_length_m = 0.0
        self.trail = [self.pose[:3].copy()]
        removed = self._scan()
        return self._obs(), self._info(removed, collided=False)

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        """Move (or be stopped by the truth), take a depth image, fuse it; the observation, the
        reward, whether the coverage goal is met, whether the budget is spent, and the info."""
        if self.grid is None:
            raise RuntimeError("call reset() before step()")
        moved, collided = self._move(action)
        removed = self._scan()
        return self._obs(), *self._finish_step(moved, collided, removed)

    def _finish_step(self, moved: float, collided: bool, removed: float) -> tuple[float, bool, bool, dict]:
        """A step's counters, after its move and its image: the reward, terminated, truncated and the info."""
        cfg = self.config
        self.steps += 1
        self.collisions += int(collided)
        self.path_length_m += moved
        self.trail.append(self.pose[:3].copy())
        reward = cfg.reward_scale * removed - (cfg.collision_penalty if collided else 0.0)
        info = self._info(removed, collided)
        terminated = info["coverage"] >= cfg.coverage_goal
        truncated = not terminated and self.steps >= cfg.max_steps
        return float(reward), bool(terminated), bool(truncated), info

    def render(self) -> np.ndarray | None:
        """The belief's top-down projection (from the floor to 1.8 m above it) and a slice at the
        camera's height, the path on both (:func:`envs.render3d.voxel_views_rgb`)."""
        if self.render_mode is None:
            gym.logger.warn("render() was called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self.grid is None:
            raise RuntimeError("call reset() before render()")
        from envs.render3d import voxel_views_rgb  # deferred: frames are drawn on demand

        # The projection takes the furniture's heights, from the floor to 1.8 m above it: the
        # ceilings (2.2 m and up in the generated worlds) would hide the rooms under them.
        top = min(self.floor_z + 1.8, self.grid.extent_m[5] - 0.5 * self.grid.resolution_m)
        return voxel_views_rgb(self.grid, self.prior, heights_m=(float(self.pose[2]),),
                               band_m=(self.floor_z + 0.5 * self.grid.resolution_m, top),
                               path_xyz=np.asarray(self.trail))  # fmt: skip

    # -------------------------------------------------------------- internals
    @property
    def prior(self) -> float:
        """Every voxel's prior (the setting, or the first author's obstacle density at the voxel side)."""
        assert self.world is not None
        return _prior(self.config, self.world.resolution_m)

    def body_layers(self, pose: np.ndarray) -> slice:
        """The layers of the map the body spans at ``pose`` (the observation's, or the env's):
        the ground robot's from its floor to its height, the drone's its altitude +- its radius.
        The planners and the 2.5-D crop navigate on them."""
        cfg, grid = self.config, self.grid
        assert grid is not None
        if cfg.platform == "ground":
            lo, hi = self.floor_z, self.floor_z + cfg.robot_height_m
        else:
            lo, hi = float(pose[2]) - cfg.robot_radius_m, float(pose[2]) + cfg.robot_radius_m
        oz, res = grid.origin_m[2], grid.resolution_m
        # 1e-9: a body reaching a voxel's boundary exactly does not enter the voxel.
        return slice(max(0, math.floor((lo - oz) / res + 1e-9)), max(1, math.ceil((hi - oz) / res - 1e-9)))

    def _body(self, x: float, y: float, z: float) -> bool:
        """Whether the body with its camera at ``(x, y, z)`` overlaps the truth (the ground robot's
        from the floor it stands on, kept as a number: ``z`` minus the camera's height could round
        below the floor's top and touch it)."""
        cfg = self.config
        if cfg.platform == "drone":
            return bool(body_hits(self._occ, self._origin, self._res, x, y, z, z, cfg.robot_radius_m, True))
        return bool(body_hits(self._occ, self._origin, self._res, x, y, self.floor_z,
                              self.floor_z + cfg.robot_height_m, cfg.robot_radius_m, False))  # fmt: skip

    def _draw_start(self, world: VoxelWorld) -> tuple[float, float, float]:
        """A seeded start where the body fits: on the floor (the first free layer over a solid one)
        for the ground robot, at ``drone_start_height_m`` above it for the drone."""
        cfg = self.config
        res = world.resolution_m
        occ = world.occupied
        # The floor: the lowest free voxels on solid ones in the world (not a table's or a shelf's top).
        standing = ~occ[1:] & occ[:-1]
        has_floor = standing.any(axis=0)
        lowest = np.where(has_floor, np.argmax(standing, axis=0), occ.shape[0])
        rows, cols = np.nonzero(lowest == lowest.min())
        layers = lowest[rows, cols]
        if layers.size == 0 or not has_floor.any():
            raise ValueError(f"world {world.name!r} has no floor to start on")
        order = self.np_random.permutation(layers.size)
        ox, oy, oz = world.origin_m
        self._occ, self._origin, self._res = occ, np.asarray(world.origin_m, dtype=np.float64), res
        for i in order[:2000]:
            x, y = ox + (cols[i] + 0.5) * res, oy + (rows[i] + 0.5) * res
            self.floor_z = oz + (layers[i] + 1) * res
            z = self.floor_z + (cfg.drone_start_height_m if cfg.platform == "drone" else cfg.camera_height_m)
            if not self._body(x, y, z):
                return float(x), float(y), float(z)
        raise ValueError(f"the robot (radius {cfg.robot_radius_m} m) fits nowhere in world {world.name!r}")

    def _region(self, world: VoxelWorld, start: tuple[float, float, float]) -> np.ndarray:
        free = ~world.occupied
        labels, _ = ndimage.label(free)  # faces touching
        assert self.grid is not None  # the world's own geometry
        layer, row, col = (int(v) for v in self.grid.world_to_voxel(*start))
        reach = labels == labels[layer, row, col]
        border = ndimage.binary_dilation(reach) & world.occupied
        return reach | border

    def _move(self, action: Any) -> tuple[float, bool]:
        """Apply ``action``; return the distance moved and whether the move was blocked."""
        cfg = self.config
        x, y, z, yaw, pitch = self.pose
        ground = cfg.platform == "ground"
        if cfg.continuous:
            a = np.asarray(action, dtype=np.float64).reshape(-1)
            if a.shape != (3,) or not np.all(np.isfinite(a)):
                raise ValueError(f"action must be three finite numbers in [-1, 1], got {action!r}")
            a = np.clip(a, -1.0, 1.0)
            forward = a[0] * cfg.v_max_mps * cfg.dt_s
            turn = a[1] * cfg.omega_max_radps * cfg.dt_s
            up = a[2] * (cfg.tilt_rate_max_radps if ground else cfg.climb_rate_max_mps) * cfg.dt_s
        else:
            if not self.action_space.contains(action):
                raise ValueError(f"action must be an integer in [0, 5), got {action!r}")
            act = int(action)
            forward = cfg.step_m if act == 0 else 0.0
            turn = cfg.turn_rad if act == 1 else (-cfg.turn_rad if act == 2 else 0.0)
            up = (1.0 if act == 3 else -1.0 if act == 4 else 0.0) * (cfg.tilt_rad if ground else cfg.climb_m)
        yaw = (yaw + turn + math.pi) % (2.0 * math.pi) - math.pi
        # "Up" tilts the ground robot's camera up (a negative pitch) or lifts the drone.
        dz = 0.0 if ground else up
        if ground:
            pitch = float(np.clip(pitch - up, -cfg.max_tilt_rad, cfg.max_tilt_rad))
        nx, ny, nz = x + forward * math.cos(yaw), y + forward * math.sin(yaw), z + dz
        distance = math.sqrt((nx - x) ** 2 + (ny - y) ** 2 + dz * dz)
        assert self.world is not None
        samples = max(1, math.ceil(distance / (self.world.resolution_m / 4.0)))
        if distance > 0.0:
            for s in range(1, samples + 1):
                t = s / samples
                if self._body(x + t * (nx - x), y + t * (ny - y), z + t * dz):
                    self.pose = np.array([x, y, z, yaw, pitch])
                    return 0.0, True
        self.pose = np.array([nx, ny, nz, yaw, pitch])
        return distance, False

    def _scan(self) -> float:
        """One depth image from the pose into the map (:func:`envs.step3d.image_slot`); the
        entropy it removed, in bits."""
        self._aim(self._camera_xyz, self._directions)
        state = pcg64_state(self.np_random)
        image_slot(self._truth_flat, self.grid_flat, *self._image_args(), state, *self._image_tail(),
                   self._region_flat, self.observed, self._view, self._image_out)  # fmt: skip
        set_pcg64_state(self.np_random, state)
        return self._account(self._image_out)

    def _aim(self, camera_xyz: np.ndarray, directions: np.ndarray) -> None:
        """The camera's position and its pixels' rays in the world at the pose, into the arrays."""
        x, y, z, yaw, pitch = self.pose
        camera_xyz[:] = (x, y, z)  # the pose's position is the camera's
        self.camera.directions((x, y, z, 0.0, pitch, yaw), out=directions)

    def _image_args(self) -> tuple:
        """The image kernel's arguments from the geometry to the no-return code."""
        return (self._geometry, self._camera_xyz, self._directions, self._sensor_params, self._sample_params,
                self._no_return)  # fmt: skip

    def _image_tail(self) -> tuple:
        """The image kernel's arguments after the random state, to the rays' scratch."""
        return self._code, self._mparams, self._clamps, self._scratch, self._rays

    def _account(self, out: np.ndarray) -> float:
        """Add an image's region changes (:data:`envs.step3d.IMAGE_OUTPUTS`); the entropy it removed."""
        self._region_h += out[1]
        self._region_sq += out[2]
        self._region_ll += out[3]
        self._covered += int(out[4])
        return -float(out[0])

    def _start_image(self) -> None:
        """The image kernel's fixed inputs for this episode's grid."""
        grid, beam = self.grid, self.camera.beam
        assert grid is not None
        self.grid_flat = grid.prob.reshape(-1)
        self._view = self.grid_flat.astype(np.float32)  # the observation's belief, kept by each image
        self._geometry = grid.geometry()
        self._sensor_params, self._sample_params = beam.kernel_params(), beam.sample_params()
        self._no_return = math.nan if beam.no_return is None else float(beam.no_return)
        self._code, self._mparams = method_kernel_args(self.config.method, grid.resolution_m)
        self._clamps = np.array([grid.p_min, grid.p_max, grid.outside_prior])
        if self._scratch is None or self._scratch[-1].size != grid.prob.size:
            self._scratch = image_scratch(self.config.method, grid.prob.size)  # back at its fills after each image
        n = self.camera.n_rays
        self._rays = tuple(np.empty(n) for _ in range(4))  # first hits, two uniforms each, readings
        self._camera_xyz = np.empty(3)
        self._directions = np.empty((n, 3))
        self._image_out = np.empty(5)

    def _start_metrics(self, world: VoxelWorld) -> None:
        """The region's entropy, Brier score and log-loss at the prior; each image adds its changes
        over the voxels it touched (:func:`envs.step3d.track_scan`)."""
        assert self.grid is not None
        self._truth_flat = world.occupied.reshape(-1)
        p = self.grid.prob.reshape(-1)
        region = self._region_flat
        h, sq, _ = _scores(p[region], self._truth_flat[region])
        self._region_h = float(h.sum())
        self.prior_region_entropy_bits = self._region_h
        self._region_sq = float(sq.sum())
        self._region_ll = 0.0  # over the region's observed voxels: none yet

    def _obs(self) -> dict[str, np.ndarray]:
        assert self.grid is not None
        return {"map": self._view.reshape(self.grid.prob.shape).copy(), "pose": self._obs_pose()}

    def _obs_pose(self) -> np.ndarray:
        x, y, z, yaw, pitch = self.pose
        return np.array([x, y, z, math.cos(yaw), math.sin(yaw), pitch], dtype=np.float32)

    def _info(self, removed: float, collided: bool) -> dict[str, Any]:
        assert self.grid is not None
        return {
            "coverage": self._covered / max(1, self._region_size),
            "region_entropy_bits": max(0.0, self._region_h),
            "brier": self._region_sq / max(1, self._region_size),
            "log_loss_bits": self._region_ll / max(1, self._covered),
            "entropy_removed_bits": float(removed),
            "collided": bool(collided),
            "collisions": self.collisions,
            "steps": self.steps,
            "path_length_m": float(self.path_length_m),
            "region_voxels": self._region_size,
        }
