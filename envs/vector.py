"""The native vector env: N active-mapping envs stepped by one numba call.

``gymnasium.make_vec("exactmap/Explore-v0", num_envs=32)`` returns an
:class:`ActiveMappingVectorEnv`: every slot is an :class:`envs.ActiveMappingEnv` of the same
settings, and the slots step together through :func:`envs.core.step.step_slots_parallel` over numba's
threads. A slot reset with seed ``s`` takes, bit for bit, the episode that a single env reset
with ``s`` takes under the same actions, across autoresets.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from envs.config import EnvConfig
from envs.core.episodes import EpisodeSource, decode_actions, info_arrays, observation_arrays, render_frame
from envs.core.state import EpisodeState
from envs.core.step import SCAN_ONLY, SKIP, STEP, Workspace, make_spec, run_step
from ism._checks import check_positive_int
from ism.batch import method_kernel_args
from ism.sampling import pcg64_state, set_pcg64_state

__all__ = ["ActiveMappingVectorEnv"]

#: Attributes that differ between slots: ``get_attr`` gives one value per slot.
_SLOT_ATTRS = {
    "pose": lambda st, i: tuple(float(v) for v in st.pose[i]),
    "map": lambda st, i: st.maps[i],
    "region": lambda st, i: st.regions[i],
    "steps": lambda st, i: int(st.steps[i]),
    "collisions": lambda st, i: int(st.collisions[i]),
    "path_length_m": lambda st, i: float(st.path_length_m[i]),
    "entropy_bits": lambda st, i: float(st.entropy_bits[i]),
    "prior_region_entropy_bits": lambda st, i: float(st.prior_region_entropy_bits[i]),
    "readings_m": lambda st, i: st.readings_m[i].copy(),
    "grid": lambda st, i: st.grids.grid(i),
}


class ActiveMappingVectorEnv(VectorEnv):
    """``num_envs`` active-mapping envs in one batch (a gymnasium ``VectorEnv``).

    Every setting of :class:`envs.ActiveMappingEnv` (``gymnasium.make``) is accepted and applies
    to every slot. Spaces are the single env's, batched (``batch_space``).

    **Autoreset**: ``AutoresetMode.SAME_STEP`` (``metadata["autoreset_mode"]``). When slot ``i``'s
    episode ends in a step, that step returns slot ``i``'s first observation of a new episode;
    the last observation and info of the ended episode are in ``info["final_obs"][i]`` and
    ``info["final_info"]`` (masks ``info["_final_obs"]``, ``info["_final_info"]``), as
    gymnasium's ``SyncVectorEnv`` gives them. The new episode's map and start are drawn from the
    slot's own generator, continuing its stream (as ``reset()`` without a seed continues a single
    env's ``np_random``).

    **Info**: a dict of arrays with the single env's keys, each with its ``_key`` mask.

    **Seeding**: ``reset(seed=s)`` seeds slot ``i`` with ``s + i``; a list gives one seed per slot.

    :param num_envs: number of slots, >= 1.
    :param render_mode: None or ``"rgb_array"`` (a frame of slot 0).
    :param config: an :class:`envs.EnvConfig` or a dict of its fields; keyword arguments override it.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10, "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self, num_envs: int = 8, render_mode: str | None = None, config: EnvConfig | dict | None = None, **settings: Any
    ) -> None:
        self.num_envs = check_positive_int(num_envs, "num_envs")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.config = cfg = EnvConfig.from_kwargs(config, **settings)
        self.episodes = EpisodeSource(cfg)
        self.map_shape = self.episodes.map_shape
        self.origin_m = self.episodes.origin_m
        self.resolution_m = self.episodes.resolution_m
        self.single_observation_space, self.single_action_space = self.episodes.spaces()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.angles_rad = cfg.sim.angles()
        code, mparams = method_kernel_args(cfg.ism, self.resolution_m, **cfg.ism_options)
        self._spec = make_spec(cfg, code, mparams)
        n = self.num_envs
        self.state = EpisodeState.empty(
            n, self.map_shape, self.resolution_m, self.origin_m, self.angles_rad.size, cfg.prior, cfg.p_min, cfg.p_max
        )
        self._work = Workspace(n, self.angles_rad.size)
        #: Each slot's generator (gymnasium's ``np_random`` of the single env it stands for); its
        #: state is kept in ``state.rng`` between resets.
        self._slot_rngs: list[np.random.Generator | None] = [None] * n
        self._started = np.zeros(n, dtype=np.bool_)
        self._zeros = np.zeros(n)
        # One slot steps on the serial kernel (the same advance_slot): a parallel call would only
        # start numba's thread pool, whose idle worker then spins on a core whenever torch computes
        # (an evaluation env in a learner that shares its cores with Ray actors).
        self._parallel = n > 1
        self._trail: list[tuple[float, float]] = []  # slot 0's path, for the frames (render_mode set)

    # ----------------------------------------------------------------- resets
    def _seeds(self, seed: int | list | None) -> list:
        n = self.num_envs
        if seed is None:
            return [None] * n
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            return [int(seed) + i for i in range(n)]
        if isinstance(seed, (list, tuple)) and len(seed) == n:
            return list(seed)
        raise ValueError(f"seed must be None, an int or a list of {n} ints or None, got {seed!r}")

    def _reset_slots(self, slots: np.ndarray, seeds: list, options: dict) -> None:
        """Draw and load a new episode in every slot of ``slots``, then take its first scan.

        Every draw happens before anything is written, so a failed draw leaves every slot as it was.
        """
        drawn, rngs = [], []
        for i in slots:
            gen = self._slot_rngs[i]
            if seeds[i] is not None or gen is None:
                gen, _ = seeding.np_random(seeds[i])
            else:  # the slot's stream goes on; the state array stays the truth if a draw fails
                set_pcg64_state(gen, self.state.rng[i])
            drawn.append(self.episodes.draw(gen, options))
            rngs.append(gen)
        cfg = self.config
        for i, gen, (grid_map, start, region) in zip(slots, rngs, drawn):
            self.state.load_episode(i, grid_map, start, region, cfg.prior, cfg.free_threshold)
            self.state.rng[i] = pcg64_state(gen)
            self._slot_rngs[i] = gen
        self._started[slots] = True
        if self.render_mode is not None and 0 in slots:
            self._trail = [(float(self.state.pose[0, 0]), float(self.state.pose[0, 1]))]
        mode = np.full(self.num_envs, SKIP, dtype=np.int64)
        mode[slots] = SCAN_ONLY
        run_step(self.state, self._spec, self._work, mode, self._zeros, self._zeros, self._parallel, cfg.ism)

    def reset(self, *, seed: int | list | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start a new episode in every slot (or in the slots of ``options["reset_mask"]``).

        :param seed: None, an int ``s`` (slot ``i`` gets ``s + i``) or one seed (or None) per slot.
        :param options: the single env's reset options, applied to every slot reset, plus
            ``"reset_mask"``: a bool array of ``num_envs`` choosing the slots to reset.
        """
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        options = self.episodes.check_options(options)
        if mask is None:
            slots = np.arange(self.num_envs)
        else:
            mask = np.asarray(mask)
            if mask.dtype != np.bool_ or mask.shape != (self.num_envs,) or not mask.any():
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of {self.num_envs} with a True, got {mask!r}"
                )
            slots = np.flatnonzero(mask)
        seeds = self._seeds(seed)
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seeds[0])
        self._reset_slots(slots, seeds, options)
        reset = np.zeros(self.num_envs, dtype=np.bool_)
        reset[slots] = True
        return observation_arrays(self.state, self.map_shape), self._infos(reset)

    # ------------------------------------------------------------------ steps
    def step(self, actions: Any) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step every slot; slots whose episode ended are reset in the same step (SAME_STEP)."""
        if not self._started.all():
            raise RuntimeError("call reset() before step()")
        distance, turn = decode_actions(self.config, actions, self.num_envs)
        mode = np.full(self.num_envs, STEP, dtype=np.int64)
        w = self._work
        run_step(self.state, self._spec, w, mode, distance, turn, self._parallel, self.config.ism)
        if self.render_mode is not None:
            self._trail.append((float(self.state.pose[0, 0]), float(self.state.pose[0, 1])))
        rewards, terminated, truncated = w.reward.copy(), w.terminated.copy(), w.truncated.copy()
        infos = self._infos()
        done = terminated | truncated
        if done.any():
            slots = np.flatnonzero(done)
            final_obs = np.full(self.num_envs, None, dtype=object)
            step_obs = observation_arrays(self.state, self.map_shape)
            for i in slots:
                final_obs[i] = {key: value[i] for key, value in step_obs.items()}
            final_info = {key: value.copy() for key, value in infos.items()}
            for key in [k for k in final_info if k.startswith("_")]:
                final_info[key] = done.copy()
            self._reset_slots(slots, [None] * self.num_envs, {})
            reset_infos = self._infos()
            for key in infos:
                if not key.startswith("_"):
                    infos[key][slots] = reset_infos[key][slots]
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = final_info, done.copy()
        return observation_arrays(self.state, self.map_shape), rewards, terminated, truncated, infos

    def _infos(self, mask: np.ndarray | None = None) -> dict[str, Any]:
        """The info arrays of the last kernel call with their ``_key`` masks (every slot, or those of ``mask``)."""
        info = info_arrays(self.state, self._work)
        mask = np.ones(self.num_envs, dtype=np.bool_) if mask is None else mask
        for key in list(info):
            info[f"_{key}"] = mask.copy()
        return info

    # -------------------------------------------------------------- the rest
    def render(self) -> np.ndarray | None:  # type: ignore[override]  # one frame (slot 0), not one per slot
        """``"rgb_array"``: the frame of slot 0, as the single env draws it."""
        if self.render_mode is None:
            gym.logger.warn("render() was called without a render_mode; pass render_mode='rgb_array'")
            return None
        if not self._started[0]:
            raise RuntimeError("call reset() before render()")
        return render_frame(self.state, 0, self.config, np.asarray(self._trail))

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """One value per slot: the slot's own for what differs between slots (``pose``, ``map``,
        ``region``, ``steps``, ``collisions``, ``path_length_m``, ``entropy_bits``,
        ``prior_region_entropy_bits``, ``readings_m``, ``grid``), else the env's shared attribute."""
        if name in _SLOT_ATTRS:
            if not self._started.all():
                raise RuntimeError(f"call reset() before get_attr({name!r})")
            return tuple(_SLOT_ATTRS[name](self.state, i) for i in range(self.num_envs))
        if name.startswith("__") or not hasattr(self, name):
            raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")
        return (getattr(self, name),) * self.num_envs

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """``get_attr(name)``, calling it with the arguments where it is a method (the slots share
        their methods, so a method runs once and its result stands for every slot)."""
        values = self.get_attr(name)
        if callable(values[0]) and name not in _SLOT_ATTRS:
            return (values[0](*args, **kwargs),) * self.num_envs
        return values

    def set_attr(self, name: str, values: Any) -> None:
        """Set a shared attribute; per-slot values are refused (the slots share their settings)."""
        if name in _SLOT_ATTRS or name in ("state", "config", "num_envs"):
            raise ValueError(f"{name!r} cannot be set: it is part of the episode state or the settings")
        if isinstance(values, (list, tuple)):
            if len(values) != self.num_envs or any(v is not values[0] and v != values[0] for v in values):
                raise ValueError(f"set_attr({name!r}) takes one value for every slot; the slots share their settings")
            values = values[0]
        setattr(self, name, values)
