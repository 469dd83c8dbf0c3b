"""Next-best-view exploration with the exact model's expected information gain (ism.md section 6).

The planner is :class:`envs.navigation.infogain.InfoGainNavigator` (its docstring gives the
candidates, the gains and the utility) as an :class:`agents.Agent`.
"""

from __future__ import annotations

from agents.planning.planner import PlanningAgent
from envs.navigation.infogain import InfoGainNavigator

__all__ = ["InfoGainAgent"]


class InfoGainAgent(InfoGainNavigator, PlanningAgent):
    """Go where the expected information gain, discounted by the path length, is largest.

    Takes the parameters of :class:`envs.navigation.infogain.InfoGainNavigator`: ``env``,
    ``n_candidates``, ``cost_per_m``, ``method``, ``min_gain_bits``, ``keep_fraction``,
    ``relative_gain``, ``n_headings``, ``options`` and ``name``.
    """
