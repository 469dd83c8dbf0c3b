"""The old path of the episode state, now :mod:`envs.core.state`.

An alias, kept while docs/vector-env.md still cites ``envs.state.EpisodeState``; new code imports
:mod:`envs.core`. Delete this module once that page follows.
"""

from envs.core.state import METRIC_FIELDS, EpisodeState

__all__ = ["METRIC_FIELDS", "EpisodeState"]
