"""Planners: the frontier agents (nearest frontier, explore_lite) and the information-gain planner.

Each is an :class:`agents.Agent` over the navigation of :mod:`envs.navigation` (goal keeping,
path following, the livelock guard); a planner adds only how it chooses its goals.
"""
