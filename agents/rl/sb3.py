"""Stable-Baselines3 baselines: a small CNN, vectorised seeded envs, PPO/DQN factories, and an adapter
that runs a trained model behind the :class:`agents.Agent` interface.

The models see the belief through :class:`envs.EgocentricCrop` (a uint8 crop centred on the robot,
turned with its heading, plus the trail channel) and use ``CnnPolicy`` with :class:`TinyCNN`, which
runs about twice as fast as NatureCNN on a 2-vCPU machine's CPU (the performance page of the docs).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numba
import numpy as np
import torch
from gymnasium import spaces
from sb3_contrib import MaskablePPO
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecMonitor
from torch import nn

import envs
from agents.base import Agent
from agents.rl.config import ALGORITHM_NAMES, VEC_KINDS  # VEC_KINDS: how make_training_vec_env batches the envs
from agents.rl.crop import CROP3D_KWARGS, CROP_KEYS, CROP_KWARGS, crop_settings
from agents.rl.modelfiles import moved_modules, verify_model_dir
from agents.rl.torch_threads import TorchThreadsByPhase, phase_threads
from agents.rl.vec_env import SB3VecEnvAdapter
from envs import EgocentricCrop, EgocentricCropVector, GridMap
from envs.robot import Action, move
from envs.unwrapped import RobotSeat, planning_env
from envs.wrappers import ObservationCrop
from envs.wrappers3d import Projection25D
from ism._checks import check_positive_int

__all__ = [
    "ALGORITHMS",
    "CROP_KEYS",
    "CROP_KWARGS",
    "DEFAULT_HYPERPARAMS",
    "POLICIES",
    "SB3Agent",
    "SB3Agent3D",
    "TinyCNN",
    "believed_blocked",
    "crop_settings",
    "make_env",
    "make_model",
    "make_training_vec_env",
    "PhasedDQN",
    "PhasedPPO",
    "policy_action",
]

#: The algorithms a run folder may name. ``maskable-ppo`` (sb3-contrib) trains the view-level env
#: (:mod:`envs.views`), built by :mod:`agents.rl.views_agent`, not by :func:`make_model`.
#: The names are :data:`agents.rl.config.ALGORITHM_NAMES` (light, for the scripts' parsers).
ALGORITHMS: dict[str, type[BaseAlgorithm]] = dict(zip(ALGORITHM_NAMES, (PPO, DQN, MaskablePPO)))

#: The SB3 policy each algorithm is trained with (what a hyperparameter file's ``policy`` must say).
POLICIES: dict[str, str] = {"ppo": "CnnPolicy", "dqn": "CnnPolicy", "maskable-ppo": "ViewPolicy"}

#: Hyperparameters per algorithm; PPO's are the ones the shipped model was trained with.
DEFAULT_HYPERPARAMS: dict[str, dict[str, Any]] = {
    "ppo": {
        "n_steps": 128,
        "batch_size": 256,
        "n_epochs": 4,
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "ent_coef": 0.01,
        "clip_range": 0.2,
    },
    "maskable-ppo": {
        "n_steps": 64,
        "batch_size": 64,
        "n_epochs": 4,
        "learning_rate": 3e-4,
        "gamma": 0.95,
        "gae_lambda": 0.95,
        "ent_coef": 0.01,
        "clip_range": 0.2,
    },
    "dqn": {
        "learning_rate": 1e-4,
        "buffer_size": 50_000,
        "learning_starts": 1_000,
        "batch_size": 64,
        "gamma": 0.99,
        "train_freq": 4,
        "target_update_interval": 2_000,
        "exploration_fraction": 0.3,
        "exploration_final_eps": 0.05,
    },
}


class TinyCNN(BaseFeaturesExtractor):
    """Two strided convolutions and a linear layer for crops of at least 8 x 8 pixels.

    :param observation_space: a channels-first uint8 image ``Box``.
    :param features_dim: size of the output features.
    """

    def __init__(self, observation_space: spaces.Box, features_dim: int = 128) -> None:
        super().__init__(observation_space, features_dim)
        channels = observation_space.shape[0]
        self.cnn = nn.Sequential(
            nn.Conv2d(channels, 16, kernel_size=4, stride=4),
            nn.ReLU(),
            nn.Conv2d(16, 32, kernel_size=3, stride=2, padding=1),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            n_flat = self.cnn(torch.zeros(1, *observation_space.shape)).shape[1]
        self.linear = nn.Sequential(nn.Linear(n_flat, features_dim), nn.ReLU())

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.linear(self.cnn(observations))


def make_env(
    env_id: str, env_kwargs: dict[str, Any] | None = None, crop_kwargs: dict[str, Any] | None = None
) -> gym.Env:
    """``gymnasium.make(env_id, **env_kwargs)`` wrapped in :class:`envs.EgocentricCrop` (a 3-D id:
    :class:`envs.wrappers3d.Projection25D`) and SB3's Monitor."""
    env = gym.make(env_id, **(env_kwargs or {}))
    if env_id in envs.ENV3D_IDS:
        return Monitor(Projection25D(env, **(CROP3D_KWARGS if crop_kwargs is None else crop_kwargs)))
    return Monitor(EgocentricCrop(env, **(CROP_KWARGS if crop_kwargs is None else crop_kwargs)))


def ray_env_workers(n_envs: int, env_workers: int | None) -> int:
    """The Ray actors of ``vec="ray"`` (None: one per CPU, at most ``n_envs``); refused unless they
    divide ``n_envs``, or when Ray is not installed (with how to install it)."""
    from agents.common.raycluster import import_ray

    import_ray("vec='ray' (--backend ray)")
    actors = env_workers if env_workers is not None else max(1, min(n_envs, os.cpu_count() or 1))
    if not isinstance(actors, int) or isinstance(actors, bool) or actors < 1 or n_envs % actors:
        raise ValueError(f"env_workers must be a positive integer that divides n_envs={n_envs}, got {actors!r}")
    return actors


def make_training_vec_env(
    env_id: str,
    n_envs: int = 8,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    crop_kwargs: dict[str, Any] | None = None,
    vec: str = "native",
    env_workers: int | None = None,
    ray_address: str | None = None,
) -> VecEnv:
    """``n_envs`` cropped envs as an SB3 ``VecEnv``, env ``i`` seeded with ``seed + i``.

    :param env_id: a registered ``exactmap/`` id.
    :param n_envs: number of envs, >= 1.
    :param seed: env ``i`` is reset with ``seed + i`` at the first reset.
    :param env_kwargs: settings for ``gymnasium.make`` / ``gymnasium.make_vec``.
    :param crop_kwargs: the crop (:data:`CROP_KWARGS` by default).
    :param vec: ``"native"``: the batched env (``gymnasium.make_vec``, one numba call per step),
        cropped by :class:`envs.EgocentricCropVector`, behind :class:`agents.SB3VecEnvAdapter` and
        SB3's ``VecMonitor``; ``"dummy"``: single envs in SB3's ``DummyVecEnv`` (the older path,
        for comparison); ``"subproc"``: single envs in SB3's ``SubprocVecEnv``, one process each
        (one thread each); ``"ray"``: the native batch split over ``env_workers`` Ray actors
        (:class:`agents.rl.ray_vec_env.RayVecEnv`, behind ``VecMonitor``). All give the same episodes.
        The 3-D ids (:data:`envs.ENV3D_IDS`) train on single envs in their 2.5-D crop: ``"native"``
        is ``"dummy"`` for them (their native batch gives no crop, and 1.3x at most here:
        docs/voxels.md), and ``"ray"`` is refused.
    :param env_workers: ``vec="ray"``: the actors (None: one per CPU, at most ``n_envs``), each with
        ``n_envs / env_workers`` envs (it must divide ``n_envs``).
    :param ray_address: ``vec="ray"``: None uses this process's Ray connection or starts a local
        instance; ``"auto"`` / ``"ray://host:port"`` joins a cluster.
    """
    check_positive_int(n_envs, "n_envs")
    if vec not in VEC_KINDS:
        raise ValueError(f"vec must be one of {list(VEC_KINDS)}, got {vec!r}")
    crop = CROP_KWARGS if crop_kwargs is None else crop_kwargs
    venv: VecEnv
    if env_id in envs.ENV3D_IDS:
        if vec == "ray":
            raise ValueError(f"vec='ray' steps the 2-D ids' batches; {env_id} takes 'native', 'dummy' or 'subproc'")
        vec = "dummy" if vec == "native" else vec
    if vec == "ray":
        from agents.rl.ray_vec_env import RayVecEnv  # Ray is an optional extra

        actors = ray_env_workers(n_envs, env_workers)
        venv = VecMonitor(RayVecEnv(env_id, actors, n_envs // actors, None, env_kwargs, crop_kwargs, ray_address))
    elif vec == "dummy":
        venv = DummyVecEnv([lambda: make_env(env_id, env_kwargs, crop_kwargs) for _ in range(n_envs)])
    elif vec == "subproc":
        venv = SubprocVecEnv([lambda: one_thread(make_env, env_id, env_kwargs, crop_kwargs) for _ in range(n_envs)])
    else:
        batch = gym.make_vec(env_id, num_envs=n_envs, **(env_kwargs or {}))
        venv = VecMonitor(SB3VecEnvAdapter(EgocentricCropVector(batch, **crop)))
    venv.seed(seed)
    return venv


def one_thread(make: Callable[..., gym.Env], *args: Any) -> gym.Env:
    """``make(*args)`` in a worker process of its own (``SubprocVecEnv``), which runs one torch and
    one numba thread: the workers share the CPUs."""
    torch.set_num_threads(1)
    numba.set_num_threads(1)
    return make(*args)


def make_model(
    algo: str,
    venv: VecEnv,
    seed: int = 0,
    tensorboard_log: str | None = None,
    *,
    torch_threads: str | int | None = "auto",
    **hyperparams: Any,
) -> BaseAlgorithm:
    """A PPO or DQN model with ``CnnPolicy`` and :class:`TinyCNN` on a cropped vector env.

    :param algo: ``"ppo"`` or ``"dqn"`` (DQN needs the discrete action space).
    :param venv: from :func:`make_training_vec_env`, or built by hand the same way.
    :param seed: seeds the model (torch, the action noise, the replay sampling).
    :param tensorboard_log: a folder for TensorBoard logs (needs the ``tensorboard`` package).
    :param torch_threads: ``"auto"``: every ``learn`` sets torch's threads by phase as
        ``scripts/train.py`` does (:func:`agents.rl.torch_threads.phase_threads` of ``venv``: one
        beside the native batch's numba threads while the envs step, every CPU while the model
        learns); a number: that many in both phases; None: torch's threads are left as they are.
    :param hyperparams: override :data:`DEFAULT_HYPERPARAMS`.
    """
    if algo not in ALGORITHMS or algo == "maskable-ppo":
        raise ValueError(
            f"algo must be one of ['dqn', 'ppo'] (maskable-ppo is built by agents.rl.views_agent.make_views_model), "
            f"got {algo!r}"
        )
    if algo == "dqn" and not isinstance(venv.action_space, spaces.Discrete):
        raise ValueError(f"algo 'dqn' needs a Discrete action space, the env has {venv.action_space}")
    if torch_threads == "auto":
        phases = phase_threads(venv)
    elif torch_threads is None:
        phases = None
    else:
        count = check_positive_int(torch_threads, "torch_threads")
        phases = (count, count)
    params = {**DEFAULT_HYPERPARAMS[algo], **hyperparams}
    policy_kwargs = {"features_extractor_class": TinyCNN, "features_extractor_kwargs": {"features_dim": 128}}
    model = {"ppo": PhasedPPO, "dqn": PhasedDQN}[algo](
        "CnnPolicy",
        venv,
        seed=seed,
        policy_kwargs=policy_kwargs,
        tensorboard_log=tensorboard_log,
        verbose=0,
        device="cpu",
        **params,
    )
    model.thread_phases = phases
    return model


class _ThreadPhases:
    """``learn`` with torch's threads by phase (:class:`agents.rl.torch_threads.TorchThreadsByPhase`
    beside the callbacks given) where ``thread_phases`` is ``(rollout, update)``; torch's thread
    count is left as it was found."""

    thread_phases: tuple[int, int] | None = None

    def learn(self, total_timesteps: int, callback: Any = None, **kwargs: Any) -> Any:
        learn = super().learn  # type: ignore[misc]
        if self.thread_phases is None:
            return learn(total_timesteps, callback=callback, **kwargs)
        given = [] if callback is None else list(callback) if isinstance(callback, list) else [callback]
        given = [c if isinstance(c, BaseCallback) else ConvertCallback(c) for c in given]
        rollout, update = self.thread_phases
        saved = torch.get_num_threads()
        torch.set_num_threads(rollout)
        try:
            phases = CallbackList([TorchThreadsByPhase(rollout, update), *given])
            return learn(total_timesteps, callback=phases, **kwargs)
        finally:
            torch.set_num_threads(saved)


class PhasedPPO(_ThreadPhases, PPO):  # type: ignore[misc]  # learn's signature, loosened
    """SB3's PPO whose ``learn`` sets torch's threads by phase (:func:`make_model`)."""


class PhasedDQN(_ThreadPhases, DQN):  # type: ignore[misc]  # learn's signature, loosened
    """SB3's DQN whose ``learn`` sets torch's threads by phase (:func:`make_model`)."""


class SB3Agent(Agent):
    """A trained SB3 model behind the :class:`agents.Agent` interface.

    The agent crops the raw observation itself, exactly as the model saw it in training (its own
    :class:`envs.wrappers.ObservationCrop`, the pixels of :class:`envs.EgocentricCrop`, trail
    cleared at :meth:`reset`), so it acts in a single env or for one robot of a team (on its seat,
    :meth:`envs.multi.TeamEnv.seat`: one model for every robot is a team's shared policy). Actions are drawn from the
    policy's distribution with the agent's seeded generator (``deterministic=False``), or are its
    mode.

    With ``guard=True`` (discrete actions only) the agent never drives forward into what it believes
    is a wall: when the forward step would hit a cell of the belief above 0.5 (more likely occupied
    than free, :func:`believed_blocked`), forward gets probability 0 and the policy's turns share
    the rest. It reads the belief the policy is shown, never the true map; an obstacle it has not
    seen yet can still be hit.

    :param env: the raw env (the ``Dict`` observation) the agent acts in, or a team's robot seat.
    :param model: a trained PPO or DQN model on the crop.
    :param crop_kwargs: the crop the model was trained on.
    :param deterministic: take the most likely action instead of sampling.
    :param guard: mask the forward action where the belief says it would hit (discrete actions).
    :param name: label for tables.
    """

    def __init__(
        self,
        env: gym.Env | RobotSeat,
        model: BaseAlgorithm,
        crop_kwargs: dict[str, Any] | None = None,
        deterministic: bool = False,
        guard: bool = False,
        name: str = "ppo",
    ) -> None:
        super().__init__(env)
        self.model = model
        self.name = name
        self.deterministic = bool(deterministic)
        self.crop = ObservationCrop(self.env, **(CROP_KWARGS if crop_kwargs is None else crop_kwargs))
        check_model_fits(model, self.crop.observation_space, self.action_space, "crop")
        if not isinstance(guard, bool):
            raise TypeError(f"guard must be a bool, got {guard!r}")
        if guard and not isinstance(self.action_space, spaces.Discrete):
            raise ValueError(f"guard needs discrete actions (forward, left, right), the env has {self.action_space}")
        self.guard = guard
        self.guarded = 0  # steps of the episode where the guard took forward away

    @classmethod
    def load(
        cls, run_dir: str | Path, env: gym.Env | RobotSeat, model_file: str = "model.zip", **kwargs: Any
    ) -> SB3Agent:
        """The model of a run folder of ``scripts/train.py`` (its ``config.json`` names the algorithm and crop).

        The folder is checked first (:func:`agents.rl.modelfiles.verify_model_dir`: the files it must
        hold, their form, the shipped model's hash). Loading an SB3 model unpickles objects stored
        in it, which can run code: load only models from sources you trust.
        """
        config, path = verify_model_dir(run_dir, model_file, ALGORITHMS)
        with moved_modules():
            model = ALGORITHMS[config["algo"]].load(path, device="cpu")
        kwargs.setdefault("name", config["algo"])
        return cls(env, model, config.get("crop_kwargs", CROP_KWARGS), **kwargs)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.crop.clear_trail()
        self.guarded = 0

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any] | None = None) -> Any:
        image = self.crop.observation(obs)
        if self.guard and believed_blocked(self.env, obs):
            self.guarded += 1
            return self._act_without_forward(image)
        return policy_action(self.model, image, self.action_space, self.rng, self.deterministic)

    def _distribution(self, image: np.ndarray) -> Any:
        return _distribution(self.model, image)

    def _act_without_forward(self, image: np.ndarray) -> int:
        """A turn: the policy's most likely one, or one drawn by the policy's odds of the two."""
        if isinstance(self.model, PPO):
            scores = self._distribution(image).probs[0].numpy().astype(np.float64)
        else:  # DQN: its Q-values, of which only the order is used
            policy: Any = self.model.policy
            with torch.no_grad():
                tensor, _ = policy.obs_to_tensor(image)
                scores = policy.q_net(tensor)[0].numpy().astype(np.float64)
        turns = np.array([Action.LEFT, Action.RIGHT])
        if self.deterministic or not isinstance(self.model, PPO):
            return int(turns[np.argmax(scores[turns])])
        odds = scores[turns]
        total = odds.sum()
        return int(self.rng.choice(turns, p=odds / total if total > 0.0 else None))


def check_model_fits(model: BaseAlgorithm, observations: spaces.Space, actions: spaces.Space, crop: str) -> None:
    """Refuse a model whose input is not the ``crop``'s observations or whose actions are not the env's."""
    if observations.shape != model.observation_space.shape:
        raise ValueError(
            f"the model expects observations of shape {model.observation_space.shape}, the {crop} gives "
            f"{observations.shape}; pass the crop_kwargs it was trained with"
        )
    if model.action_space != actions:
        raise ValueError(f"the model acts in {model.action_space}, the env in {actions}")


def _distribution(model: BaseAlgorithm, image: np.ndarray) -> Any:
    """A PPO policy's action distribution at ``image``: Categorical (Discrete) or Normal (Box)."""
    policy: Any = model.policy  # an ActorCriticCnnPolicy
    with torch.no_grad():
        tensor, _ = policy.obs_to_tensor(image)
        return policy.get_distribution(tensor).distribution


def policy_action(
    model: BaseAlgorithm, image: np.ndarray, action_space: spaces.Space, rng: np.random.Generator, deterministic: bool
) -> Any:
    """The model's action at ``image``: drawn from a PPO policy's distribution with ``rng`` (a
    continuous action clipped into the box), or its mode (``deterministic``, and DQN's greedy one)."""
    if deterministic or not isinstance(model, PPO):
        action, _ = model.predict(image, deterministic=True)  # DQN: the greedy action
        return int(action) if isinstance(action_space, spaces.Discrete) else action
    dist = _distribution(model, image)
    if isinstance(action_space, spaces.Discrete):
        probs = dist.probs[0].numpy().astype(np.float64)
        return int(rng.choice(probs.size, p=probs / probs.sum()))
    mean, std = dist.mean[0].numpy(), dist.stddev[0].numpy()
    action = mean + std * rng.standard_normal(mean.shape)
    box = cast(spaces.Box, action_space)  # not Discrete: the continuous envs' Box
    return np.clip(action, box.low, box.high).astype(np.float32)


class SB3Agent3D:
    """A trained SB3 model acting in a 3-D env (:mod:`envs.explore3d`) through the 2.5-D crop it
    was trained on (its own :class:`envs.wrappers3d.Projection25D` over the env, used for its
    pixels only, its trail cleared at :meth:`reset`). Actions as :class:`SB3Agent` draws them.

    :param env: the 3-D env the agent acts in.
    :param model: a trained PPO or DQN model on the crop (``scripts/train.py --env`` a 3-D id).
    :param crop_kwargs: the crop the model was trained on.
    :param deterministic: take the most likely action instead of sampling.
    :param name: label for tables.
    """

    def __init__(
        self,
        env: gym.Env,
        model: BaseAlgorithm,
        crop_kwargs: dict[str, Any] | None = None,
        deterministic: bool = False,
        name: str = "ppo",
    ) -> None:
        self.model, self.name, self.deterministic = model, name, bool(deterministic)
        self.action_space = env.action_space
        self.crop = Projection25D(env, **(CROP3D_KWARGS if crop_kwargs is None else crop_kwargs))
        check_model_fits(model, self.crop.observation_space, self.action_space, "2.5-D crop")
        self.rng = np.random.default_rng()

    @classmethod
    def load(cls, run_dir: str | Path, env: gym.Env, model_file: str = "model.zip", **kwargs: Any) -> SB3Agent3D:
        """The model of a run folder of ``scripts/train.py`` on a 3-D id, checked as :meth:`SB3Agent.load` checks it."""
        config, path = verify_model_dir(run_dir, model_file, ALGORITHMS)
        trained_on, here = config.get("env_id"), getattr(env.spec, "id", None)
        if trained_on not in envs.ENV3D_IDS:
            raise ValueError(f"{run_dir} holds a model of {trained_on!r}, not of a 3-D id {envs.ENV3D_IDS}")
        if here is not None and here != trained_on:  # the same actions mean other moves (tilt or climb)
            raise ValueError(f"{run_dir} holds a model of {trained_on}, not of {here}: train one on {here}")
        with moved_modules():
            model = ALGORITHMS[config["algo"]].load(path, device="cpu")
        kwargs.setdefault("name", config["algo"])
        return cls(env, model, config.get("crop_kwargs", CROP3D_KWARGS), **kwargs)

    def reset(self, seed: int | None = None) -> None:
        """Reseed the agent's generator and clear the crop's trail, for a new episode."""
        self.rng = np.random.default_rng(seed)
        self.crop.clear_trail()

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any] | None = None) -> Any:
        """The policy's action at the 2.5-D crop of ``obs``."""
        return policy_action(self.model, self.crop.observation(obs), self.action_space, self.rng, self.deterministic)


def believed_blocked(env: gym.Env | RobotSeat, obs: dict[str, np.ndarray], threshold: float = 0.5) -> bool:
    """True when the forward step would hit a cell the belief holds more likely occupied than free.

    The move is checked as the env checks a move (:func:`envs.robot.move`: the robot's disk swept
    along the step), but against the cells of ``obs["map"]`` above ``threshold`` instead of the
    true map; cells beyond the grid count as walls, as in the env.

    The observed pose is float32, the env's float64. A robot may stand exactly one radius from a
    wall (the env counts an overlap, not a touch), and the rounding of its pose to float32 can
    turn that touch into an overlap of a fraction of a micrometre, after which every forward step
    would look blocked and the robot would turn in place for the rest of the episode. So the disk
    checked is smaller by four float32 roundings of the pose's coordinates: a touch stays a touch,
    and any step that moves into a wall still hits it.
    """
    base = planning_env(env)
    frame = base.frame
    prob = obs["map"][0][frame.window]  # the episode's own map (with map_sources, inside a canvas)
    x, y, c, s = (float(v) for v in obs["pose"])
    slack = 2.0**-22 * max(1.0, abs(x), abs(y))  # 4 units in the last place of a float32 coordinate
    believed = GridMap(prob > threshold, frame.resolution_m, frame.origin_m, name="belief")
    _, hit = move(believed, (x, y, math.atan2(s, c)), base.config.step_m, 0.0, base.config.robot_radius_m - slack)
    return hit
