"""The lookahead planner at settings other than its defaults (depth 2, budget 600), as agents of
one's own for ``scripts/evaluate.py --agents docs/sweeps/lookahead.py:Name`` (the sweep on the
Planners page, "Depth and budget"). The harness makes each class as ``Name(env)``, in every worker.

About 100 candidate views are scored per extended sequence, and 4 sequences are extended per
level (``beam``, 4 by default), so a level past the first costs about 400 views: a budget of 600
(the default) completes depth 2, 1,200 depth 3 and 1,600 depth 4; 150 extends one sequence of the
second level only. ``Depth2Beam8Budget1200`` searches twice as wide instead of deeper.
"""

from agents.planning.lookahead import LookaheadAgent

__all__ = ["Depth2Beam8Budget1200", "Depth2Budget150", "Depth3Budget1200", "Depth4Budget1600"]


class Depth2Budget150(LookaheadAgent):
    """Sequences of two views, a quarter of the default budget."""

    def __init__(self, env) -> None:
        super().__init__(env, depth=2, budget=150)


class Depth3Budget1200(LookaheadAgent):
    """Sequences of three views, the budget that completes the third level."""

    def __init__(self, env) -> None:
        super().__init__(env, depth=3, budget=1200)


class Depth4Budget1600(LookaheadAgent):
    """Sequences of four views, the budget that completes the fourth level."""

    def __init__(self, env) -> None:
        super().__init__(env, depth=4, budget=1600)


class Depth2Beam8Budget1200(LookaheadAgent):
    """Sequences of two views, eight first views expanded and eight continuations kept of each."""

    def __init__(self, env) -> None:
        super().__init__(env, depth=2, branch=8, beam=8, budget=1200)
