"""Navigation on the belief map: grid planning (:mod:`~envs.navigation.gridplan`), the body memory
and livelock guard, goal keeping and path following (:mod:`~envs.navigation.driver`), the frontier
(:mod:`~envs.navigation.frontiers`), the information-gain navigator (:mod:`~envs.navigation.infogain`)
and the candidate views of the view env (:mod:`~envs.navigation.candidates`).

The view env (:mod:`envs.views`) drives with it, and the planners of :mod:`agents.planning` are
built on it, never the other way round.
"""
