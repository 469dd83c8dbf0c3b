"""Choosing among candidate views: the decision-level env ``exactmap/ExploreViews-v0`` and its driver.

The learned explorers that beat hand-written planners decide *where to go next* and leave the
driving to a planner (ARiADNE chooses graph nodes, Explore-Bench goal points). Here the choice is
among the information-gain planner's own candidate views, each with its expected information gain
in bits from the exact model.

**Why the env lives in ``agents``.** A view-step needs the candidates, the path planner, the path
follower, the body memory and the livelock guard of :mod:`agents.planner` and
:mod:`agents.infogain`. The layering (``agents -> envs -> ism``) forbids ``envs`` from importing
them, and moving all that machinery down would split the planners across two packages. So the env
is defined here, next to the planners, and :mod:`envs.registration` registers it by a string entry
point (``"agents.views:ExploreViewsEnv"``): ``gymnasium.make("exactmap/ExploreViews-v0")`` works
once ``import envs`` has run, and imports this module only then. The env and the learned agent
(:class:`agents.views_agent.ViewAgent`) both drive through one :class:`ViewDriver`, so their
candidates, features and low-level actions come from one implementation.

**A view-step.** The action ``k`` of ``Discrete(K)`` sends the robot to candidate ``k``. The
driver (the information-gain planner with ``n_candidates=K``, its goal chosen by the action)
plans and follows a path there, one low-level step of the base env at a time (the same physics,
scan and ISM update as the base id), until the goal is reached, becomes useless (its view's gain
falls below ``keep_fraction`` of what it promised, or below ``min_gain_bits``), unreachable or
stalled (the planners' rules, :mod:`agents.planner`), until ``max_sub_steps`` low-level steps have
passed, or until the base episode ends. While the planners' livelock guard has given up, the robot
turns in place as the planners do, and the view-step lasts until the guard sees progress or the
episode ends.

**Candidates** (at most ``K``, 16 by default): one per frontier region (its best reachable cell),
then seeded samples of the reachable passable cells (:meth:`agents.InfoGainAgent.candidate_places`),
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
that the evaluation harness scores (:mod:`agents.evaluation`), negated and times ``auc_scale``: a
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

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from PIL import Image

from agents.base import base_env
from agents.gridplan import PlanOptions
from agents.infogain import InfoGainAgent
from agents.planner import Belief, Goal
from envs import ActiveMappingEnv, EgocentricCrop
from ism._checks import check_finite_scalar, check_positive_int

__all__ = [
    "FEATURES",
    "VIEW_DEFAULTS",
    "VIEW_REWARDS",
    "ExploreViewsEnv",
    "ViewCandidates",
    "ViewDriver",
    "make_views_env",
    "make_views_folder_env",
]

#: The per-candidate feature columns, in order. Distances are in units of the sensor's maximum
#: range ``R``; bits and cells enter as ``log2(1 + x) / 10`` (1023 bits is 1.0).
FEATURES: dict[str, str] = {
    "ahead": "the candidate's position ahead of the robot (robot frame), / R, clipped to [-10, 10]",
    "left": "its position to the robot's left (robot frame), / R, clipped to [-10, 10]",
    "path": "the planned path length to it, / R, clipped to [0, 10]",
    "gain": "the expected information gain of its best view (the banded gain, bits), log2(1 + bits) / 10",
    "frontier": "the size of the frontier region it was chosen for (cells; 0 for a sampled place), log2(1 + n) / 10",
    "cos_heading": "cosine of its view heading relative to the robot's (0 for a sensor that sees all around)",
    "sin_heading": "sine of the same (0 for a sensor that sees all around)",
    "utility": "the planner's utility, gain * exp(-0.25 * path_m) (agents.InfoGainAgent's cost_per_m), "
    "log2(1 + bits) / 10",
    "valid": "1 for a valid slot (a real candidate promising at least min_gain_bits, or the spin), else 0",
}
_N_FEATURES = len(FEATURES)
_DIST_CLIP = 10.0

#: The view env's own settings and their defaults (every other keyword goes to the base id).
VIEW_DEFAULTS: dict[str, Any] = {
    "n_candidates": 16,
    "cost_per_m": 0.1,
    "invalid_penalty": 0.1,
    "max_sub_steps": 60,
    "min_gain_bits": 2.0,
    "crop_size": 48,
    "overview_size": 36,
    "reward": "entropy",
    "auc_scale": 100.0,
}

#: The view env's rewards (module docstring).
VIEW_REWARDS = ("entropy", "auc")


class _NeedGoal(Exception):
    """Raised inside :meth:`PlanningAgent.act` when it asks for a new goal: the policy must choose."""


def _log_bits(x: np.ndarray) -> np.ndarray:
    return np.log2(1.0 + np.maximum(x, 0.0)) / 10.0


@dataclass
class ViewCandidates:
    """The ``K`` slots of one decision.

    :param cells: int ``(K, 2)`` grid cells (``-1`` rows for padding).
    :param headings: ``(K,)`` the heading of each view (radians).
    :param gains: ``(K,)`` expected information gain of each view, bits.
    :param path_m: ``(K,)`` path length from the robot.
    :param frontier_cells: ``(K,)`` size of the frontier region of each (0 for sampled places).
    :param utility: ``(K,)`` the planner's utility.
    :param valid: bool ``(K,)``: the action mask.
    :param spin: True when no candidate is valid and slot 0 is the spin.
    :param features: float32 ``(K, len(FEATURES))``.
    """

    cells: np.ndarray
    headings: np.ndarray
    gains: np.ndarray
    path_m: np.ndarray
    frontier_cells: np.ndarray
    utility: np.ndarray
    valid: np.ndarray
    spin: bool
    features: np.ndarray


class ViewDriver(InfoGainAgent):
    """The information-gain planner with its goal chosen from outside: the body of a view-step.

    Call :meth:`next_action` once per low-level observation (after the reset and after every
    step); it returns the next low-level action, or None when the current view-step is over and a
    slot must be chosen among :attr:`current` (the candidates, built then). :meth:`choose` takes
    the slot and returns the first action towards it. The env and the learned agent both run this
    loop, so they see the same candidates and drive the same way.

    :param env: the base env (or a wrapper of it).
    :param n_candidates: ``K``, the slots per decision.
    :param max_sub_steps: low-level steps after which a view-step ends whatever its goal.
    :param min_gain_bits: a view promising less is not a valid slot (and a goal whose view falls
        below it is dropped).
    :param crop_size: side of the egocentric crop, >= 36.
    :param overview_size: side of the whole-map overview, >= 8.
    :param options: planning settings (:class:`agents.gridplan.PlanOptions`).
    :param infogain_kwargs: further :class:`agents.InfoGainAgent` settings (``cost_per_m`` of the
        utility feature, ``keep_fraction``, ``method``, ``n_headings``).
    """

    def __init__(
        self,
        env: gym.Env,
        n_candidates: int = 16,
        max_sub_steps: int = 60,
        min_gain_bits: float = 2.0,
        crop_size: int = 48,
        overview_size: int = 36,
        options: PlanOptions | None = None,
        **infogain_kwargs: Any,
    ) -> None:
        super().__init__(
            env,
            n_candidates=n_candidates,
            min_gain_bits=min_gain_bits,
            options=options,
            name="views",
            **infogain_kwargs,
        )
        self.max_sub_steps = check_positive_int(max_sub_steps, "max_sub_steps")
        self.overview_size = check_positive_int(overview_size, "overview_size")
        if self.overview_size < 8:
            raise ValueError(f"overview_size must be at least 8, got {overview_size}")
        self.crop = EgocentricCrop(self.env, size=check_positive_int(crop_size, "crop_size"), rotate=True, trail=False)
        cfg = self.env.config
        turn = cfg.turn_rad if not cfg.continuous else cfg.omega_max_radps * cfg.dt_s
        #: Low-level steps of the spin: one full turn.
        self.spin_steps = max(1, math.ceil(2.0 * math.pi / turn - 1e-9)) if turn > 0 else 1
        self.range_m = float(cfg.sensor.z_max_m)
        k = self.n_candidates
        self.observation_space = spaces.Dict(
            {
                "crop": self.crop.observation_space,
                "overview": spaces.Box(0, 255, (2, self.overview_size, self.overview_size), np.uint8),
                "candidates": spaces.Box(-_DIST_CLIP, _DIST_CLIP, (k * _N_FEATURES,), np.float32),
            }
        )
        self.view_action_space = spaces.Discrete(k)
        self._reset_views()

    # ------------------------------------------------------------------ state
    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._reset_views()

    def _reset_views(self) -> None:
        self.belief: Belief | None = None
        self.current: ViewCandidates | None = None
        self.sub_steps = 0
        self.spin_left = 0

    def read_belief(self, obs: dict[str, np.ndarray]) -> Belief:
        belief = super().read_belief(obs)
        self.belief = belief  # the belief of the last observation: the one a decision is made on
        return belief

    @property
    def last_belief(self) -> Belief:
        """:attr:`belief`, the belief of the last observation (a RuntimeError before the first)."""
        if self.belief is None:
            raise RuntimeError("no observation read yet: call next_action(obs, info) first")
        return self.belief

    @property
    def decision(self) -> ViewCandidates:
        """:attr:`current`, the decision waiting for a slot (a RuntimeError between decisions)."""
        if self.current is None:
            raise RuntimeError("no decision is waiting: call next_action() until it returns None")
        return self.current

    def _next_goal(self, belief: Belief) -> Goal | None:
        raise _NeedGoal

    # ------------------------------------------------------------------- loop
    def next_action(self, obs: dict[str, np.ndarray], info: dict[str, Any] | None = None) -> Any | None:
        """The next low-level action of the current view-step, or None when a slot must be chosen.

        Runs :meth:`agents.planner.PlanningAgent.act` exactly once on ``obs`` (bump, belief,
        livelock guard, goal checks, path following). At the sub-step limit the goal is dropped
        first (not blacklisted: it may still be worth going to). When a slot must be chosen,
        :attr:`current` holds the candidates of this observation's belief.
        """
        if self.sub_steps >= self.max_sub_steps and self.spin_left == 0:
            self.goal = None
        self.current = None
        try:
            action = self.act(obs, info)
        except _NeedGoal:
            if self.spin_left > 0:
                self.spin_left -= 1
                action = self._go(None)
            else:
                self.current = self.view_candidates(self.last_belief)
                return None
        self.sub_steps += 1
        return action

    def choose(self, slot: int) -> Any:
        """Start the view-step to candidate ``slot`` of :attr:`current`; return its first action.

        :raises RuntimeError: when no slot is to be chosen (:meth:`next_action` did not return None).
        :raises ValueError: for a slot the mask hides.
        """
        cands = self.current
        if cands is None:
            raise RuntimeError("choose() needs a decision: call next_action() until it returns None")
        if not 0 <= slot < self.n_candidates or not cands.valid[slot]:
            raise ValueError(f"slot must be a valid slot, one of {np.flatnonzero(cands.valid).tolist()}, got {slot}")
        self.current = None
        self.sub_steps = 1
        self.decisions += 1
        if cands.spin:
            self.spin_left = self.spin_steps - 1
            return self._go(None)
        cell = (int(cands.cells[slot, 0]), int(cands.cells[slot, 1]))
        heading = None if self.full_view else float(cands.headings[slot])
        goal = Goal(cell=cell, heading_rad=heading, value=float(cands.gains[slot]))
        goal.best_dist_m = float(self.last_belief.dist_m[cell])
        return self._go(goal)

    def _go(self, goal: Goal | None) -> Any:
        """The end of :meth:`agents.planner.PlanningAgent.act` once a goal is chosen (or none is)."""
        self.goal = goal
        self._maneuver = None
        if goal is None:
            self._done = True
            self.last_path = np.zeros((0, 2), dtype=np.int64)
            return self._spin()
        self._done = False
        return self._follow(self.last_belief)

    # ------------------------------------------------------------- candidates
    def view_candidates(self, belief: Belief) -> ViewCandidates:
        """The ``K`` slots on ``belief``: the planner's candidates and gains, sorted and padded (module docstring).

        Like the planners' goal choice, a choice with nothing valid clears the blacklist and looks again.
        """
        cands = self._candidates_once(belief)
        if not cands.valid.any() and self.blacklist:
            self.blacklist.clear()
            cands = self._candidates_once(belief)
        if not cands.valid.any():
            cands.valid[0] = cands.spin = True
            cands.features[0] = 0.0
            cands.features[0, -1] = 1.0
        return cands

    def _candidates_once(self, belief: Belief) -> ViewCandidates:
        k = self.n_candidates
        cells, sizes = self.candidate_places(belief, self.allowed_targets(belief))
        gains, headings = self.view_gains(belief, cells)
        path = belief.dist_m[cells[:, 0], cells[:, 1]] if len(cells) else np.zeros(0)
        utility = gains * np.exp(-self.cost_per_m * path)
        order = np.lexsort((np.arange(len(cells)), -utility))[:k]  # best first; ties keep the planner's order
        n = order.size
        out_cells = np.full((k, 2), -1, dtype=np.int64)
        out = {name: np.zeros(k) for name in ("headings", "gains", "path", "sizes", "utility")}
        out_cells[:n] = cells[order]
        for name, values in (("headings", headings), ("gains", gains), ("path", path), ("sizes", sizes)):
            out[name][:n] = values[order]
        out["utility"][:n] = utility[order]
        valid = np.zeros(k, dtype=bool)
        valid[:n] = out["gains"][:n] >= self.min_gain_bits
        features = np.zeros((k, _N_FEATURES), dtype=np.float32)
        if n:
            x, y, th = belief.pose
            xs, ys = self.cell_centre((out_cells[:n, 0], out_cells[:n, 1]))
            dx, dy = np.asarray(xs) - x, np.asarray(ys) - y
            c, s = math.cos(th), math.sin(th)
            rel = out["headings"][:n] - th
            cols = [
                np.clip((c * dx + s * dy) / self.range_m, -_DIST_CLIP, _DIST_CLIP),
                np.clip((-s * dx + c * dy) / self.range_m, -_DIST_CLIP, _DIST_CLIP),
                np.clip(out["path"][:n] / self.range_m, 0.0, _DIST_CLIP),
                _log_bits(out["gains"][:n]),
                _log_bits(out["sizes"][:n]),
                np.zeros(n) if self.full_view else np.cos(rel),
                np.zeros(n) if self.full_view else np.sin(rel),
                _log_bits(out["utility"][:n]),
                valid[:n].astype(np.float64),
            ]
            features[:n] = np.stack(cols, axis=1)
        return ViewCandidates(
            out_cells,
            out["headings"],
            out["gains"],
            out["path"],
            out["sizes"].astype(np.int64),
            out["utility"],
            valid,
            False,
            features,
        )

    # ------------------------------------------------------------ observation
    def observation(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The view-level observation of base observation ``obs`` at a decision (module docstring)."""
        if self.current is None or self.belief is None:
            raise RuntimeError("observation() is made at a decision: call next_action() until it returns None")
        return {
            "crop": self.crop.observation(obs),
            "overview": self._overview(self.belief, self.current),
            "candidates": self.current.features.reshape(-1).copy(),
        }

    def _overview(self, belief: Belief, cands: ViewCandidates) -> np.ndarray:
        rows, cols = self.shape
        side = max(rows, cols)
        square = np.ones((side, side), dtype=np.float32)  # padded with occupied, like beyond the map
        square[:rows, :cols] = belief.prob
        size = self.overview_size
        small = np.asarray(Image.fromarray(square, mode="F").resize((size, size), Image.Resampling.BOX))
        out = np.zeros((2, size, size), dtype=np.uint8)
        out[0] = np.clip(np.rint(255.0 * small), 0, 255).astype(np.uint8)
        scale = size / side
        marks = cands.cells[cands.valid & (cands.cells[:, 0] >= 0)]
        out[1][(marks[:, 0] * scale).astype(int), (marks[:, 1] * scale).astype(int)] = 128
        r, c = belief.cell
        out[1][int(r * scale), int(c * scale)] = 255
        return out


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
    def driver(self) -> ViewDriver:
        """The driver of the current episode's base env."""
        return self.drivers[self.source]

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
            raise AssertionError("the driver must ask for a goal at the start of an episode")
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
