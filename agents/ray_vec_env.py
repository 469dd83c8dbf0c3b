"""An SB3 ``VecEnv`` whose envs live in Ray actors: SB3's training on env workers of many machines.

SB3 has no multi-machine path; its maintainers point to a custom ``VecEnv`` (SB3 issue #1345).
:class:`RayVecEnv` is that ``VecEnv``: ``n_actors`` Ray actors (one CPU each, spread over the
nodes), each holding ``envs_per_actor`` envs as one native batch (``gymnasium.make_vec``, cropped
by :class:`envs.EgocentricCropVector`) behind :class:`agents.SB3VecEnvAdapter`, the same stack as
the local ``vec="native"`` path of :func:`agents.make_training_vec_env`. A step sends each actor its
slice of the actions at once, so the actors step concurrently, and gathers their results in actor
order. Env ``i`` (actor ``i // envs_per_actor``) is seeded with ``seed + i``, as in the local
batch, so the rollouts equal the local ones (observations, rewards, dones, infos).

What travels: the env id and settings once per actor; per step, the actions down and each env's
observation, reward, done and info up (the measured sizes are in the README).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from agents.ray_backend import connect_ray, import_ray
from agents.vec_env import SB3VecEnvAdapter, _copy_obs

__all__ = ["RayVecEnv"]


class _EnvActor:
    """The body of one actor: a cropped native batch behind the SB3 adapter."""

    def __init__(self, env_id: str, num_envs: int, env_kwargs: dict[str, Any], crop_kwargs: dict[str, Any]) -> None:
        import envs  # noqa: F401  (registers the ids in the actor's process)
        from agents.workers import limit_threads
        from envs import EgocentricCropVector

        limit_threads(1)  # one CPU per actor: numba steps the batch on it, torch is not used here
        batch = gym.make_vec(env_id, num_envs=num_envs, **env_kwargs)
        self.venv = SB3VecEnvAdapter(EgocentricCropVector(batch, **crop_kwargs))

    def spaces(self) -> tuple[gym.Space, gym.Space, dict[str, Any]]:
        return self.venv.observation_space, self.venv.action_space, self.venv.metadata

    def reset(self, seeds: list[int | None], options: list[dict[str, Any]]) -> tuple[Any, list[dict[str, Any]]]:
        self.venv._seeds = list(seeds)  # what VecEnv.seed() stores, one per env: used once by reset()
        self.venv.set_options(options)
        obs = self.venv.reset()
        return obs, self.venv.reset_infos

    def step(self, actions: np.ndarray) -> tuple[Any, np.ndarray, np.ndarray, list[dict], list[dict]]:
        obs, rewards, dones, infos = self.venv.step(actions)
        return obs, rewards, dones, infos, self.venv.reset_infos

    def call(self, method: str, *args: Any, **kwargs: Any) -> Any:
        return getattr(self.venv, method)(*args, **kwargs)


def _concat(parts: list[Any]) -> Any:
    """The actors' batched observations as one writable batch (arrays, or dicts / tuples of them)."""
    if len(parts) == 1:
        return _copy_obs(parts[0])  # writable (Ray hands out read-only arrays)
    if isinstance(parts[0], dict):
        return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    if isinstance(parts[0], tuple):
        return tuple(np.concatenate([p[k] for p in parts]) for k in range(len(parts[0])))
    return np.concatenate(parts)


class RayVecEnv(VecEnv):
    """``n_actors * envs_per_actor`` cropped envs in Ray actors, as one SB3 ``VecEnv`` (module docstring).

    It uses this process's Ray connection, or makes one (``address``: see
    :func:`agents.ray_backend.connect_ray`) and closes it in :meth:`close`.

    :param env_id: a registered ``exactmap/`` id.
    :param n_actors: Ray actors, one CPU each, >= 1.
    :param envs_per_actor: envs in each actor's batch, >= 1.
    :param seed: env ``i`` is reset with ``seed + i`` at the first reset.
    :param env_kwargs: settings for ``gymnasium.make_vec``; map files must be at the same path on every node.
    :param crop_kwargs: the crop (:data:`agents.sb3.CROP_KWARGS` by default).
    :param address: None: a local Ray instance of ``n_actors`` CPUs; ``"auto"`` / ``"ray://..."``: a cluster.
    """

    def __init__(
        self,
        env_id: str,
        n_actors: int,
        envs_per_actor: int,
        seed: int | None = 0,
        env_kwargs: dict[str, Any] | None = None,
        crop_kwargs: dict[str, Any] | None = None,
        address: str | None = None,
    ) -> None:
        from agents.sb3 import CROP_KWARGS

        for name, value in (("n_actors", n_actors), ("envs_per_actor", envs_per_actor)):
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        gym.spec(env_id)  # an unknown id fails here, not inside an actor
        self._ray = import_ray("RayVecEnv (--backend ray)")
        self._owns_ray = connect_ray(address, n_actors, "RayVecEnv (--backend ray)")
        self.envs_per_actor = envs_per_actor
        crop = dict(CROP_KWARGS if crop_kwargs is None else crop_kwargs)
        actor_class = self._ray.remote(num_cpus=1)(_EnvActor).options(scheduling_strategy="SPREAD")
        self.actors = [
            actor_class.remote(env_id, envs_per_actor, dict(env_kwargs or {}), crop) for _ in range(n_actors)
        ]
        self._pending: list[Any] | None = None
        try:
            obs_space, action_space, metadata = self._ray.get(self.actors[0].spaces.remote())
        except Exception:
            self.close()
            raise
        super().__init__(n_actors * envs_per_actor, obs_space, action_space)  # asks the actors for render_mode
        self.metadata = metadata
        if seed is not None:
            self.seed(seed)

    # ---------------------------------------------------------------- reset and step
    def _slices(self) -> list[slice]:
        b = self.envs_per_actor
        return [slice(k * b, (k + 1) * b) for k in range(len(self.actors))]

    def reset(self) -> VecEnvObs:
        """Reset every env with the stored seeds and options (used once, as SB3's ``VecEnv``)."""
        self._pending = None
        refs = [
            actor.reset.remote(self._seeds[part], self._options[part])
            for actor, part in zip(self.actors, self._slices())
        ]
        results = self._ray.get(refs)
        self.reset_infos = [info for _, infos in results for info in infos]
        self._reset_seeds()
        self._reset_options()
        return _concat([obs for obs, _ in results])

    def step_async(self, actions: np.ndarray) -> None:
        """Send each actor its slice of the actions; the actors step at once."""
        actions = np.asarray(actions)
        if len(actions) != self.num_envs:
            raise ValueError(f"actions must hold one action per env ({self.num_envs}), got shape {actions.shape}")
        self._pending = [actor.step.remote(actions[part]) for actor, part in zip(self.actors, self._slices())]

    def step_wait(self) -> VecEnvStepReturn:
        """Gather the actors' steps: ``(obs, rewards float32, dones bool, infos)`` in env order."""
        if self._pending is None:
            raise RuntimeError("call step_async(actions) before step_wait()")
        results, self._pending = self._ray.get(self._pending), None
        obs, rewards, dones, infos, reset_infos = zip(*results)
        self.reset_infos = [info for part in reset_infos for info in part]
        step_infos: list[dict] = [info for part in infos for info in part]
        for info in step_infos:
            if "terminal_observation" in info:  # writable, as SB3 expects (Ray hands out read-only arrays)
                info["terminal_observation"] = _copy_obs(info["terminal_observation"])
        return _concat(list(obs)), np.concatenate(rewards), np.concatenate(dones), step_infos

    def close(self) -> None:
        """Stop the actors (and the Ray connection this env made)."""
        if getattr(self, "actors", None):
            for actor in self.actors:
                self._ray.kill(actor)
            self.actors = []
        if getattr(self, "_owns_ray", False):
            self._ray.shutdown()
            self._owns_ray = False

    # ------------------------------------------------------------- per-env calls
    def _by_actor(self, indices: VecEnvIndices) -> list[tuple[int, list[int]]]:
        """``(actor, its local indices)`` for the chosen envs, in the order given."""
        chosen = [int(i) for i in self._get_indices(indices)]
        bad = [i for i in chosen if not 0 <= i < self.num_envs]
        if bad:
            raise ValueError(f"indices must lie in [0, {self.num_envs}), got {bad}")
        groups: list[tuple[int, list[int]]] = []
        for i in chosen:
            k, local = divmod(i, self.envs_per_actor)
            if groups and groups[-1][0] == k:
                groups[-1][1].append(local)
            else:
                groups.append((k, [local]))
        return groups

    def _call(self, method: str, indices: VecEnvIndices, *args: Any, **kwargs: Any) -> list[Any]:
        refs = [
            self.actors[k].call.remote(method, *args, indices=local, **kwargs) for k, local in self._by_actor(indices)
        ]
        return [value for values in self._ray.get(refs) for value in values]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """``attr_name`` of each chosen env (see :meth:`agents.SB3VecEnvAdapter.get_attr`)."""
        return self._call("get_attr", indices, attr_name)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set ``attr_name`` in each chosen env (each actor's batch: all of its envs at once)."""
        refs = [self.actors[k].call.remote("set_attr", attr_name, value, indices=local) for k, local in
                self._by_actor(indices)]  # fmt: skip
        self._ray.get(refs)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call ``method_name`` in each chosen env; the results in env order."""
        return self._call("env_method", indices, method_name, *method_args, **method_kwargs)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """False for every env, as for any batched env (:meth:`agents.SB3VecEnvAdapter.env_is_wrapped`)."""
        return self._call("env_is_wrapped", indices, wrapper_class)

    def get_images(self) -> Sequence[np.ndarray | None]:
        """Each actor's frames, in env order."""
        return [
            frame for frames in self._ray.get([a.call.remote("get_images") for a in self.actors]) for frame in frames
        ]
