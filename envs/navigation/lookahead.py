"""The lookahead planner's beam search over sequences of candidate views, for any information-gain navigator.

The planner is :class:`agents.planning.lookahead.LookaheadAgent`; the view agent's lookahead teacher
(:mod:`agents.rl.views_teacher`) runs the same search over the view env's slots.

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

import numpy as np

from envs.navigation.driver import Belief
from envs.navigation.gridplan import dijkstra, extract_path
from envs.navigation.infogain import InfoGainNavigator
from ism import OccupancyGrid, update_scan
from ism._checks import check_finite_scalar, check_positive_int
from ism.raycast import cast_ranges

__all__ = ["Found", "SequenceSearch", "scan_into"]


@dataclass
class _Sequence:
    """Candidate views (indices into the decision's candidates), the score, the path length, and
    the belief predicted before the last view's scan (the scans of the views before it)."""

    views: list[int]
    score: float
    path_m: float
    before: OccupancyGrid
    leg: np.ndarray  # the path's cells from the view before (the robot) to the last view


@dataclass
class Found:
    """What one search found.

    :param first: index of the first view of the best sequence.
    :param first_scores: ``(len(cells),)`` for each candidate, the best score of a sequence found
        that starts with it (NaN for the candidates not expanded as first views).
    :param sequence: the best sequence's cells.
    :param views_scored: candidate views scored (the first level's and the budget's).
    """

    first: int
    first_scores: np.ndarray
    sequence: list[tuple[int, int]]
    views_scored: int


@dataclass(frozen=True)
class SequenceSearch:
    """The beam search over sequences of views (module docstring), for any information-gain
    navigator: the planner's own candidates (:class:`LookaheadAgent`) or the view env's slots (the
    view agent's lookahead teacher, :mod:`agents.rl.views_teacher`). Settings as :class:`LookaheadAgent`'s."""

    depth: int = 2
    branch: int = 4
    beam: int = 4
    budget: int = 600
    route_every_m: float | None = None

    def __post_init__(self) -> None:
        check_positive_int(self.depth, "depth")
        check_positive_int(self.branch, "branch")
        check_positive_int(self.beam, "beam")
        check_positive_int(self.budget, "budget")
        if self.route_every_m is not None:
            check_finite_scalar(self.route_every_m, "route_every_m", positive=True)

    def run(
        self,
        nav: InfoGainNavigator,
        belief: Belief,
        cells: np.ndarray,
        headings: np.ndarray,
        utility: np.ndarray,
        first_m: np.ndarray,
    ) -> Found:
        """Search from ``belief`` over ``cells`` (their best ``headings``, the first level's
        ``utility`` and path lengths ``first_m``); ``utility`` is ``-inf`` for the views not considered."""
        first_scores = np.full(len(cells), np.nan)
        if self.depth == 1:
            top = int(np.argmax(utility))
            first_scores[np.isfinite(utility)] = utility[np.isfinite(utility)]
            return Found(top, first_scores, [(int(cells[top, 0]), int(cells[top, 1]))], len(cells))
        root = nav._load(belief).copy()
        # The observation is float32: its clamped cells round a hair past the grid's clamps.
        np.clip(root.prob, root.p_min, root.p_max, out=root.prob)
        order = [int(i) for i in np.argsort(-utility, kind="stable")[: self.branch] if np.isfinite(utility[i])]
        legs = [self.leg(belief.parent, belief.dist_m, cells[i]) for i in order]
        level = [_Sequence([i], float(utility[i]), float(first_m[i]), root, leg) for i, leg in zip(order, legs)]
        for seq in level:
            first_scores[seq.views[0]] = seq.score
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
                after = self.predict_route(nav, seq.before, seq.leg, cells[last], float(headings[last]))
                gains, _ = nav.gains_on(after, cells[rest])
                dist, parent = dijkstra(belief.passable, (int(cells[last, 0]), int(cells[last, 1])))
                leg_m = dist[cells[rest, 0], cells[rest, 1]] * nav.resolution_m
                value = seq.score + gains * np.exp(-nav.cost_per_m * (seq.path_m + leg_m))
                value[~np.isfinite(leg_m) | (gains < nav.min_gain_bits)] = -np.inf
                for j in np.argsort(-value, kind="stable")[: self.branch]:
                    if not np.isfinite(value[j]):
                        break
                    k = int(rest[j])
                    path_m, leg = seq.path_m + float(leg_m[j]), self.leg(parent, dist, cells[k])
                    children.append(_Sequence([*seq.views, k], float(value[j]), path_m, after, leg))
            if not children:
                break
            level = children
            for seq in children:
                first_scores[seq.views[0]] = max(first_scores[seq.views[0]], seq.score)
            leader = max(children, key=lambda q: q.score)
            if leader.score > best.score:
                best = leader
        sequence = [(int(cells[k, 0]), int(cells[k, 1])) for k in best.views]
        return Found(best.views[0], first_scores, sequence, len(cells) + spent)

    def leg(self, parent: np.ndarray, dist: np.ndarray, cell: np.ndarray) -> np.ndarray:
        """The path's cells to ``cell`` (none when route scans are off: they are not needed)."""
        if self.route_every_m is None:
            return np.zeros((0, 2), dtype=np.int64)
        return extract_path(parent, dist, (int(cell[0]), int(cell[1])))

    def predict_route(
        self, nav: InfoGainNavigator, grid: OccupancyGrid, leg: np.ndarray, cell: np.ndarray, heading: float
    ) -> OccupancyGrid:
        """``grid`` after the predicted scans along ``leg`` (every ``route_every_m``, facing the way
        the path goes; not at its start, scanned already) and then at the view itself."""
        out = grid.copy()  # one copy; every predicted scan of the route is fused into it
        if self.route_every_m is not None and len(leg) > 2:
            every = max(1, round(self.route_every_m / nav.resolution_m))
            for i in range(every, len(leg) - 1, every):
                ahead = leg[min(i + every, len(leg) - 1)] - leg[i]
                scan_into(nav, out, leg[i], math.atan2(float(ahead[0]), float(ahead[1])))
        scan_into(nav, out, cell, heading)
        return out


def scan_into(nav: InfoGainNavigator, out: OccupancyGrid, cell: np.ndarray, heading: float) -> None:
    """Fuse into ``out``, in place, the scan the known map implies from ``cell`` (module docstring)."""
    x, y = nav.cell_centre((int(cell[0]), int(cell[1])))
    pose = (float(x), float(y), float(heading))
    known = out.prob > nav.options.occupied_threshold
    ranges = cast_ranges(known, out, pose, nav.angles_rad, nav.sensor.z_max_m)
    # A wall inside the blind zone gives no return: the sensor reports a max reading there.
    ranges[(ranges < nav.sensor.z_min_m) | ~np.isfinite(ranges)] = nav.sensor.z_max_m
    update_scan(out, pose, nav.angles_rad, ranges, nav.sensor, "exact")
