"""The active-mapping environment: a disk robot with a range sensor, mapping with the exact ISM.

:class:`ActiveMappingEnv` is a gymnasium shell over a :class:`envs.core.Simulator` of one slot.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from envs.config import EnvConfig
from envs.core.episodes import decode_actions
from envs.core.simulator import ShellAttributes, Simulator, SlotView, run_step
from envs.core.state import EpisodeState
from envs.render import HumanViewer
from ism import BeamModel

__all__ = ["ActiveMappingEnv"]


class ActiveMappingEnv(SlotView, ShellAttributes, gym.Env):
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

    **Reset options**: ``{"map": GridMap}`` (same shape as the observation; with ``map_sources``
    any map that fits its canvas), ``{"map_index": i}``
    (with ``map_dir``), ``{"start_pose": (x_m, y_m, heading_rad)}``.

    **Attributes**: the episode's ``pose``, ``map``, ``region``, ``observed``, ``steps``,
    ``collisions``, ``path_length_m``, ``entropy_bits``, ``prior_region_entropy_bits``,
    ``readings_m``, ``grid`` (the belief), ``trail``, ``info`` and ``frame`` (where the map lies in
    the observation, :class:`envs.MapFrame`) are those of slot 0 of the env's
    simulator, ``sim`` (:class:`envs.core.SlotView`); ``config``, ``episodes``, ``folder``,
    ``map_shape``, ``origin_m``, ``resolution_m`` and ``angles_rad`` its settings.

    **Random state**: gymnasium's own ``np_random``, ``np_random_seed`` and seeding apply; the
    Generator they hold is the simulator's slot 0's, from which the readings are drawn, so draws
    made from it between steps are part of that stream. Only PCG64 Generators are taken.

    :param render_mode: None, ``"rgb_array"`` or ``"human"``.
    :param config: an :class:`envs.EnvConfig` or a dict of its fields; keyword arguments override it.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, config: EnvConfig | dict | None = None, **settings: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        # The robot's path for the rendered frames is kept only when there are frames to draw.
        sim = Simulator(EnvConfig.from_kwargs(config, **settings), 1, trails=render_mode is not None)
        SlotView.__init__(self, sim, 0)
        self.observation_space, self.action_space = sim.episodes.spaces()
        # The three discrete moves, decoded once by the vector env's decoder.
        cfg = sim.config
        self._moves = decode_actions(cfg, np.arange(3), 3) if not cfg.continuous else (np.zeros(0),) * 2
        self._viewer: HumanViewer | None = None

    # ------------------------------------------------------------ random state
    # gymnasium keeps np_random in ``_np_random`` and its seed in ``_np_random_seed``; here both are
    # slot 0's of the simulator, so gym.Env's own np_random, np_random_seed and seeding hold them.
    @property
    def _np_random(self) -> np.random.Generator | None:
        return self.sim.generator(0)

    @_np_random.setter
    def _np_random(self, value: np.random.Generator | None) -> None:
        self.sim.set_generator(0, value, self.sim.seeds[0])  # gym.Env then sets the seed

    @property
    def _np_random_seed(self) -> int | None:
        return self.sim.seeds[0]

    @_np_random_seed.setter
    def _np_random_seed(self, value: int | None) -> None:
        self.sim.seeds[0] = value

    # ----------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Draw a map and a start (from ``np_random``), clear the belief, take the first scan.

        ``seed`` reseeds ``np_random`` as ``gym.Env.reset`` does, once the options are checked.
        A rejected reset (bad options or seed, a start inside an obstacle) leaves the env as it
        was, random state included.
        """
        options = self.sim.episodes.check_options(options)
        self.sim.reset_slots([0], [seed], options)
        info = self._info()
        if self.render_mode == "human":
            self.render()
        return self._obs(), info

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        """Move, scan, update the belief; return ``(obs, reward, terminated, truncated, info)``."""
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        distance, turn = self._decode(action)
        run_step(self.sim, distance, turn)
        w = self.sim.work
        if self.render_mode == "human":
            self.render()
        return self._obs(), float(w.reward[0]), bool(w.terminated[0]), bool(w.truncated[0]), self._info()

    def render(self) -> np.ndarray | None:
        """``"rgb_array"``: an RGB frame (belief, robot, last rays, truth beside); ``"human"``: a window."""
        if self.render_mode is None:
            gym.logger.warn("render() was called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.state is None:
            raise RuntimeError("call reset() before render()")
        frame = self.sim.frame(0)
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
        (:meth:`ism.BeamModel.noiseless`, :mod:`agents.rl.views_teacher`).

        :param sensor: a beam model with the same rays (count and field of view) and ``z_max_m`` as
            the current simulation sensor, so the truth cast and the observation are unchanged.
        """
        self.sim.simulate_with(sensor)

    @property
    def state(self) -> EpisodeState | None:
        """The episode state, a batch of one slot (:class:`envs.core.state.EpisodeState`); None
        before the first reset."""
        return self.sim.state if self.sim.started[0] else None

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

    def _obs(self) -> dict[str, np.ndarray]:
        return self.sim.observation(0)

    def _info(self) -> dict[str, Any]:
        """The info of the last kernel call (:meth:`envs.core.Simulator.info`)."""
        return self.sim.info(0)

    @property
    def _trail(self) -> list[tuple[float, float]]:
        """:attr:`trail` by its former name, which tests/envs/test_render.py reads (empty before a reset)."""
        return self.trail if self.state is not None else []

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_viewer"] = None  # a window does not travel
        return state
