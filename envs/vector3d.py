"""The native batch of the 3-D envs: N :class:`envs.explore3d.Explore3DEnv` slots whose depth
images are taken by one numba call over numba's threads (:func:`envs.step3d.image_slots`).

``gymnasium.make_vec("exactmap/Explore3D-v0", num_envs=16)`` returns an
:class:`Explore3DVectorEnv`. Each slot is a whole :class:`~envs.explore3d.Explore3DEnv` (its own
world, region, pose and random stream); the batch holds every slot's belief, truth, region and
observed voxels as rows of stacked arrays, which the slot's own attributes view, so the kernel
can take them all at once, and one set of scratch per thread. A slot reset with seed ``s``
takes, bit for bit, the episode a single env reset with ``s`` takes under the same actions,
across autoresets (tested).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from envs.explore3d import Explore3DEnv
from envs.step3d import image_scratch, image_slot, image_slots, thread_rows
from envs.vector import slot_seeds
from ism._checks import check_positive_int
from ism.sampling import pcg64_state, set_pcg64_state

__all__ = ["Explore3DVectorEnv"]


class Explore3DVectorEnv(VectorEnv):
    """``num_envs`` 3-D active-mapping envs in one batch (a gymnasium ``VectorEnv``).

    Every setting of :class:`envs.explore3d.Explore3DEnv` is accepted and applies to every slot.
    Spaces are the single env's, batched (``batch_space``).

    **Autoreset**: ``AutoresetMode.SAME_STEP``. When slot ``i``'s episode ends in a step, that step
    returns slot ``i``'s first observation of a new episode; the ended episode's last observation
    and info are in ``info["final_obs"][i]`` and ``info["final_info"]`` (masks ``info["_final_obs"]``,
    ``info["_final_info"]``), as gymnasium's ``SyncVectorEnv`` gives them. The new world and start
    continue the slot's own random stream.

    **Info**: a dict of arrays with the single env's keys, each with its ``_key`` mask.

    **Seeding**: ``reset(seed=s)`` seeds slot ``i`` with ``s + i``; a list gives one seed per slot.

    **Attributes**: ``get_attr(name)`` gives each slot env's attribute, ``call`` calls a slot
    env's method on each, ``envs`` holds the slot envs (step the batch, never a slot alone).

    :param num_envs: number of slots, >= 1.
    :param render_mode: None or ``"rgb_array"`` (a frame of slot 0).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4, "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 8, render_mode: str | None = None, **settings: Any) -> None:
        self.num_envs = n = check_positive_int(num_envs, "num_envs")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        first = Explore3DEnv(render_mode=render_mode, **settings)
        # The others share the first's file world (one load), each with its own stream.
        self.envs = [first] + [Explore3DEnv.like(first) for _ in range(n - 1)]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.config = first.config
        shape = first.observation_space["map"].shape  # type: ignore[index]  # a Dict space
        voxels, rays = int(np.prod(shape)), first.camera.n_rays
        self._shape = shape
        self._prob = np.empty((n, voxels))
        self._truth = np.zeros((n, voxels), dtype=bool)
        self._region = np.zeros((n, voxels), dtype=bool)
        self._observed = np.zeros((n, voxels), dtype=bool)
        self._view = np.empty((n, voxels), dtype=np.float32)
        threads = thread_rows()
        self._scratch = image_scratch(self.config.method, voxels, threads)
        self._rays = tuple(np.empty((threads, rays)) for _ in range(4))
        self._directions = np.empty((n, rays, 3))
        self._camera_xyz = np.empty((n, 3))
        self._clamps = np.empty((n, 3))
        self._states = np.empty((n, 4), dtype=np.uint64)
        self._out = np.empty((n, 5))
        self._started = False

    # ----------------------------------------------------------------- resets
    def reset(self, *, seed: int | list | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start a new episode in every slot (no reset options are taken, as the single env takes none).

        :param seed: None, an int ``s`` (slot ``i`` gets ``s + i``) or one seed (or None) per slot.
        """
        if options:
            raise ValueError(f"options are not taken by {type(self).__name__}, got {sorted(options)}")
        infos = [self._reset_slot(i, s) for i, s in enumerate(slot_seeds(seed, self.num_envs))]
        self._started = True
        return self._observations(), self._batch_infos(infos)

    def _reset_slot(self, i: int, seed: int | None) -> dict:
        """Reset slot ``i`` (its stream continued, or seeded) and make its arrays rows of the batch."""
        env = self.envs[i]
        if self._started:  # the batch kept the slot's stream: hand it back before the reset draws
            set_pcg64_state(env.np_random, self._states[i])
        _, info = env.reset(seed=seed)
        if env.grid is None or env.grid.prob.shape != self._shape:
            shape = None if env.grid is None else env.grid.prob.shape
            raise ValueError(f"slot {i}'s world has shape {shape}, not the batch's {self._shape}")
        self._adopt(i, env)
        self._states[i] = pcg64_state(env.np_random)
        return info

    def _adopt(self, i: int, env: Explore3DEnv) -> None:
        """Copy slot ``i``'s per-episode arrays into row ``i`` and point the slot at the rows."""
        assert env.grid is not None
        self._prob[i] = env.grid_flat
        env.grid.prob = self._prob[i].reshape(self._shape)
        env.grid_flat = self._prob[i]
        self._truth[i] = env._truth_flat
        self._region[i] = env._region_flat
        self._observed[i] = env.observed
        env.observed = self._observed[i]
        self._view[i] = env._view
        env._view = self._view[i]
        self._clamps[i] = env._clamps

    # ------------------------------------------------------------------ steps
    def step(self, actions: Any) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step every slot; slots whose episode ended are reset in the same step (SAME_STEP)."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        actions = self._split_actions(actions)
        moves = []
        for i, env in enumerate(self.envs):
            moves.append(env._move(actions[i]))
            env._aim(self._camera_xyz[i], self._directions[i])
        self._images()
        rewards = np.empty(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=np.bool_)
        truncated = np.zeros(self.num_envs, dtype=np.bool_)
        infos = []
        for i, env in enumerate(self.envs):
            removed = env._account(self._out[i])
            rewards[i], terminated[i], truncated[i], info = env._finish_step(*moves[i], removed)
            infos.append(info)
        done = terminated | truncated
        step_obs = self._observations()
        batch_info = self._batch_infos(infos)
        if done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            final_info = {key: value.copy() for key, value in batch_info.items()}
            for key in [k for k in final_info if k.startswith("_")]:
                final_info[key] = done.copy()
            for i in map(int, np.flatnonzero(done)):
                final_obs[i] = {key: value[i] for key, value in step_obs.items()}
                infos[i] = self._reset_slot(i, None)
            step_obs = self._observations()
            batch_info = self._batch_infos(infos)
            batch_info["final_obs"], batch_info["_final_obs"] = final_obs, done.copy()
            batch_info["final_info"], batch_info["_final_info"] = final_info, done.copy()
        return step_obs, rewards, terminated, truncated, batch_info

    def _images(self) -> None:
        """Every slot's depth image, over numba's threads (a batch of one on the serial kernel,
        so that it never starts numba's thread pool)."""
        f = self.envs[0]
        if self.num_envs == 1:
            image_slot(
                self._truth[0], self._prob[0], f._geometry, self._camera_xyz[0], self._directions[0], f._sensor_params,
                f._sample_params, f._no_return, self._states[0], f._code, f._mparams, self._clamps[0],
                tuple(a[0] for a in self._scratch), tuple(a[0] for a in self._rays), self._region[0],
                self._observed[0], self._view[0], self._out[0],
            )  # fmt: skip
            return
        image_slots(
            np.ones(self.num_envs, dtype=np.bool_), self._truth, self._prob, f._geometry, self._camera_xyz,
            self._directions, f._sensor_params, f._sample_params, f._no_return, self._states, f._code, f._mparams,
            self._clamps, self._scratch, self._rays, self._region, self._observed, self._view, self._out,
        )  # fmt: skip

    def _split_actions(self, actions: Any) -> list:
        """One action per slot, all checked before any slot moves (a bad one changes nothing)."""
        n, a = self.num_envs, np.asarray(actions)
        if self.config.continuous:
            if a.shape != (n, 3) or not np.issubdtype(a.dtype, np.number) or not np.all(np.isfinite(a)):
                raise ValueError(f"actions must be {n} rows of three finite numbers in [-1, 1], got {actions!r}")
            return list(a.astype(np.float64))
        if a.shape != (n,) or not np.issubdtype(a.dtype, np.integer) or np.any((a < 0) | (a >= 5)):
            raise ValueError(f"actions must be {n} integers in [0, 5), one per slot, got {actions!r}")
        return [int(v) for v in a]

    def _sync_streams(self) -> None:
        """Hand each slot's random stream, kept by the batch while it steps, back to its env."""
        if self._started:
            for env, state in zip(self.envs, self._states, strict=True):
                set_pcg64_state(env.np_random, state)

    def _observations(self) -> dict[str, np.ndarray]:
        maps = self._view.reshape((self.num_envs, *self._shape)).copy()
        poses = np.stack([env._obs_pose() for env in self.envs])
        return {"map": maps, "pose": poses}

    def _batch_infos(self, infos: list[dict]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        mask = np.ones(self.num_envs, dtype=np.bool_)
        for key in infos[0]:
            out[key] = np.array([info[key] for info in infos])
            out[f"_{key}"] = mask.copy()
        return out

    # -------------------------------------------------------------- the rest
    def render(self) -> np.ndarray | None:  # type: ignore[override]  # one frame (slot 0), not one per slot
        """``"rgb_array"``: the frame of slot 0, as the single env draws it."""
        if self.render_mode is None:
            gym.logger.warn("render() was called without a render_mode; pass render_mode='rgb_array'")
            return None
        if not self._started:
            raise RuntimeError("call reset() before render()")
        return self.envs[0].render()

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """Each slot env's attribute ``name`` (its ``np_random`` where the batch left the stream)."""
        if name.startswith("_"):
            raise AttributeError(f"{name!r} is private")
        if not self._started and name in ("grid", "world", "pose", "region", "observed", "trail"):
            raise RuntimeError(f"call reset() before get_attr({name!r})")
        self._sync_streams()
        return tuple(getattr(env, name) for env in self.envs)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Each slot env's ``name`` called with the arguments where it is a method, else its value."""
        values = self.get_attr(name)
        return tuple(v(*args, **kwargs) if callable(v) else v for v in values)

    def set_attr(self, name: str, values: Any) -> None:
        """Refused: the slots share their settings, fixed when the batch was made."""
        raise ValueError(f"{name!r} cannot be set on the batch: make a new one with the setting")
