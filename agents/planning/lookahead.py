"""A planner that looks ahead: a beam search over sequences of candidate views.

The search (its score, its predicted scans and its budget) is
:class:`envs.navigation.lookahead.SequenceSearch`, whose module docstring gives it in full; this
module makes it an agent, the information-gain planner whose goal choice (its ``pick``) is the
search's first view. With ``depth=1`` it *is* the information-gain planner.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from agents.planning.infogain import InfoGainAgent
from envs.navigation.driver import Belief
from envs.navigation.lookahead import SequenceSearch, scan_into
from ism import OccupancyGrid

__all__ = ["LookaheadAgent"]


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
        self.search = SequenceSearch(depth, branch, beam, budget, route_every_m)
        # The last decision that chose a goal: its best sequence's cells and the views it scored.
        self.last_sequence: list[tuple[int, int]] = []
        self.last_views_scored = 0
        self.last_first_scores = np.zeros(0)

    def pick(self, belief: Belief, cells: np.ndarray, headings: np.ndarray, gains: np.ndarray) -> int:
        first_m = belief.dist_m[cells[:, 0], cells[:, 1]]
        utility = self.utilities(gains, first_m)
        found = self.search.run(self, belief, cells, headings, utility, first_m)
        self.last_sequence, self.last_views_scored = found.sequence, found.views_scored
        self.last_first_scores = found.first_scores
        return found.first

    def _leg(self, parent: np.ndarray, dist: np.ndarray, cell: np.ndarray) -> np.ndarray:
        return self.search.leg(parent, dist, cell)

    def _predict_route(self, grid: OccupancyGrid, leg: np.ndarray, cell: np.ndarray, heading: float) -> OccupancyGrid:
        return self.search.predict_route(self, grid, leg, cell, heading)

    def _predict(self, grid: OccupancyGrid, cell: np.ndarray, heading: float) -> OccupancyGrid:
        """A copy of ``grid`` after the scan the known map implies from ``cell`` (module docstring)."""
        out = grid.copy()
        scan_into(self, out, cell, heading)
        return out
