"""The base of the planning agents: a :class:`envs.navigation.driver.Navigator` that is an :class:`agents.Agent`.

The navigation (reading the belief, keeping a goal, following a path, the livelock guard) lives in
:mod:`envs.navigation`, where the view env's driver uses it too; a planning agent adds only how it
chooses its goals (:meth:`PlanningAgent.choose_goal`).
"""

from __future__ import annotations

from agents.base import Agent
from envs.navigation.driver import Navigator

__all__ = ["PlanningAgent"]


class PlanningAgent(Navigator, Agent):
    """Base of the frontier and information-gain agents: navigation from :class:`envs.navigation.driver.Navigator`,
    the agent interface from :class:`agents.Agent`.

    :param env: the env (or a wrapper of it) the agent acts in.
    :param options: planning settings; defaults documented in :class:`envs.navigation.gridplan.PlanOptions`.
    """
