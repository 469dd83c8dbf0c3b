"""The benchmark (``scripts/benchmark.py``): ns per ray-cell of every scan-update method and of the
plain-NumPy exact update (:mod:`~agents.benchmark.scans`), brute force against Proposition 1, the step
rate of the envs and where a batched step's time goes (:mod:`~agents.benchmark.steps`), PPO training
(:mod:`~agents.benchmark.ppo`), the planners (:mod:`~agents.benchmark.planning`), the parallel
evaluation (:mod:`~agents.benchmark.parallel`) and the start-up times (:mod:`~agents.benchmark.startup`);
:mod:`~agents.benchmark.run` runs them all and writes the figures.

Figures are ratios measured in the same process on the same inputs; absolute times depend on the
machine. No test asserts on them. This package's ``__init__`` imports nothing.
"""
