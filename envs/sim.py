"""The old path of the step kernels, now :mod:`envs.core.step` (and :func:`envs.core.run_step`).

An alias, kept while readers outside ``envs/`` still name it: docs/vector-env.md cites
``envs.sim.step_slots_parallel``, tests/scripts/test_soak.py wraps ``envs.sim.run_step``, and
:mod:`ism.batch`'s docstring names the module. New code imports :mod:`envs.core`; delete this
module once those follow.
"""

from envs.core.simulator import run_step
from envs.core.step import (
    INFO_COLUMNS,
    SCAN_ONLY,
    SKIP,
    STEP,
    SimSpec,
    StepParams,
    Workspace,
    advance_slot,
    info_table,
    make_spec,
    step_slots,
    step_slots_parallel,
)

__all__ = [
    "INFO_COLUMNS",
    "SCAN_ONLY",
    "SKIP",
    "STEP",
    "SimSpec",
    "StepParams",
    "Workspace",
    "advance_slot",
    "info_table",
    "make_spec",
    "run_step",
    "step_slots",
    "step_slots_parallel",
]
