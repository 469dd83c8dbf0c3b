"""The learned view agent: a MaskablePPO policy over :mod:`envs.views`' candidates, and how it is trained.

- :class:`ViewExtractor`: the features of the view-level observation (a small CNN on the crop,
  another on the overview, one shared MLP per candidate row, concatenated).
- :class:`ViewPolicy`: sb3-contrib's masked actor-critic whose action head scores every candidate
  with one shared network (:class:`CandidateScorer`), so a slot is judged by what is in it, not
  by its position: what is learnt about one slot holds for all.
- :func:`make_views_vec_env` and :func:`make_views_model`: what ``scripts/train.py --algo
  maskable-ppo`` trains (sb3-contrib's ``MaskablePPO`` with :class:`ViewPolicy` on SB3's
  ``DummyVecEnv`` of view envs; the native batch steps the physics of all slots at once, but a
  view-step runs the planner of one slot in Python, so there is nothing to batch).
- :class:`ViewAgent`: the trained policy behind the :class:`agents.Agent` interface on the base
  env's observation. At each decision it builds the candidates and features through the same
  :class:`envs.views.ViewDriver` as the env, asks the policy (masked), and follows the path.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from sb3_contrib import MaskablePPO
from sb3_contrib.common.maskable.policies import MaskableMultiInputActorCriticPolicy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv
from torch import nn

import envs  # noqa: F401  (registers the ids)
from agents.base import Agent
from agents.rl.modelfiles import SHIPPED_VIEWS_DIR, moved_modules, verify_model_dir
from agents.rl.sb3 import TinyCNN, one_thread
from envs.navigation.candidates import FEATURES, VIEW_DEFAULTS, ViewDriver
from envs.unwrapped import base_env
from ism._checks import check_positive_int

__all__ = [
    "SHIPPED_VIEWS",
    "VIEW_ALGORITHMS",
    "CandidateScorer",
    "ViewAgent",
    "ViewExtractor",
    "ViewPolicy",
    "driver_settings",
    "make_views_model",
    "make_views_vec_env",
]

#: The shipped view model (what ``--agents ppo-views`` loads), trained on ``exactmap/ExploreViews-v0``;
#: its hash is checked on loading (:mod:`agents.rl.modelfiles`).
SHIPPED_VIEWS = SHIPPED_VIEWS_DIR

#: The algorithms a view-level run folder may name.
VIEW_ALGORITHMS: dict[str, type[MaskablePPO]] = {"maskable-ppo": MaskablePPO}

#: The env settings that shape what the policy sees and how the driver drives (the rest is reward).
DRIVER_KEYS = ("n_candidates", "max_sub_steps", "min_gain_bits", "crop_size", "overview_size")


class ViewExtractor(BaseFeaturesExtractor):
    """Features of ``{"crop", "overview", "candidates"}``: :class:`agents.TinyCNN` on each image and a
    shared two-layer MLP on each candidate row (so every slot is read the same way), concatenated.

    :param observation_space: the view env's ``Dict`` space.
    :param crop_dim: features of the crop.
    :param overview_dim: features of the overview.
    :param candidate_dim: features per candidate.
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        crop_dim: int = 128,
        overview_dim: int = 64,
        candidate_dim: int = 32,
        relative: bool = False,
    ) -> None:
        n_features = len(FEATURES)
        boxes = cast(dict[str, spaces.Box], observation_space.spaces)  # the view env's Dict of Boxes
        k = boxes["candidates"].shape[0] // n_features
        super().__init__(observation_space, crop_dim + overview_dim + k * candidate_dim)
        #: The layout of the features: ``context_dim`` of context, then ``k`` rows of ``row_dim``.
        self.context_dim, self.k, self.row_dim = crop_dim + overview_dim, k, candidate_dim
        #: Each row also sees itself against the other valid rows (:meth:`row_inputs`).
        self.relative = bool(relative)
        self.crop = TinyCNN(boxes["crop"], crop_dim)
        self.overview = TinyCNN(boxes["overview"], overview_dim)
        n_inputs = 3 * n_features if self.relative else n_features
        self.rows = nn.Sequential(
            nn.Linear(n_inputs, candidate_dim), nn.ReLU(), nn.Linear(candidate_dim, candidate_dim), nn.ReLU()
        )

    def row_inputs(self, candidates: torch.Tensor) -> torch.Tensor:
        """``(batch, k, features)`` rows; with ``relative``, each row beside its differences from the
        largest and the smallest value of each feature over the valid rows, and its rank (the slot
        index over ``k``) in place of the second validity flag: what makes a slot good is mostly how
        it compares with the others (a greedy choice is the row with the largest utility)."""
        rows = candidates.reshape(-1, self.k, len(FEATURES))
        if not self.relative:
            return rows
        valid = rows[..., -1:] > 0.5
        big = torch.finfo(rows.dtype).max
        top = torch.where(valid, rows, -big).amax(dim=1, keepdim=True)
        low = torch.where(valid, rows, big).amin(dim=1, keepdim=True)
        over, under = torch.where(valid, rows - top, 0.0), torch.where(valid, rows - low, 0.0)
        rank = torch.arange(self.k, dtype=rows.dtype, device=rows.device).expand(rows.shape[0], -1) / self.k
        under[..., -1] = rank
        return torch.cat([rows, over, under], dim=-1)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        rows = self.rows(self.row_inputs(observations["candidates"])).flatten(1)
        return torch.cat([self.crop(observations["crop"]), self.overview(observations["overview"]), rows], dim=1)


class CandidateScorer(nn.Module):
    """One logit per slot: a shared MLP on the slot's row features beside a projection of the context.

    :param context_dim: the context features at the start of the input.
    :param k: the slots.
    :param row_dim: the features of each slot, after the context.
    :param hidden: hidden units of the scoring MLP.
    """

    def __init__(self, context_dim: int, k: int, row_dim: int, hidden: int = 64) -> None:
        super().__init__()
        self.context_dim, self.k, self.row_dim = context_dim, k, row_dim
        self.context = nn.Sequential(nn.Linear(context_dim, row_dim), nn.ReLU())
        self.score = nn.Sequential(nn.Linear(2 * row_dim, hidden), nn.ReLU(), nn.Linear(hidden, 1))
        head = cast(nn.Linear, self.score[-1])
        nn.init.orthogonal_(head.weight, gain=0.01)  # near-uniform at the start, as SB3's heads
        nn.init.zeros_(head.bias)

    def forward(self, latent: torch.Tensor) -> torch.Tensor:
        context = self.context(latent[:, : self.context_dim])
        rows = latent[:, self.context_dim :].reshape(-1, self.k, self.row_dim)
        both = torch.cat([rows, context[:, None, :].expand(-1, self.k, -1)], dim=-1)
        return self.score(both).squeeze(-1)


class ViewPolicy(MaskableMultiInputActorCriticPolicy):
    """``MaskableMultiInputActorCriticPolicy`` with :class:`CandidateScorer` as its action head.

    It needs :class:`ViewExtractor` and an empty policy ``net_arch`` (``{"pi": [], ...}``), so that
    the head reads the extractor's layout; the value head is SB3's.
    """

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        extractor = self.features_extractor
        if not isinstance(extractor, ViewExtractor) or self.mlp_extractor.latent_dim_pi != extractor.features_dim:
            raise ValueError("ViewPolicy needs features_extractor_class=ViewExtractor and net_arch={'pi': [], ...}")
        self.action_net = CandidateScorer(extractor.context_dim, extractor.k, extractor.row_dim)
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]  # SB3's Adam takes lr


def make_views_vec_env(
    env_id: str, n_envs: int = 4, seed: int = 0, env_kwargs: dict[str, Any] | None = None, subproc: bool = False
) -> VecEnv:
    """``n_envs`` view envs (``gymnasium.make(env_id, **env_kwargs)`` in SB3's Monitor) in a ``DummyVecEnv``,
    or with ``subproc`` a ``SubprocVecEnv`` (each env in its own process, one torch and numba
    thread there: the view-steps run in parallel, the same episodes as the ``DummyVecEnv``'s);
    env ``i`` seeded with ``seed + i`` at the first reset (``MaskablePPO`` reads their ``action_masks``)."""
    check_positive_int(n_envs, "n_envs")
    kwargs = dict(env_kwargs or {})
    if subproc:
        venv: VecEnv = SubprocVecEnv([lambda: one_thread(_monitored, env_id, kwargs) for _ in range(n_envs)])
    else:
        venv = DummyVecEnv([lambda: _monitored(env_id, kwargs) for _ in range(n_envs)])
    venv.seed(seed)
    return venv


def _monitored(env_id: str, kwargs: dict[str, Any]) -> gym.Env:
    return Monitor(gym.make(env_id, **kwargs))


def make_views_model(
    venv: VecEnv, seed: int = 0, tensorboard_log: str | None = None, **hyperparams: Any
) -> MaskablePPO:
    """A ``MaskablePPO`` with :class:`ViewPolicy` and :class:`ViewExtractor` on a view-level vector env.

    :param hyperparams: ``MaskablePPO`` arguments (``policy_kwargs`` are merged over the extractor's).
    """
    policy_kwargs = {
        "features_extractor_class": ViewExtractor,
        "features_extractor_kwargs": {"relative": True},
        "net_arch": {"pi": [], "vf": [128]},
    }
    policy_kwargs.update(hyperparams.pop("policy_kwargs", None) or {})
    return MaskablePPO(
        ViewPolicy,
        venv,
        seed=seed,
        policy_kwargs=policy_kwargs,
        tensorboard_log=tensorboard_log,
        verbose=0,
        device="cpu",
        **hyperparams,
    )


def driver_settings(env_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """The :data:`DRIVER_KEYS` of a view env's settings, defaults filled in."""
    given = env_kwargs or {}
    return {key: given.get(key, VIEW_DEFAULTS[key]) for key in DRIVER_KEYS}


class ViewAgent(Agent):
    """A trained view-level policy on the base env (module docstring).

    Each low-level step runs the driver (:meth:`envs.views.ViewDriver.next_action`); when it asks
    for a decision, the policy picks a slot among the valid ones. With ``deterministic`` (the
    default) the slot is the policy's most likely valid one: a decision sends the robot on a whole
    trip, so a sampled poor choice costs many steps. Otherwise it is drawn from the masked
    distribution with the agent's seeded generator.

    :param env: the base env (``Dict`` belief and pose) the agent acts in, any ``exactmap/`` id.
    :param model: a trained ``MaskablePPO`` on the view env.
    :param view_settings: the driver settings it was trained with (:func:`driver_settings`).
    :param deterministic: take the most likely slot.
    :param name: label for tables.
    """

    def __init__(
        self,
        env: gym.Env,
        model: MaskablePPO,
        view_settings: dict[str, Any] | None = None,
        deterministic: bool = True,
        name: str = "ppo-views",
    ) -> None:
        super().__init__(env)
        self.model = model
        self.name = name
        self.deterministic = bool(deterministic)
        self.decision_times_s: list[float] = []
        self.driver = ViewDriver(base_env(self.env), **driver_settings(view_settings))
        for key, space in self.driver.observation_space.spaces.items():
            theirs = (
                model.observation_space.spaces.get(key) if isinstance(model.observation_space, spaces.Dict) else None
            )
            if theirs is None or theirs.shape != space.shape:
                raise ValueError(
                    f"the model expects observations {model.observation_space}, the driver gives "
                    f"{self.driver.observation_space}; pass the view settings it was trained with"
                )
        if model.action_space != self.driver.view_action_space:
            raise ValueError(
                f"the model chooses in {model.action_space}, the driver offers {self.driver.view_action_space}"
            )

    @classmethod
    def load(cls, run_dir: str | Path, env: gym.Env, model_file: str = "model.zip", **kwargs: Any) -> ViewAgent:
        """The model of a ``scripts/train.py --algo maskable-ppo`` run folder (checked first, as
        :meth:`agents.SB3Agent.load` does; an SB3 model file can run code when loaded)."""
        config, path = verify_model_dir(run_dir, model_file, VIEW_ALGORITHMS)
        with moved_modules():
            model = VIEW_ALGORITHMS[config["algo"]].load(path, device="cpu")
        return cls(env, model, config.get("env_kwargs") or {}, **kwargs)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.driver.reset(seed)
        # The time of each act call of the episode that made a decision (the candidates, the view
        # observation and the policy's forward pass), as the planners' Navigator.decision_times_s.
        self.decision_times_s = []

    @property
    def done(self) -> bool:
        return self.driver.done

    def choose_slot(self, view_obs: dict[str, np.ndarray], mask: np.ndarray) -> int:
        """The policy's slot for a view-level observation and its mask.

        The forward pass runs on one torch thread: it is far too small to gain from two, and a torch
        thread that shares a core with a busy one makes it 10-100x slower here (the planner's numba
        kernels, other processes; the performance page of the docs).
        """
        policy = self.model.policy
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            with torch.no_grad():
                tensor, _ = policy.obs_to_tensor(view_obs)
                dist = policy.get_distribution(tensor, action_masks=mask[None])
                categorical: Any = dist.distribution  # a masked Categorical
                probs = categorical.probs[0].numpy().astype(np.float64)
        finally:
            torch.set_num_threads(threads)
        probs[~mask] = 0.0
        if self.deterministic:
            return int(np.argmax(probs))
        return int(self.rng.choice(probs.size, p=probs / probs.sum()))

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any] | None = None) -> Any:
        t0 = time.perf_counter()
        action = self.driver.next_action(obs, info)
        if action is None:
            view_obs = self.driver.observation(obs)
            action = self.driver.choose(self.choose_slot(view_obs, self.driver.decision.valid))
            self.decision_times_s.append(time.perf_counter() - t0)
        return action
