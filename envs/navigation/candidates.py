"""The candidate views of the view-level env and the driver that takes the robot to one.

:class:`ViewDriver` is the information-gain navigator (:class:`envs.navigation.infogain.InfoGainNavigator`)
with its goal chosen from outside: it lists at most ``K`` candidate views (:class:`ViewCandidates`,
one per frontier region, then seeded samples, each with its expected information gain, sorted by
the planner's utility), describes each by the columns of :data:`FEATURES`, and drives to the one
chosen. The view env (:mod:`envs.views`) and the learned view agent
(:class:`agents.rl.views_agent.ViewAgent`) both drive through it, so their candidates, features and
low-level actions come from one implementation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from PIL import Image

from envs.navigation.driver import Belief, Goal
from envs.navigation.gridplan import PlanOptions
from envs.navigation.infogain import InfoGainNavigator
from envs.unwrapped import base_env
from envs.wrappers import EgocentricCrop
from ism._checks import check_positive_int

__all__ = ["FEATURES", "VIEW_DEFAULTS", "VIEW_REWARDS", "ViewCandidates", "ViewDriver"]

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
    """Raised inside :meth:`envs.navigation.driver.Navigator.act` when it asks for a goal: the policy must choose."""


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


class ViewDriver(InfoGainNavigator):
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
    :param options: planning settings (:class:`envs.navigation.gridplan.PlanOptions`).
    :param infogain_kwargs: further :class:`envs.navigation.infogain.InfoGainNavigator` settings
        (``cost_per_m`` of the utility feature, ``keep_fraction``, ``method``, ``n_headings``).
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
        self.crop = EgocentricCrop(
            base_env(self.env), size=check_positive_int(crop_size, "crop_size"), rotate=True, trail=False
        )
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

        Runs :meth:`envs.navigation.driver.Navigator.act` exactly once on ``obs`` (bump, belief,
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
        """The end of :meth:`envs.navigation.driver.Navigator.act` once a goal is chosen (or none is)."""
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
