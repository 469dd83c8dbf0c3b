"""Running an evaluation's episodes elsewhere: the worker's spec and state (:mod:`agents.parallel.spec`),
local worker processes (:mod:`~agents.parallel.processes`) and Ray tasks (:mod:`~agents.parallel.ray_tasks`).
"""
