"""The native vector env: N active-mapping envs stepped by one numba call.

``gymnasium.make_vec("exactmap/Explore-v0", num_envs=32)`` returns an
:class:`ActiveMappingVectorEnv`, a gymnasium ``VectorEnv`` shell over a :class:`envs.core.Simulator`
of N slots: every slot is an :class:`envs.ActiveMappingEnv` of the same settings, and the slots
step together through :func:`envs.core.step.step_slots_parallel` over numba's threads. A slot
reset with seed ``s`` takes, bit for bit, the episode that a single env reset with ``s`` takes
under the same actions, across autoresets.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from envs.config import EnvConfig
from envs.core.episodes import decode_actions
from envs.core.simulator import SLOT_ATTRS, ShellAttributes, Simulator, SlotView, run_step
from envs.core.state import EpisodeState
from ism._checks import check_positive_int

__all__ = ["ActiveMappingVectorEnv", "slot_seeds"]


class ActiveMappingVectorEnv(ShellAttributes, VectorEnv):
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

    **Attributes**: the slots are those of the env's simulator, ``sim``
    (:class:`envs.core.Simulator`); ``get_attr`` gives each slot's own value of what differs
    between slots (:data:`envs.core.SLOT_ATTRS`), ``config``, ``episodes``, ``folder``,
    ``map_shape``, ``origin_m``, ``resolution_m`` and ``angles_rad`` are shared.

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
        self.sim = sim = Simulator(
            EnvConfig.from_kwargs(config, **settings), self.num_envs, trails=render_mode is not None
        )
        self.single_observation_space, self.single_action_space = sim.episodes.spaces()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._views = [SlotView(sim, i) for i in range(self.num_envs)]

    @property
    def state(self) -> EpisodeState:
        """The episode state of every slot (:class:`envs.core.state.EpisodeState`)."""
        return self.sim.state

    # ----------------------------------------------------------------- resets
    def _seeds(self, seed: int | list | None) -> list:
        return slot_seeds(seed, self.num_envs)

    def reset(self, *, seed: int | list | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start a new episode in every slot (or in the slots of ``options["reset_mask"]``).

        :param seed: None, an int ``s`` (slot ``i`` gets ``s + i``) or one seed (or None) per slot.
        :param options: the single env's reset options, applied to every slot reset, plus
            ``"reset_mask"``: a bool array of ``num_envs`` choosing the slots to reset.
        """
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        options = self.sim.episodes.check_options(options)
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
        self.sim.reset_slots(slots, seeds, options)
        reset = np.zeros(self.num_envs, dtype=np.bool_)
        reset[slots] = True
        return self.sim.observations(), self._infos(reset)

    # ------------------------------------------------------------------ steps
    def step(self, actions: Any) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step every slot; slots whose episode ended are reset in the same step (SAME_STEP)."""
        sim = self.sim
        if not sim.started.all():
            raise RuntimeError("call reset() before step()")
        distance, turn = decode_actions(sim.config, actions, self.num_envs)
        run_step(sim, distance, turn)
        w = sim.work
        rewards, terminated, truncated = w.reward.copy(), w.terminated.copy(), w.truncated.copy()
        infos = self._infos()
        done = terminated | truncated
        if done.any():
            slots = np.flatnonzero(done)
            final_obs = np.full(self.num_envs, None, dtype=object)
            step_obs = sim.observations()
            for i in slots:
                final_obs[i] = {key: value[i] for key, value in step_obs.items()}
            final_info = {key: value.copy() for key, value in infos.items()}
            for key in [k for k in final_info if k.startswith("_")]:
                final_info[key] = done.copy()
            sim.reset_slots(slots, [None] * self.num_envs, {})
            reset_infos = self._infos()
            for key in infos:
                if not key.startswith("_"):
                    infos[key][slots] = reset_infos[key][slots]
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = final_info, done.copy()
        return sim.observations(), rewards, terminated, truncated, infos

    def _infos(self, mask: np.ndarray | None = None) -> dict[str, Any]:
        """The info arrays of the last kernel call with their ``_key`` masks (every slot, or those of ``mask``)."""
        info = self.sim.infos()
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
        if not self.sim.started[0]:
            raise RuntimeError("call reset() before render()")
        return self.sim.frame(0)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """One value per slot: the slot's own for what differs between slots
        (:data:`envs.core.SLOT_ATTRS`: ``pose``, ``map``, ``region``, ``observed``, ``steps``,
        ``collisions``, ``path_length_m``, ``entropy_bits``, ``prior_region_entropy_bits``,
        ``readings_m``, ``grid``, ``trail``, ``info``, ``frame``; arrays and lists as copies), else the env's
        shared attribute."""
        if name in SLOT_ATTRS:
            if not self.sim.started.all():
                raise RuntimeError(f"call reset() before get_attr({name!r})")
            return tuple(_copied(getattr(view, name)) for view in self._views)
        if name.startswith("__") or not hasattr(self, name):
            raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")
        return (getattr(self, name),) * self.num_envs

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """``get_attr(name)``, calling it with the arguments where it is a method (the slots share
        their methods, so a method runs once and its result stands for every slot)."""
        values = self.get_attr(name)
        if callable(values[0]) and name not in SLOT_ATTRS:
            return (values[0](*args, **kwargs),) * self.num_envs
        return values

    def set_attr(self, name: str, values: Any) -> None:
        """Set a shared attribute; per-slot values are refused (the slots share their settings)."""
        if name in SLOT_ATTRS or name in ("state", "config", "num_envs", "sim"):
            raise ValueError(f"{name!r} cannot be set: it is part of the episode state or the settings")
        if isinstance(values, (list, tuple)):
            if len(values) != self.num_envs or any(v is not values[0] and v != values[0] for v in values):
                raise ValueError(f"set_attr({name!r}) takes one value for every slot; the slots share their settings")
            values = values[0]
        setattr(self, name, values)


def slot_seeds(seed: int | list | None, n: int) -> list:
    """Each of ``n`` slots' seed for ``reset(seed=...)``: None for all, ``seed + i`` for an int, or
    the list's (``n`` ints or None); anything else is refused by name."""
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
        return [int(seed) + i for i in range(n)]
    if isinstance(seed, (list, tuple)) and len(seed) == n:
        return list(seed)
    raise ValueError(f"seed must be None, an int or a list of {n} ints or None, got {seed!r}")


def _copied(value: Any) -> Any:
    """A per-slot value as ``get_attr`` gives it: arrays and lists copied, so that they stay as read."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, list):
        return list(value)
    return value
