"""An SB3 ``VecEnv`` over any Gymnasium ``VectorEnv`` (SB3 2.9 ships no adapter, SB3 issues #1608, #1568).

:class:`SB3VecEnvAdapter` lets SB3's algorithms and ``VecEnv`` wrappers (``VecMonitor``,
``VecNormalize``, ``VecFrameStack``, ...) run on a Gymnasium vector env: ``SyncVectorEnv``,
``AsyncVectorEnv``, a batched env, or any of them inside Gymnasium vector wrappers.

**Autoreset.** SB3's semantics (on ``done`` the step returns the *reset* observation, the final one
goes into that env's info as ``terminal_observation``) are Gymnasium's ``AutoresetMode.SAME_STEP``
(``final_obs``, ``final_info``). Other modes are refused: under NEXT_STEP the step after ``done``
returns a reset observation with a dummy reward, which SB3 would learn from.

**Infos.** Gymnasium's dict of arrays (each key ``k`` with its mask ``_k``) becomes SB3's list of
one dict per env, holding only the keys whose mask is set for that env, numpy scalars turned into
Python ones. On ``done`` an env's info is its *step* info (Gymnasium's ``final_info``) plus
``terminal_observation``; the info of the reset that followed (Gymnasium's top level) goes into
:attr:`reset_infos`, as in SB3's ``DummyVecEnv``. Every info carries ``TimeLimit.truncated``
(``truncated and not terminated``), also as in ``DummyVecEnv``. Keys that a Gymnasium *vector*
wrapper adds at the top level on a ``done`` step therefore land in :attr:`reset_infos`.

**Episode statistics** (the ``"episode"`` entries of SB3's ``Monitor``) are not made here: wrap
the adapter in SB3's ``VecMonitor``. Sub-envs already wrapped in ``Monitor`` still deliver theirs
through ``final_info``.

**Checks.** SB3 2.9 has no checker for a ``VecEnv``: ``stable_baselines3.common.env_checker.check_env``
takes a single ``gymnasium.Env`` only. What exists is ``VecCheckNan`` and
``stable_baselines3.common.utils.check_for_correct_spaces``; ``tests/agents/test_vec_env.py`` runs
both and tests the rest of the contract directly against ``DummyVecEnv``.

**Sub-env access.** ``get_attr``, ``set_attr``, ``env_method`` and ``env_is_wrapped`` reach each
sub-env of a ``SyncVectorEnv`` (also inside vector wrappers) exactly as ``DummyVecEnv`` does. Other
vector envs offer only whole-batch calls (``AsyncVectorEnv``'s ``get_attr``/``set_attr``/``call``),
so ``set_attr`` and ``env_method`` on a subset of their envs raise ``ValueError``. A vector env with
none of those calls (a batched env such as Gymnasium's ``CartPoleVectorEnv``) is one object whose
attributes and methods stand for all of its envs.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv
from stable_baselines3.common.env_util import is_wrapped
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

__all__ = ["SB3VecEnvAdapter"]

# Gymnasium's SAME_STEP keys for an episode that ended in this step.
_FINAL_KEYS = ("final_obs", "_final_obs", "final_info", "_final_info")


def _copy_obs(obs: Any) -> Any:
    """A copy of an observation (array, dict or tuple of arrays) that shares no memory with it."""
    if isinstance(obs, dict):
        return {key: _copy_obs(value) for key, value in obs.items()}
    if isinstance(obs, tuple):
        return tuple(_copy_obs(value) for value in obs)
    return np.array(obs, copy=True)


def _obs_at(batch: Any, index: int) -> Any:
    """Env ``index``'s entry of a batched observation: an item of Gymnasium's object array of
    ``final_obs``, or a row of a stacked array (or of each array of a dict or tuple of them)."""
    if isinstance(batch, dict):
        return {key: _obs_at(value, index) for key, value in batch.items()}
    if isinstance(batch, tuple):
        return tuple(_obs_at(value, index) for value in batch)
    return batch[index]


def _python_value(value: Any) -> Any:
    """A numpy scalar as the Python scalar SB3's single envs give; arrays copied; anything else as is."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.copy()
    return value


def _is_mask_key(key: Any, infos: dict[str, Any]) -> bool:
    """``"_k"`` is the mask of ``"k"`` when both are present (Gymnasium's convention)."""
    return isinstance(key, str) and key.startswith("_") and key[1:] in infos


def _unbatch_infos(infos: dict[str, Any], num_envs: int, skip: Sequence[str] = ()) -> list[dict[str, Any]]:
    """Every env's info out of Gymnasium's vector info (a dict of arrays with ``_key`` masks).

    Nested dicts (``final_info``, a sub-env's ``Monitor`` ``"episode"``) are unbatched recursively.
    A key without a mask counts as present for every env: indexed if it is an array of length
    ``num_envs``, as is otherwise. Numbers come as the Python scalars SB3's single envs give.

    :param infos: the vector env's info.
    :param num_envs: the number of envs in the batch.
    :param skip: top-level keys (and their masks) to leave out.
    """
    out: list[dict[str, Any]] = [{} for _ in range(num_envs)]
    for key, value in infos.items():
        if key in skip or _is_mask_key(key, infos):
            continue
        mask = infos.get(f"_{key}") if isinstance(key, str) else None
        present = range(num_envs) if mask is None else np.flatnonzero(np.asarray(mask)).tolist()
        if isinstance(value, dict):
            nested = _unbatch_infos(value, num_envs)
            for i in present:
                out[i][key] = nested[i]
        elif mask is not None or (isinstance(value, np.ndarray) and value.ndim > 0 and len(value) == num_envs):
            if isinstance(value, np.ndarray) and value.ndim == 1 and value.dtype != object:
                items = value.tolist()  # the scalars .item() gives, in one call: most of a step's infos
                for i in present:
                    out[i][key] = items[i]
            else:
                for i in present:
                    out[i][key] = _python_value(value[i])
        else:
            for i in present:
                out[i][key] = _python_value(value)
    return out


def _same_options(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two reset options are equal; options holding arrays compare by identity only."""
    if a is b:
        return True
    try:
        return bool(a == b)
    except (TypeError, ValueError):  # an array inside: its == is elementwise
        return False


class SB3VecEnvAdapter(VecEnv):
    """SB3's ``VecEnv`` interface over a Gymnasium ``VectorEnv`` in autoreset mode SAME_STEP.

    The adapter has the single-env spaces (``single_observation_space``, ``single_action_space``),
    as SB3 expects; observations of a ``Dict`` space come as a dict of stacked arrays. Seeds and
    options follow SB3's ``VecEnv``: :meth:`seed` (env ``i`` gets ``seed + i``) and
    :meth:`set_options` store them, the next :meth:`reset` uses them once. See the module
    docstring for the infos, the episode statistics (use ``VecMonitor``) and sub-env access.

    :param venv: the vector env; ``venv.metadata["autoreset_mode"]`` must be
        ``AutoresetMode.SAME_STEP`` (Gymnasium's default, when it is missing, is NEXT_STEP).
    """

    def __init__(self, venv: VectorEnv) -> None:
        if not isinstance(venv, VectorEnv):
            raise TypeError(f"venv must be a gymnasium.vector.VectorEnv, got {type(venv).__name__}")
        mode = venv.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if not isinstance(mode, AutoresetMode):
            try:
                mode = AutoresetMode(mode)
            except ValueError:
                raise ValueError(f"venv.metadata['autoreset_mode'] must be an AutoresetMode, got {mode!r}") from None
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"venv's autoreset mode is {mode} (metadata['autoreset_mode']); only {AutoresetMode.SAME_STEP} "
                "matches SB3's VecEnv: build it with autoreset_mode=AutoresetMode.SAME_STEP"
            )
        # Set before VecEnv.__init__, which reads render_mode through get_attr.
        self.venv = venv
        self._actions: Any = None
        self._was_reset = False
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        # As DummyVecEnv, which takes its env's metadata (render_fps, render_modes).
        self.metadata = dict(venv.metadata)

    # ---------------------------------------------------------------- reset and step
    def _seed_argument(self) -> int | list[int | None] | None:
        """The stored seeds as the vector env's ``reset(seed=...)`` takes them.

        SB3's ``seed(s)`` stores ``s, s + 1, ...``, which is what Gymnasium's ``reset(seed=s)`` means;
        passing the int keeps batched envs working, whose ``reset`` takes no list.
        """
        seeds = self._seeds
        if all(s is None for s in seeds):
            return None
        first = seeds[0]
        if first is not None and list(seeds) == [first + i for i in range(self.num_envs)]:
            return int(first)
        return list(seeds)

    def reset(self) -> VecEnvObs:
        """Reset every env with the stored seeds and options (used once); return the observations.

        Gymnasium passes one options dict to all envs; different options per env (a list given to
        :meth:`set_options`) reset the envs group by group through ``options["reset_mask"]``, which
        Gymnasium's ``SyncVectorEnv`` and ``AsyncVectorEnv`` support (at the first reset, after
        one reset of all envs without options).
        """
        self._actions = None  # a pending step_async is cancelled, as VecEnv.reset documents
        seed: Any = self._seed_argument()  # VectorEnv.reset's stubs say int; Sync/AsyncVectorEnv take lists
        groups: list[tuple[dict[str, Any], np.ndarray]] = []
        for i, options in enumerate(self._options):
            for group_options, mask in groups:
                if _same_options(group_options, options):
                    mask[i] = True
                    break
            else:
                mask = np.zeros(self.num_envs, dtype=np.bool_)
                mask[i] = True
                groups.append((options, mask))
        reset_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if len(groups) == 1:
            options = groups[0][0]
            obs, infos = self.venv.reset(seed=seed, options=dict(options) if options else None)
            reset_infos = _unbatch_infos(infos, self.num_envs)
        else:
            if not self._was_reset:
                # Gymnasium 1.4's SyncVectorEnv cannot reset a part of its envs before one full
                # reset (it concatenates the observations of the others, still None). Reset all
                # without options first; seeds make the second reset of an env repeat the first.
                obs, infos = self.venv.reset(seed=seed, options=None)
                reset_infos = _unbatch_infos(infos, self.num_envs)
                groups = [(options, mask) for options, mask in groups if options]
            for options, mask in groups:
                # A fresh dict: Gymnasium pops "reset_mask" from the options it is given.
                obs, infos = self.venv.reset(seed=seed, options={**options, "reset_mask": mask})
                group_infos = _unbatch_infos(infos, self.num_envs)
                for j in np.flatnonzero(mask):
                    reset_infos[j] = group_infos[j]
        self.reset_infos = reset_infos
        self._was_reset = True
        self._reset_seeds()
        self._reset_options()
        # Copied: a vector env built with copy=False returns its own buffer, which the next step
        # overwrites while SB3 still holds the array as the last observation.
        return _copy_obs(obs)

    def _batch_actions(self, actions: np.ndarray) -> Any:
        """SB3's actions as the vector env takes them (Discrete: an int64 array of shape ``(n,)``)."""
        space, n = self.action_space, self.num_envs
        if isinstance(space, (spaces.Discrete, spaces.Box, spaces.MultiDiscrete, spaces.MultiBinary)):
            array = np.asarray(actions)
            shape = (n, *(space.shape or ()))
            if array.size != int(np.prod(shape)):
                raise ValueError(f"actions must have shape {shape} for {n} envs of {space}, got {array.shape}")
            if isinstance(space, spaces.Box):
                return array.reshape(shape).astype(space.dtype, copy=True)
            if not (np.issubdtype(array.dtype, np.integer) or np.issubdtype(array.dtype, np.bool_)):
                if not np.all(np.isfinite(array)) or not np.all(array == np.round(array)):
                    raise ValueError(f"actions of {space} must be integers, got {array.tolist()}")
            return array.reshape(shape).astype(np.int64 if isinstance(space, spaces.Discrete) else space.dtype)
        return actions  # Dict / Tuple actions: SB3's policies do not make them; pass through

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions (one per env) for :meth:`step_wait`."""
        self._actions = self._batch_actions(actions)

    def step_wait(self) -> VecEnvStepReturn:
        """Step every env; return ``(obs, rewards float32, dones bool, infos)`` in SB3's format."""
        if self._actions is None:
            raise RuntimeError("call step_async(actions) before step_wait()")
        actions, self._actions = self._actions, None
        obs, rewards, terminated, truncated, infos = self.venv.step(actions)
        terminated = np.asarray(terminated, dtype=np.bool_).reshape(self.num_envs)
        truncated = np.asarray(truncated, dtype=np.bool_).reshape(self.num_envs)
        dones = terminated | truncated
        final_obs_mask = infos.get("_final_obs")
        final_info_mask = infos.get("_final_info")
        step_infos: list[dict[str, Any]] = []
        infos_of = _unbatch_infos(infos, self.num_envs, skip=_FINAL_KEYS)
        final_infos = _unbatch_infos(infos["final_info"], self.num_envs) if "final_info" in infos else None
        for i in range(self.num_envs):
            info = infos_of[i]
            if dones[i]:
                if "final_obs" not in infos or (final_obs_mask is not None and not final_obs_mask[i]):
                    raise RuntimeError(
                        f"env {i} is done but the vector env gave no info['final_obs'] for it; "
                        "a SAME_STEP vector env must return the final observation there"
                    )
                # SAME_STEP: the top level is the info of the reset that followed; the step's own
                # info is final_info (DummyVecEnv keeps them apart the same way).
                if final_infos is not None and (final_info_mask is None or final_info_mask[i]):
                    self.reset_infos[i] = info
                    info = final_infos[i]
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            if dones[i]:
                info["terminal_observation"] = _copy_obs(_obs_at(infos["final_obs"], i))
            step_infos.append(info)
        rewards = np.array(rewards, dtype=np.float32).reshape(self.num_envs)  # a copy, as DummyVecEnv's
        return _copy_obs(obs), rewards, dones, step_infos

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()

    # ------------------------------------------------------------- render
    def get_images(self) -> Sequence[np.ndarray | None]:
        """One RGB frame per env (the vector env's ``render()``), or ``None`` each unless ``rgb_array``."""
        if self.render_mode != "rgb_array":
            warnings.warn(
                f"The render mode is {self.render_mode}, but get_images() needs 'rgb_array' to obtain images.",
                stacklevel=2,
            )
            return [None] * self.num_envs
        frames = self.venv.render()
        return [None] * self.num_envs if frames is None else list(cast(Sequence[np.ndarray], frames))

    def render(self, mode: str | None = None) -> np.ndarray | None:
        """The envs' frames tiled into one image (``rgb_array``, SB3's ``VecEnv.render``); ``human``
        lets the vector env draw its own windows; ``None`` otherwise.

        :param mode: the render mode; must match the envs' ``render_mode`` (SB3 may show
            ``rgb_array`` frames in an OpenCV window for ``"human"``).
        """
        if self.render_mode == "human" and mode in (None, "human"):
            self.venv.render()
            return None
        return super().render(mode=mode)

    # ---------------------------------------------------------- sub-env access
    def _sub_envs(self) -> list[gym.Env] | None:
        """The single envs, when the vector env holds them in this process (``SyncVectorEnv``)."""
        base = self.venv.unwrapped  # vector wrappers forward none of get_attr / set_attr / call
        return list(base.envs) if isinstance(base, SyncVectorEnv) else None

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        chosen = [int(i) for i in self._get_indices(indices)]
        bad = [i for i in chosen if not 0 <= i < self.num_envs]
        if bad:
            raise ValueError(f"indices must lie in [0, {self.num_envs}), got {bad}")
        return chosen

    def _whole_batch(self, what: str, chosen: list[int]) -> None:
        if sorted(chosen) != list(range(self.num_envs)):
            raise ValueError(
                f"{type(self.venv.unwrapped).__name__} can only {what} all of its {self.num_envs} envs at once, "
                f"got indices {chosen}; use indices=None"
            )

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """``attr_name`` of each chosen env (found through the env's wrappers).

        :param attr_name: the attribute.
        :param indices: the envs (None: all).
        """
        chosen = self._indices(indices)
        sub_envs = self._sub_envs()
        if sub_envs is not None:
            return [sub_envs[i].get_wrapper_attr(attr_name) for i in chosen]
        base = self.venv.unwrapped
        if hasattr(base, "get_attr"):
            values = base.get_attr(attr_name)
            return [values[i] for i in chosen]
        return [getattr(base, attr_name)] * len(chosen)  # a batched env: one attribute for all

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set ``attr_name`` to ``value`` in each chosen env.

        :param attr_name: the attribute.
        :param value: its new value (the same for every chosen env).
        :param indices: the envs (None: all); a subset needs a ``SyncVectorEnv``.
        """
        chosen = self._indices(indices)
        sub_envs = self._sub_envs()
        if sub_envs is not None:
            for i in chosen:
                sub_envs[i].set_wrapper_attr(attr_name, value)
            return
        self._whole_batch("set an attribute of", chosen)
        base = self.venv.unwrapped
        if hasattr(base, "set_attr"):
            # A list, one value per env: a bare list or tuple value would be read as per-env values.
            base.set_attr(attr_name, [value] * self.num_envs)
        else:
            setattr(base, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call ``method_name(*method_args, **method_kwargs)`` in each chosen env; return the results.

        :param method_name: the method (found through the env's wrappers).
        :param method_args: its positional arguments.
        :param indices: the envs (None: all); a subset needs a ``SyncVectorEnv``.
        :param method_kwargs: its keyword arguments.
        """
        chosen = self._indices(indices)
        sub_envs = self._sub_envs()
        if sub_envs is not None:
            return [sub_envs[i].get_wrapper_attr(method_name)(*method_args, **method_kwargs) for i in chosen]
        self._whole_batch("call a method of", chosen)
        base = self.venv.unwrapped
        if hasattr(base, "call"):
            results = base.call(method_name, *method_args, **method_kwargs)
            return [results[i] for i in chosen]
        result = getattr(base, method_name)(*method_args, **method_kwargs)  # a batched env: called once
        return [result] * len(chosen)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """Whether each chosen env is wrapped in ``wrapper_class``; False where that cannot be seen
        from this process (any vector env but a ``SyncVectorEnv``).

        :param wrapper_class: the wrapper, e.g. SB3's ``Monitor``.
        :param indices: the envs (None: all).
        """
        chosen = self._indices(indices)
        sub_envs = self._sub_envs()
        if sub_envs is None:
            return [False] * len(chosen)
        return [is_wrapped(sub_envs[i], wrapper_class) for i in chosen]
