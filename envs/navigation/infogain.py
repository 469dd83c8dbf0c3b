"""Next-best-view navigation with the exact model's expected information gain (ism.md section 6).

The information-gain planner (:class:`agents.planning.infogain.InfoGainAgent`) and the view env's
driver (:class:`envs.navigation.candidates.ViewDriver`) are this navigator. At each decision it:

1. draws candidate places: one per frontier region (its best reachable cell, as the frontier agent
   finds it) and, to fill ``n_candidates``, seeded samples of the reachable passable cells;
2. gives each place ``n_headings`` headings (1 for a sensor that sees all around; else enough to
   cover the circle with the field of view) and evaluates the expected information gain of the
   scan it would take there (:func:`ism.gain.scan_gains`, banded by default; every ray with every
   outcome including the max reading, on the belief as it is);
3. goes to the candidate of largest utility (González-Baños and Latombe 2002)::

       utility = gain_bits * exp(-cost_per_m * path_length_m)

   among the candidates whose gain is at least ``relative_gain`` (0.1) of the best one.

The goal is kept while the gain of its own view stays above ``keep_fraction`` of what it was when
chosen (it is re-evaluated every step, one candidate) and above ``min_gain_bits``. The agent is
done when no candidate promises ``min_gain_bits``.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from envs.navigation.driver import Belief, Goal, Navigator
from envs.navigation.frontiers import frontier_regions, frontier_targets
from envs.navigation.gridplan import PlanOptions
from envs.unwrapped import RobotSeat
from ism import OccupancyGrid
from ism._checks import check_finite_scalar, check_fraction, check_positive_int
from ism.gain import GAIN_METHODS, scan_gains

__all__ = ["InfoGainNavigator"]


class InfoGainNavigator(Navigator):
    """Go where the expected information gain, discounted by the path length, is largest (module docstring).

    :param env: the env (or a wrapper of it).
    :param n_candidates: candidate places per decision (frontier places first, then samples).
    :param cost_per_m: exponential discount of the gain per metre of path.
    :param method: ``"banded"`` (fast, with a tested error bound) or ``"exact"``.
    :param min_gain_bits: a view that promises less is not worth going to.
    :param keep_fraction: drop the goal when its view's gain falls below this fraction of its gain
        at the decision.
    :param relative_gain: candidates whose gain is below this fraction of the best candidate's are
        not considered.
    :param n_headings: headings per place; None: 1 for a full-circle sensor, else
        ``ceil(2 pi / fov)``.
    :param options: planning settings (:class:`envs.navigation.gridplan.PlanOptions`).
    :param name: label for tables.
    """

    def __init__(
        self,
        env: gym.Env | RobotSeat,
        n_candidates: int = 100,
        cost_per_m: float = 0.25,
        method: str = "banded",
        min_gain_bits: float = 2.0,
        keep_fraction: float = 0.5,
        relative_gain: float = 0.1,
        n_headings: int | None = None,
        options: PlanOptions | None = None,
        name: str = "infogain",
    ) -> None:
        super().__init__(env, options)
        self.n_candidates = check_positive_int(n_candidates, "n_candidates")
        self.cost_per_m = check_finite_scalar(cost_per_m, "cost_per_m", nonnegative=True)
        if method not in GAIN_METHODS:
            raise ValueError(f"method must be one of {GAIN_METHODS}, got {method!r}")
        self.method = method
        self.min_gain_bits = check_finite_scalar(min_gain_bits, "min_gain_bits", nonnegative=True)
        self.keep_fraction = check_fraction(keep_fraction, "keep_fraction")
        self.relative_gain = check_fraction(relative_gain, "relative_gain")
        cfg = self.env.config
        self.sensor = cfg.sensor
        if method == "banded" and self.sensor.w_short > 0.0:
            raise ValueError(
                f"method 'banded' needs a sensor with w_short == 0, the env's has {self.sensor.w_short}; "
                "use method='exact'"
            )
        if n_headings is None:
            n_headings = 1 if self.full_view else math.ceil(2.0 * math.pi / self.sensor.fov_rad - 1e-9)
        self.n_headings = check_positive_int(n_headings, "n_headings")
        self.angles_rad = self.env.angles_rad
        self.name = name
        self._grid = OccupancyGrid(self.shape, self.resolution_m, self.origin_m, prior=cfg.prior)
        self.last_candidates = np.zeros((0, 3))
        self.last_gains = np.zeros(0)

    def _load(self, belief: Belief) -> OccupancyGrid:
        grid = self._grid
        if (grid.shape, grid.origin_m, grid.resolution_m) != (self.shape, self.origin_m, self.resolution_m):
            # A new episode's map of another geometry (map_sources).
            grid = self._grid = OccupancyGrid(self.shape, self.resolution_m, self.origin_m, prior=self.env.config.prior)
        grid.prob[...] = belief.prob
        return grid

    def candidates(self, belief: Belief, allowed: np.ndarray) -> np.ndarray:
        """Candidate cells ``(k, 2)``: one per frontier region, then seeded samples of ``allowed`` cells."""
        return self.candidate_places(belief, allowed)[0]

    def candidate_places(self, belief: Belief, allowed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`candidates` and, for each, the size in cells of the frontier region it was chosen
        for (0 for a sampled place): what the view-level env (:mod:`envs.views`) shows its policy."""
        regions = frontier_regions(belief, self.options.min_frontier_cells)
        cells, dist = frontier_targets(belief, regions, allowed, self.options.target_reach_m / self.resolution_m)
        reached = np.isfinite(dist)
        front = cells[reached]
        front_sizes = regions.sizes[reached][: self.n_candidates]
        x, y, _ = belief.pose
        pool = allowed.copy()
        pool[tuple(front.T)] = False
        near = self.disk_cells(x, y, self.options.goal_tolerance_m)
        pool &= ~near
        flat = np.flatnonzero(pool)
        n_sample = min(max(self.n_candidates - len(front), 0), flat.size)
        picked = self.rng.choice(flat, size=n_sample, replace=False) if n_sample else np.zeros(0, dtype=np.int64)
        sampled = np.stack(np.unravel_index(picked, self.shape), axis=1) if n_sample else np.zeros((0, 2), np.int64)
        out = np.concatenate([front[: self.n_candidates], sampled]).astype(np.int64)
        sizes = np.concatenate([front_sizes, np.zeros(len(sampled), dtype=np.int64)]).astype(np.int64)
        if not out.size:
            return out.reshape(0, 2), sizes
        keep = ~near[tuple(out.T)]
        return out[keep], sizes[keep]

    def view_gains(self, belief: Belief, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Best gain over the headings of each cell, and that heading."""
        return self.gains_on(self._load(belief), cells)

    def gains_on(self, grid: OccupancyGrid, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`view_gains` on any grid of the env's geometry (the lookahead planner's predicted beliefs)."""
        if len(cells) == 0:
            return np.zeros(0), np.zeros(0)
        xs, ys = self.cell_centre((cells[:, 0], cells[:, 1]))
        headings = np.arange(self.n_headings) * (2.0 * math.pi / self.n_headings) - math.pi
        poses = np.stack(
            [np.repeat(xs, self.n_headings), np.repeat(ys, self.n_headings), np.tile(headings, len(cells))], axis=1
        )
        gains, _ = scan_gains(grid, poses, self.angles_rad, self.sensor, self.method)
        gains = gains.reshape(len(cells), self.n_headings)
        best = np.argmax(gains, axis=1)
        return gains[np.arange(len(cells)), best], headings[best]

    def choose_goal(self, belief: Belief, allowed: np.ndarray) -> Goal | None:
        cells = self.candidates(belief, allowed)
        gains, headings = self.view_gains(belief, cells)
        self.last_candidates = np.column_stack([cells, headings]) if len(cells) else np.zeros((0, 3))
        self.last_gains = gains
        if len(cells) == 0 or gains.max() < self.min_gain_bits:
            return None
        i = self.pick(belief, cells, headings, gains)
        heading = None if self.full_view else float(headings[i])
        return Goal(cell=(int(cells[i, 0]), int(cells[i, 1])), heading_rad=heading, value=float(gains[i]))

    def pick(self, belief: Belief, cells: np.ndarray, headings: np.ndarray, gains: np.ndarray) -> int:
        """The index of the candidate to go to: the largest :meth:`utilities` (a planner that looks
        further, :class:`agents.planning.lookahead.LookaheadAgent`, overrides this alone)."""
        return int(np.argmax(self.utilities(gains, belief.dist_m[cells[:, 0], cells[:, 1]])))

    def utilities(self, gains: np.ndarray, dist_m: np.ndarray) -> np.ndarray:
        """``gain * exp(-cost_per_m * dist)``, ``-inf`` for the views not considered (below
        ``relative_gain`` of the best, or below ``min_gain_bits``)."""
        utility = gains * np.exp(-self.cost_per_m * dist_m)
        # Views far below the best are not worth a trip, however close: on a large map the discount
        # would otherwise keep the robot collecting specks next to it while a room waits further off.
        utility[gains < max(self.min_gain_bits, self.relative_gain * gains.max())] = -np.inf
        return utility

    def goal_is_useful(self, belief: Belief, goal: Goal) -> bool:
        gain, _ = self.view_gains(belief, np.array([goal.cell], dtype=np.int64))
        return bool(gain[0] >= max(self.min_gain_bits, self.keep_fraction * goal.value))
