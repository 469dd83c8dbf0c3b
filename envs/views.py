"""Choosing among candidate views: the decision-level env ``exactmap/ExploreViews-v0``.

The learned explorers that beat hand-written planners decide *where to go next* and leave the
driving to a planner (ARiADNE chooses graph nodes, Explore-Bench goal points). Here the choice is
among the information-gain planner's own candidate views, each with its expected information gain
in bits from the exact model.

**Where it lives.** A view-step needs the candidates, the path planner, the path follower, the
body memory and the livelock guard: :mod:`envs.navigation`, which the planners of
:mod:`agents.planning` build on too. The env and the learned agent
(:class:`agents.rl.views_agent.ViewAgent`) both drive through one
:class:`envs.navigation.candidates.ViewDriver`, so their candidates, features and low-level actions
come from one implementation.

**A view-step.** The action ``k`` of ``Discrete(K)`` sends the robot to candidate ``k``. The
driver (the information-gain planner with ``n_candidates=K``, its goal chosen by the action)
plans and follows a path there, one low-level step of the base env at a time (the same physics,
scan and ISM update as the base id), until the goal is reached, becomes useless (its view's gain
falls below ``keep_fraction`` of what it promised, or below ``min_gain_bits``), unreachable or
stalled (the planners' rules, :mod:`envs.navigation.driver`), until ``max_sub_steps`` low-level steps have
passed, or until the base episode ends. While the planners' livelock guard has given up, the robot
turns in place as the planners do, and the view-step lasts until the guard sees progress or the
episode ends.

**Candidates** (at most ``K``, 16 by default): one per frontier region (its best reachable cell),
then seeded samples of the reachable passable cells
(:meth:`envs.navigation.infogain.InfoGainNavigator.candidate_places`),
each with the heading of its best view; sorted by the planner's utility, best first, and padded.
A candidate is *valid* when it is a real place whose view promises at least ``min_gain_bits``.
When none is, slot 0 is the only valid action, a *spin*: the robot turns in place for one full
turn (``spin_steps`` low-level steps), as a planner with nothing left to do does.

**Observation** ``Dict``:

- ``"crop"``: uint8 ``(1, crop_size, crop_size)``, the belief around the robot turned with its
  heading (:class:`envs.EgocentricCrop` without the trail; 255 is occupied and beyond the map);
- ``"overview"``: uint8 ``(2, overview_size, overview_size)``, the whole map shrunk to a fixed size
  so that distant rooms are visible whatever the map's size: channel 0 the belief (the map padded
  to a square with occupied cells, then box-averaged), channel 1 the robot (255) and the valid
  candidates (128); 36 pixels by default, the least SB3's checker accepts for an image;
- ``"candidates"``: float32 ``(K * 9,)``, one row of 9 per slot, row after row (zeros for
  padding; ``reshape(K, 9)`` gives the table), the columns of :data:`FEATURES`. It is flat because
  SB3's checker wants 1-D vectors beside images.

**Reward** (``reward="entropy"``, the default): the sum of the base env's rewards over the
view-step (``reward_scale`` times the entropy removed, minus its collision penalty) minus
``cost_per_m`` times the metres driven. ``reward="auc"`` makes an episode's return the entropy AUC
that the evaluation harness scores (:mod:`agents.evaluation.runner`), negated and times ``auc_scale``: a
view-step earns ``-auc_scale * sum(H_t) / (budget * H_prior)`` over the region entropies ``H_t``
after each of its low-level steps (an invalid slot's no-op holds ``H`` for its one step), and the
step that ends the episode adds what the rest of the budget would hold, ``H`` times the steps left
less one half (the trapezoid's last half-step). The return is then ``-auc_scale`` times the AUC,
plus ``auc_scale * H_0 / (2 budget H_prior)``, which no action changes (``H_0``: after the reset's
scan). It charges time as the AUC does, so an early, close view can beat a far, large one.
``info`` is the base env's info after the last low-level step plus ``view_steps`` (low-level steps
of this view-step), ``view_entropy_removed_bits``, ``view_path_m``, ``view_collisions``,
``base_reward`` (the summed base rewards), ``slot`` and ``invalid_action``.

**Termination and truncation** are the base env's, counted in low-level steps, so the episode
budget is the planners'. An invalid slot (padded, or below ``min_gain_bits``; :meth:`action_masks`
hides them from ``MaskablePPO``) is a no-op: nothing moves, the reward is ``-invalid_penalty``,
and it counts as one step of the budget so that an unmasked learner's episodes still end.

**Reset** takes the base env's seed and options; the driver's own random choices (the sampled
candidates) are seeded with the same seed, as the evaluation harness seeds an agent.

**Two map sources.** ``mix_with={"base_id": ..., **settings}`` adds a second base env (e.g.
``ExploreFolder-v0`` with the DungeonMaps beside the generated rooms of ``Explore-v0``): a reset
with seed ``s`` uses the second base when ``s mod mix_every == mix_every - 1`` (default 2: every
odd seed), and unseeded resets use it once in every ``mix_every``. A larger ``mix_every`` gives the
second source a smaller share (5: one episode in five), for a source whose episodes cost more.
An unseeded reset counts on from the last reset's seed. The observation does
not depend on the map's size, so one policy learns on both; the reset options go to the base in use.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from envs.env import ActiveMappingEnv
from envs.mapfiles import describe_map_source
from envs.navigation.candidates import VIEW_DEFAULTS, VIEW_REWARDS, ViewDriver
from envs.unwrapped import base_env
from ism._checks import check_finite_scalar, check_positive_int

__all__ = ["ExploreViewsEnv", "make_views_env", "make_views_folder_env"]


class ExploreViewsEnv(gym.Env):
    """Choose where to go next among ``K`` candidate views; a planner drives there (module docstring).

    :param render_mode: None, ``"rgb_array"`` or ``"human"`` (the base env's frames).
    :param base_id: the registered id whose physics, maps and budget the env uses.
    :param n_candidates: ``K``.
    :param cost_per_m: the reward's cost per metre driven.
    :param invalid_penalty: the reward of an invalid slot (a no-op).
    :param max_sub_steps: the most low-level steps of one view-step.
    :param min_gain_bits: a candidate promising fewer bits is not valid.
    :param crop_size: side of the ``"crop"`` image.
    :param overview_size: side of the ``"overview"`` image.
    :param reward: ``"entropy"`` or ``"auc"`` (:data:`VIEW_REWARDS`, module docstring).
    :param auc_scale: ``reward="auc"``: the return is ``-auc_scale`` times the episode's AUC (plus a constant).
    :param mix_with: a second base env, ``{"base_id": ..., **its settings}`` (module docstring).
    :param mix_every: one reset in ``mix_every`` uses ``mix_with``'s base (module docstring).
    :param settings: every other keyword goes to ``gymnasium.make(base_id, ...)``.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        render_mode: str | None = None,
        base_id: str = "exactmap/Explore-v0",
        n_candidates: int = VIEW_DEFAULTS["n_candidates"],
        cost_per_m: float = VIEW_DEFAULTS["cost_per_m"],
        invalid_penalty: float = VIEW_DEFAULTS["invalid_penalty"],
        max_sub_steps: int = VIEW_DEFAULTS["max_sub_steps"],
        min_gain_bits: float = VIEW_DEFAULTS["min_gain_bits"],
        crop_size: int = VIEW_DEFAULTS["crop_size"],
        overview_size: int = VIEW_DEFAULTS["overview_size"],
        mix_with: dict[str, Any] | None = None,
        mix_every: int = 2,
        reward: str = VIEW_DEFAULTS["reward"],
        auc_scale: float = VIEW_DEFAULTS["auc_scale"],
        **settings: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.cost_per_m = check_finite_scalar(cost_per_m, "cost_per_m", nonnegative=True)
        self.invalid_penalty = check_finite_scalar(invalid_penalty, "invalid_penalty", nonnegative=True)
        if reward not in VIEW_REWARDS:
            raise ValueError(f"reward must be one of {list(VIEW_REWARDS)}, got {reward!r}")
        self.reward = reward
        self.auc_scale = check_finite_scalar(auc_scale, "auc_scale", positive=True)
        driver_kwargs: dict[str, Any] = {
            "n_candidates": n_candidates,
            "max_sub_steps": max_sub_steps,
            "min_gain_bits": min_gain_bits,
            "crop_size": crop_size,
            "overview_size": overview_size,
        }
        sources = [(base_id, settings)]
        self.mix_every = check_positive_int(mix_every, "mix_every")
        if self.mix_every < 2:
            raise ValueError(f"mix_every must be an integer of at least 2, got {mix_every!r}")
        if mix_with is not None:
            if not isinstance(mix_with, dict) or "base_id" not in mix_with:
                raise ValueError(f"mix_with must be a dict with a 'base_id' and that env's settings, got {mix_with!r}")
            extra = dict(mix_with)
            sources.append((extra.pop("base_id"), extra))
        self.bases: list[ActiveMappingEnv] = []
        self.drivers: list[ViewDriver] = []
        for source_id, source_settings in sources:
            if not isinstance(source_id, str) or source_id not in gym.registry:
                raise ValueError(f"base_id must be a registered id such as 'exactmap/Explore-v0', got {source_id!r}")
            made = gym.make(source_id, render_mode=render_mode, disable_env_checker=True, **source_settings)
            self.bases.append(base_env(made))
            self.drivers.append(ViewDriver(self.bases[-1], **driver_kwargs))
        self.base_ids = [source_id for source_id, _ in sources]
        self.source = 0
        self.observation_space = self.driver.observation_space
        self.action_space = self.driver.view_action_space
        self._obs: dict[str, np.ndarray] | None = None
        self._base_obs: dict[str, np.ndarray] | None = None
        self._info: dict[str, Any] = {}
        self._seeds = np.random.default_rng()
        self.invalid_actions = 0
        self._turn = 0  # the last reset's seed, or its place after the last seeded one

    @property
    def base(self) -> ActiveMappingEnv:
        """The base env of the current episode."""
        return self.bases[self.source]

    @property
    def config(self) -> Any:
        """The current base env's settings (:class:`envs.EnvConfig`)."""
        return self.base.config

    @property
    def folder(self) -> Any:
        """The current base env's map folder, or None."""
        return self.base.folder

    @property
    def episodes(self) -> Any:
        """Where the current base env's episodes come from (:class:`envs.core.episodes.EpisodeSource`)."""
        return self.base.episodes

    @property
    def driver(self) -> ViewDriver:
        """The driver of the current episode's base env."""
        return self.drivers[self.source]

    def describe_maps(self) -> str:
        """Where the episodes' maps come from: the base env's source, and ``mix_with``'s with its share."""
        first, *mixed = (describe_map_source(b.config, b.folder, b.episodes.sources) for b in self.bases)
        return "".join([first, *(f"\n  and one episode in {self.mix_every}: {line}" for line in mixed)])

    # ----------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Reset the base env (same seed and options) and the driver (same seed); the first decision's observation."""
        super().reset(seed=seed)
        # An unseeded reset takes the turn after the last one: with mix_every 2, the other source.
        turn = seed if seed is not None else self._turn + 1
        self._turn = turn
        source = int(len(self.bases) > 1 and turn % self.mix_every == self.mix_every - 1)
        base_obs, info = self.bases[source].reset(seed=seed, options=options)
        self.source = source
        if seed is not None:
            self._seeds = np.random.default_rng(seed)
            driver_seed = seed
        else:
            driver_seed = int(self._seeds.integers(2**63))
        self.driver.reset(driver_seed)
        self.invalid_actions = 0
        if self.driver.next_action(base_obs, info) is not None:  # an episode starts with no goal
            raise RuntimeError(
                "the view driver chose a goal of its own at the start of an episode; it must ask for one"
            )
        self._base_obs, self._info = base_obs, dict(info)
        self._obs = self.driver.observation(base_obs)
        return self._copy_obs(), self._view_info(info, 0, 0.0, 0.0, 0, 0.0, -1, False)

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        """Drive to candidate ``action`` (a view-step, module docstring)."""
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        slot = self._slot(action)
        if not self.driver.decision.valid[slot]:
            self.invalid_actions += 1
            truncated = self.base.steps + self.invalid_actions >= self.base.config.max_steps
            info = self._view_info(self._info, 0, 0.0, 0.0, 0, 0.0, slot, True)
            if self.reward == "auc":
                held = self._info["region_entropy_bits"]
                penalty = self._auc_reward(held, held, truncated) + self.invalid_penalty
                return self._copy_obs(), -penalty, False, truncated, info
            return self._copy_obs(), -self.invalid_penalty, False, truncated, info
        path0, coll0 = self.base.path_length_m, self.base.collisions
        removed, base_reward, n, held = 0.0, 0.0, 0, 0.0
        low = self.driver.choose(slot)
        while True:
            base_obs, r, terminated, truncated, info = self.base.step(low)
            n += 1
            removed += info["entropy_removed_bits"]
            held += info["region_entropy_bits"]
            base_reward += float(r)
            truncated = truncated or self.base.steps + self.invalid_actions >= self.base.config.max_steps
            low = self.driver.next_action(base_obs, info)
            if low is None or terminated or truncated:
                break
        if self.driver.current is None:  # the episode ended mid-way: the last observation still shows the candidates
            self.driver.current = self.driver.view_candidates(self.driver.last_belief)
        driven = self.base.path_length_m - path0
        self._base_obs, self._info = base_obs, dict(info)
        self._obs = self.driver.observation(base_obs)
        if self.reward == "auc":
            reward = -self._auc_reward(held, info["region_entropy_bits"], terminated or truncated)
        else:
            reward = base_reward - self.cost_per_m * driven
        view = self._view_info(info, n, removed, driven, self.base.collisions - coll0, base_reward, slot, False)
        return self._copy_obs(), float(reward), bool(terminated), bool(truncated), view

    def action_masks(self) -> np.ndarray:
        """Bool ``(K,)``: the valid slots of the current decision (sb3-contrib's ``MaskablePPO`` reads it)."""
        if self._obs is None:
            raise RuntimeError("call reset() before action_masks()")
        return self.driver.decision.valid.copy()

    def render(self) -> np.ndarray | None:
        """The base env's frame (belief, robot, path, last scan, truth)."""
        return self.base.render()

    def close(self) -> None:
        for base in self.bases:
            base.close()

    # ------------------------------------------------------------- internals
    def _auc_reward(self, held: float, last: float, ended: bool) -> float:
        """``auc_scale`` times this view-step's part of the AUC (module docstring): ``held`` is the
        sum of its steps' region entropies, ``last`` the entropy it ended at."""
        budget = self.base.config.max_steps
        if ended:  # the rest of the budget holds the last entropy; the trapezoid halves the final point
            held += (budget - self.base.steps - self.invalid_actions - 0.5) * last
        prior = self.base.prior_region_entropy_bits
        return self.auc_scale * held / (budget * prior) if prior > 0 else 0.0

    def tail_return(self) -> float:
        """``reward="auc"``: the return of holding the current entropy to the end of the budget (minus
        ``auc_scale`` times the AUC of the steps still to come, were nothing more seen): what a
        rollout cut short adds so that every rollout is scored over the same budget."""
        if self._obs is None:
            raise RuntimeError("call reset() before tail_return()")
        return -self._auc_reward(0.0, self._info["region_entropy_bits"], True)

    def _slot(self, action: Any) -> int:
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer, np.ndarray)):
            raise TypeError(f"action must be an integer slot in [0, {self.driver.n_candidates}), got {action!r}")
        if isinstance(action, np.ndarray):
            if action.shape not in ((), (1,)) or not np.issubdtype(action.dtype, np.integer):
                raise TypeError(f"action must be an integer slot in [0, {self.driver.n_candidates}), got {action!r}")
            action = action.reshape(()).item()
        if not 0 <= action < self.driver.n_candidates:
            raise ValueError(f"action must be a slot in [0, {self.driver.n_candidates}), got {int(action)}")
        return int(action)

    def _copy_obs(self) -> dict[str, np.ndarray]:
        assert self._obs is not None  # reset() or step() has just set it
        return {key: value.copy() for key, value in self._obs.items()}

    def _view_info(
        self,
        info: dict[str, Any],
        steps: int,
        removed: float,
        driven: float,
        collisions: int,
        base_reward: float,
        slot: int,
        invalid: bool,
    ) -> dict[str, Any]:
        return {
            **info,
            "view_steps": steps,
            "view_entropy_removed_bits": removed,
            "view_path_m": driven,
            "view_collisions": collisions,
            "base_reward": base_reward,
            "slot": slot,
            "invalid_action": invalid,
            "invalid_actions": self.invalid_actions,
        }


def make_views_env(**kwargs: Any) -> ExploreViewsEnv:
    """The ``exactmap/ExploreViews-v0`` entry point."""
    return ExploreViewsEnv(**kwargs)


def make_views_folder_env(map_dir: str | None = None, **kwargs: Any) -> ExploreViewsEnv:
    """The ``exactmap/ExploreViewsFolder-v0`` entry point: views over ``ExploreFolder-v0``, ``map_dir`` required."""
    if map_dir is None:
        raise TypeError("exactmap/ExploreViewsFolder-v0 needs map_dir=<a folder of map images>")
    kwargs.setdefault("base_id", "exactmap/ExploreFolder-v0")
    return ExploreViewsEnv(map_dir=map_dir, **kwargs)
