"""The evaluation harness: the same seeded episodes for every agent (:mod:`agents.evaluation.runner`),
their reports and plots (:mod:`~agents.evaluation.report`), animations (:mod:`~agents.evaluation.animation`)
and the soak (:mod:`~agents.evaluation.soak`).
"""
