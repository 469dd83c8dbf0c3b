"""Learning: the SB3 baselines and their policies, the vec-env adapters, training, the view agent
and its rollout teacher, and the shipped models (``models/``, checked by :mod:`agents.rl.modelfiles`).

This package's ``__init__`` imports nothing: :mod:`agents.rl.modelfiles`, :mod:`agents.rl.crop`,
:mod:`agents.rl.zoo` and :mod:`agents.rl.curves` load without torch; the others load torch and SB3.
"""
