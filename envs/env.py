"""The active-mapping environment: a disk robot with a range sensor, mapping with the exact ISM."""

from __future__ import annotations

import copy
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np

from envs.config import EnvConfig
from envs.core.episodes import EpisodeSource, decode_actions, observation_arrays, render_frame, slot_info
from envs.core.state import EpisodeState
from envs.core.step import SCAN_ONLY, STEP, Workspace, make_spec, run_step
from envs.maps import GridMap, ReachableRegion
from envs.render import HumanViewer
from ism import BeamModel, OccupancyGrid
from ism.batch import method_kernel_args
from ism.sampling import pcg64_state, set_pcg64_state

__all__ = ["ActiveMappingEnv"]

#: gymnasium's own ``np_random`` property, which ours wraps.
_ENV_NP_RANDOM: property = gym.Env.__dict__["np_random"]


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
        self.episodes = EpisodeSource(cfg)
        self.folder = self.episodes.folder
        self.map_shape = self.episodes.map_shape
        self.origin_m = self.episodes.origin_m
        self.resolution_m = self.episodes.resolution_m
        self.observation_space, self.action_space = self.episodes.spaces()
        self.angles_rad = cfg.sim.angles()
        code, mparams = method_kernel_args(cfg.ism, self.resolution_m, **cfg.ism_options)
        self._spec = make_spec(cfg, code, mparams)
        self._work = Workspace(1, self.angles_rad.size)
        self._mode = np.zeros(1, dtype=np.int64)
        # The three discrete moves, decoded once by the vector env's decoder.
        self._moves = decode_actions(cfg, np.arange(3), 3) if not cfg.continuous else (np.zeros(0),) * 2
        #: The episode state, a batch of one slot (:class:`envs.core.state.EpisodeState`); built by reset.
        self.state: EpisodeState | None = None
        #: The belief, an :class:`ism.OccupancyGrid` whose ``prob`` is a view of the state's.
        self.grid: OccupancyGrid | None = None
        self._rng_lent = True
        self._viewer: HumanViewer | None = None
        # The robot's path for the rendered frames, kept only when there are frames to draw.
        self._trail: list[tuple[float, float]] = []

    # ------------------------------------------------------------ random state
    # The readings are drawn inside the step kernel from the PCG64 state in ``state.rng``; the
    # Generator ``np_random`` shares that stream. It is brought up to date whenever it is handed
    # out, and read back before the next step, so draws made from it are seen by the env.
    @property
    def np_random(self) -> np.random.Generator:
        """The env's random generator (gymnasium's), in step with the stream the readings use."""
        gen = _ENV_NP_RANDOM.__get__(self)
        if self.state is not None and not self._rng_lent:
            set_pcg64_state(gen, self.state.rng[0])
        self._rng_lent = True
        return gen

    @np_random.setter
    def np_random(self, value: np.random.Generator) -> None:
        pcg64_state(value)  # refuses anything but a PCG64 Generator, naming it
        _ENV_NP_RANDOM.__set__(self, value)
        self._rng_lent = True

    def _take_rng(self) -> None:
        """Read the Generator's state back into the episode state if it was handed out."""
        if self._rng_lent:
            self._st.rng[0] = pcg64_state(_ENV_NP_RANDOM.__get__(self))
            self._rng_lent = False

    # ----------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Draw a map and a start (from ``np_random``), clear the belief, take the first scan.

        A rejected reset (bad options, a start inside an obstacle) leaves the env as it was,
        random state included.
        """
        options = self.episodes.check_options(options)
        if self._np_random is not None:
            self.np_random  # noqa: B018  (brings the Generator up to date with the stream)
        saved = (self._np_random, self._np_random_seed)
        if saved[0] is not None:
            saved = (copy.deepcopy(saved[0]), saved[1])
        super().reset(seed=seed)
        try:
            grid_map, start, region = self.episodes.draw(_ENV_NP_RANDOM.__get__(self), options)
        except Exception:
            self._np_random, self._np_random_seed = saved
            raise
        cfg = self.config
        if self.state is None:
            self.state = EpisodeState.empty(
                1,
                self.map_shape,
                self.resolution_m,
                self.origin_m,
                self.angles_rad.size,
                cfg.prior,
                cfg.p_min,
                cfg.p_max,
            )
            self.grid = self.state.grids.grid(0)
        self.state.load_episode(0, grid_map, start, region, cfg.prior, cfg.free_threshold)
        self._rng_lent = True  # the draws above advanced the Generator
        self._advance(SCAN_ONLY, np.zeros(1), np.zeros(1))
        if self.render_mode is not None:
            self._trail = [(float(self.state.pose[0, 0]), float(self.state.pose[0, 1]))]
        info = self._info()
        if self.render_mode == "human":
            self.render()
        return self._obs(), info

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        """Move, scan, update the belief; return ``(obs, reward, terminated, truncated, info)``."""
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        distance, turn = self._decode(action)
        self._advance(STEP, distance, turn)
        if self.render_mode is not None:
            self._trail.append((float(self.state.pose[0, 0]), float(self.state.pose[0, 1])))
        w = self._work
        if self.render_mode == "human":
            self.render()
        return self._obs(), float(w.reward[0]), bool(w.terminated[0]), bool(w.truncated[0]), self._info()

    def _advance(self, mode: int, distance_m: np.ndarray, turn_rad: np.ndarray) -> None:
        """One call of the step kernel on this env's slot (:func:`envs.core.step.run_step`)."""
        self._take_rng()
        self._mode[0] = mode
        run_step(self._st, self._spec, self._work, self._mode, distance_m, turn_rad, False, self.config.ism)

    def render(self) -> np.ndarray | None:
        """``"rgb_array"``: an RGB frame (belief, robot, last rays, truth beside); ``"human"``: a window."""
        if self.render_mode is None:
            gym.logger.warn("render() was called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.state is None:
            raise RuntimeError("call reset() before render()")
        frame = render_frame(self.state, 0, self.config, np.asarray(self._trail))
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

    def simulate_with(self, sensor: BeamModel) -> None:
        """Draw the readings from ``sensor`` from the next step on; the belief's update keeps
        ``config.sensor``. ``config.sim_sensor`` becomes ``sensor`` (a later ``reset`` keeps it).

        The rollout teacher's noise-free rollouts use it on their copies of an env
        (:meth:`ism.BeamModel.noiseless`, :mod:`agents.views_teacher`).

        :param sensor: a beam model with the same rays (count and field of view) and ``z_max_m`` as
            the current simulation sensor, so the truth cast and the observation are unchanged.
        """
        if not isinstance(sensor, BeamModel):
            raise TypeError(f"sensor must be an ism.BeamModel, got {type(sensor).__name__}")
        sim = self.config.sim
        if (sensor.n_rays, sensor.fov_rad, sensor.z_max_m) != (sim.n_rays, sim.fov_rad, sim.z_max_m):
            raise ValueError(
                "sensor must cast the simulation sensor's rays to its range: n_rays, fov_rad, z_max_m = "
                f"{(sim.n_rays, sim.fov_rad, sim.z_max_m)}, got {(sensor.n_rays, sensor.fov_rad, sensor.z_max_m)}"
            )
        self.config = replace(self.config, sim_sensor=sensor)
        self._spec = make_spec(self.config, self._spec.method_code, self._spec.method_params)

    # ------------------------------------------------------------- internals
    def _decode(self, action: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(distance_m, turn_rad)`` of one action, as arrays of one (:func:`envs.core.episodes.decode_actions`)."""
        if not self.config.continuous:
            if (
                isinstance(action, (bool, np.bool_))
                or not isinstance(action, (int, np.integer))
                and not (
                    isinstance(action, np.ndarray) and action.shape == () and np.issubdtype(action.dtype, np.integer)
                )
            ):
                raise TypeError(f"action must be an integer in {{0, 1, 2}}, got {action!r}")
            if not 0 <= action <= 2:
                raise ValueError(f"action must be 0 (forward), 1 (turn left) or 2 (turn right), got {int(action)}")
            i = int(action)
            forward, turns = self._moves
            return forward[i : i + 1], turns[i : i + 1]
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,):
            raise ValueError(f"action must be two finite numbers in [-1, 1] (linear, angular), got {action!r}")
        return decode_actions(self.config, a[None], 1)

    def _motion(self, action: Any) -> tuple[float, float]:
        """``(distance_m, turn_rad)`` of one action."""
        distance, turn = self._decode(action)
        return float(distance[0]), float(turn[0])

    def _obs(self) -> dict[str, np.ndarray]:
        obs = observation_arrays(self._st, self.map_shape)
        return {"map": obs["map"][0], "pose": obs["pose"][0]}

    def _info(self) -> dict[str, Any]:
        """The info of the last kernel call (:func:`envs.core.episodes.slot_info`)."""
        return slot_info(self._st, self._work, 0)

    # ------------------------------------------------- the episode state, by name
    @property
    def _st(self) -> EpisodeState:
        if self.state is None:
            raise RuntimeError("call reset() first: the env has no episode yet")
        return self.state

    @property
    def pose(self) -> tuple[float, float, float]:
        """The robot's ``(x_m, y_m, heading_rad)``."""
        x, y, th = self._st.pose[0]
        return float(x), float(y), float(th)

    @property
    def map(self) -> GridMap:
        """The episode's ground truth."""
        return self._st.maps[0]

    @property
    def region(self) -> ReachableRegion:
        """What the robot can reach from its start (:class:`envs.maps.ReachableRegion`)."""
        return self._st.regions[0]

    @property
    def observed(self) -> np.ndarray:
        """Bool ``(rows, cols)``: cells some scan of the episode has updated (a view)."""
        return self._st.observed[0].reshape(self.map_shape)

    @property
    def steps(self) -> int:
        """Steps taken in this episode."""
        return int(self._st.steps[0])

    @property
    def collisions(self) -> int:
        """Blocked moves in this episode."""
        return int(self._st.collisions[0])

    @property
    def path_length_m(self) -> float:
        """Distance driven in this episode."""
        return float(self._st.path_length_m[0])

    @property
    def entropy_bits(self) -> float:
        """The whole map's entropy."""
        return float(self._st.entropy_bits[0])

    @property
    def prior_region_entropy_bits(self) -> float:
        """The region's entropy before the first scan."""
        return float(self._st.prior_region_entropy_bits[0])

    @property
    def readings_m(self) -> np.ndarray:
        """The last scan's readings as sampled (a max reading is ``z_max``)."""
        return self._st.readings_m[0]

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_viewer"] = None  # a window does not travel
        state["grid"] = None  # a view of the episode state: made again from it
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if self.state is not None:
            self.grid = self.state.grids.grid(0)
