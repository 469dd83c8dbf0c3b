"""A planner that looks ahead: a beam search over sequences of candidate views.

The information-gain planner (:mod:`envs.navigation.infogain`) scores each candidate view alone,
``gain * exp(-cost_per_m * path_m)``. That utility is the entropy AUC's own weighting with the
path length as the clock: a bit removed after ``L`` metres counts ``exp(-cost_per_m L)``, so the
views that remove most, soonest, win. Scored alone, two views that see the same room both count
that room, and a view next door wins over the view that would have led on to the rest of the map.

The lookahead planner scores *sequences* of views ``v1, ..., vD``::

    score = sum_k gain_k * exp(-cost_per_m * (L_1 + ... + L_k))

where ``L_k`` is the path length from the view before (the robot, for ``v1``) to ``v_k`` on the
belief's path planner (Dijkstra over the passable cells), and ``gain_k`` is the exact expected
information gain of ``v_k``'s scan (:func:`ism.gain.scan_gains`, banded where the sensor allows)
on the belief *predicted* after the scans of ``v1 ... v_{k-1}``. The predicted scan of a view is
the scan the known map implies: each ray stops at the first cell believed occupied (above the
planner's ``occupied_threshold``) and is a max reading if there is none in range; the belief is
updated with it by the exact ISM (:func:`ism.update_scan`, the sensor's own noise model). What a
view would see of the unknown is thus counted once: the next view's gain is what is left.

The search is a beam search: the first level is the information-gain planner's own evaluation of
every candidate (same candidates, same gains, same filter); the ``branch`` best first views by
their utility are expanded, and at each further level the ``beam`` best sequences are extended by
every remaining candidate, keeping each one's ``branch`` best continuations. The robot goes to the
first view of the best sequence, and re-plans when it gets there, or when that view's own gain
falls below ``keep_fraction`` of what it promised (the belief has changed enough), as the
information-gain planner does. With ``depth=1`` it *is* the information-gain planner.

``budget`` bounds the candidate views scored after the first level, per decision (the first level
always scores all candidates): when the next sequence's extension would pass it, the search stops
and the best sequence so far is taken, so a decision's time is bounded whatever the map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from agents.planning.infogain import InfoGainAgent
from envs.navigation.driver import Belief
from envs.navigation.gridplan import dijkstra, extract_path
from ism import OccupancyGrid, update_scan
from ism._checks import check_finite_scalar, check_positive_int
from ism.raycast import cast_ranges

__all__ = ["LookaheadAgent"]


@dataclass
class _Sequence:
    """Candidate views (indices into the decision's candidates), the score, the path length, and
    the belief predicted before the last view's scan (the scans of the views before it)."""

    views: list[int]
    score: float
    path_m: float
    before: OccupancyGrid
    leg: np.ndarray  # the path's cells from the view before (the robot) to the last view


class LookaheadAgent(InfoGainAgent):
    """Beam search over sequences of views scored by their discounted exact information gain
    (module docstring).

    :param env: the env (or a wrapper of it).
    :param depth: views per sequence (1: the information-gain planner's choice).
    :param branch: continuations kept per sequence (and first views expanded).
    :param beam: sequences extended per level.
    :param budget: candidate views scored per decision after the first level.
    :param route_every_m: also predict a scan every this many metres along the path to each view
        (the robot scans at every step on its way); None: at the views alone.
    :param name: label for tables.
    :param kwargs: the information-gain planner's settings
        (:class:`envs.navigation.infogain.InfoGainNavigator`): ``n_candidates``, ``cost_per_m``,
        ``method``, ``min_gain_bits``, ``keep_fraction``, ``relative_gain``, ``n_headings``,
        ``options``.
    """

    def __init__(
        self,
        env: gym.Env,
        depth: int = 2,
        branch: int = 4,
        beam: int = 4,
        budget: int = 600,
        route_every_m: float | None = None,
        name: str = "lookahead",
        **kwargs,
    ) -> None:
        super().__init__(env, name=name, **kwargs)
        self.depth = check_positive_int(depth, "depth")
        self.branch = check_positive_int(branch, "branch")
        self.beam = check_positive_int(beam, "beam")
        self.budget = check_positive_int(budget, "budget")
        self.route_every_m = (
            None if route_every_m is None else check_finite_scalar(route_every_m, "route_every_m", positive=True)
        )
        # The last decision that chose a goal: its best sequence's cells and the views it scored.
        self.last_sequence: list[tuple[int, int]] = []
        self.last_views_scored = 0

    def pick(self, belief: Belief, cells: np.ndarray, headings: np.ndarray, gains: np.ndarray) -> int:
        first_m = belief.dist_m[cells[:, 0], cells[:, 1]]
        utility = self.utilities(gains, first_m)
        if self.depth > 1:
            return self._search(belief, cells, headings, utility, first_m)
        best = int(np.argmax(utility))
        self.last_sequence, self.last_views_scored = [(int(cells[best, 0]), int(cells[best, 1]))], len(cells)
        return best

    def _search(
        self, belief: Belief, cells: np.ndarray, headings: np.ndarray, utility: np.ndarray, first_m: np.ndarray
    ) -> int:
        """The first view of the best sequence found within the budget."""
        root = self._grid.copy()  # the belief as it is (view_gains loaded it)
        # The observation is float32: its clamped cells round a hair past the grid's clamps.
        np.clip(root.prob, root.p_min, root.p_max, out=root.prob)
        order = [int(i) for i in np.argsort(-utility, kind="stable")[: self.branch] if np.isfinite(utility[i])]
        legs = [self._leg(belief.parent, belief.dist_m, cells[i]) for i in order]
        level = [_Sequence([i], float(utility[i]), float(first_m[i]), root, leg) for i, leg in zip(order, legs)]
        best = level[0]
        spent = 0
        for _ in range(self.depth - 1):
            children: list[_Sequence] = []
            for seq in sorted(level, key=lambda q: -q.score)[: self.beam]:
                rest = np.setdiff1d(np.arange(len(cells)), seq.views)
                if rest.size == 0:
                    continue
                if spent + rest.size > self.budget:
                    break
                spent += rest.size
                last = seq.views[-1]
                after = self._predict_route(seq.before, seq.leg, cells[last], float(headings[last]))
                gains, _ = self.gains_on(after, cells[rest])
                dist, parent = dijkstra(belief.passable, (int(cells[last, 0]), int(cells[last, 1])))
                leg_m = dist[cells[rest, 0], cells[rest, 1]] * self.resolution_m
                value = seq.score + gains * np.exp(-self.cost_per_m * (seq.path_m + leg_m))
                value[~np.isfinite(leg_m) | (gains < self.min_gain_bits)] = -np.inf
                for j in np.argsort(-value, kind="stable")[: self.branch]:
                    if not np.isfinite(value[j]):
                        break
                    k = int(rest[j])
                    path_m, leg = seq.path_m + float(leg_m[j]), self._leg(parent, dist, cells[k])
                    children.append(_Sequence([*seq.views, k], float(value[j]), path_m, after, leg))
            if not children:
                break
            level = children
            top = max(children, key=lambda q: q.score)
            if top.score > best.score:
                best = top
        self.last_views_scored = len(cells) + spent
        self.last_sequence = [(int(cells[k, 0]), int(cells[k, 1])) for k in best.views]
        return best.views[0]

    def _leg(self, parent: np.ndarray, dist: np.ndarray, cell: np.ndarray) -> np.ndarray:
        """The path's cells to ``cell`` (none when route scans are off: they are not needed)."""
        if self.route_every_m is None:
            return np.zeros((0, 2), dtype=np.int64)
        return extract_path(parent, dist, (int(cell[0]), int(cell[1])))

    def _predict_route(self, grid: OccupancyGrid, leg: np.ndarray, cell: np.ndarray, heading: float) -> OccupancyGrid:
        """``grid`` after the predicted scans along ``leg`` (every ``route_every_m``, facing the way
        the path goes; not at its start, scanned already) and then at the view itself."""
        out = grid.copy()  # one copy; every predicted scan of the route is fused into it
        if self.route_every_m is not None and len(leg) > 2:
            every = max(1, round(self.route_every_m / self.resolution_m))
            for i in range(every, len(leg) - 1, every):
                ahead = leg[min(i + every, len(leg) - 1)] - leg[i]
                self._scan_into(out, leg[i], math.atan2(float(ahead[0]), float(ahead[1])))
        self._scan_into(out, cell, heading)
        return out

    def _predict(self, grid: OccupancyGrid, cell: np.ndarray, heading: float) -> OccupancyGrid:
        """A copy of ``grid`` after the scan the known map implies from ``cell`` (module docstring)."""
        out = grid.copy()
        self._scan_into(out, cell, heading)
        return out

    def _scan_into(self, out: OccupancyGrid, cell: np.ndarray, heading: float) -> None:
        """Fuse into ``out``, in place, the scan the known map implies from ``cell``."""
        x, y = self.cell_centre((int(cell[0]), int(cell[1])))
        pose = (float(x), float(y), float(heading))
        known = out.prob > self.options.occupied_threshold
        ranges = cast_ranges(known, out, pose, self.angles_rad, self.sensor.z_max_m)
        # A wall inside the blind zone gives no return: the sensor reports a max reading there.
        ranges[(ranges < self.sensor.z_min_m) | ~np.isfinite(ranges)] = self.sensor.z_max_m
        update_scan(out, pose, self.angles_rad, ranges, self.sensor, "exact")
