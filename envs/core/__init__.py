"""The simulator core that the single env and the vector env are thin shells over.

- :mod:`envs.core.simulator`: :class:`Simulator`, N slots of one env's settings (episode source,
  kernel spec, episode state, workspace, random generators, trails); :func:`run_step`, one step of
  its slots; :class:`SlotView`, one slot's values by name (:data:`SLOT_ATTRS`);
- :mod:`envs.core.state`: the episode state of N slots, every array a step reads or writes;
- :mod:`envs.core.step`: one step of the slots as numba kernels, and their named arguments;
- :mod:`envs.core.episodes`: where episodes come from, the spaces, the decoding of actions, the
  observation, info and frame of a slot.

Nothing here imports gymnasium's env classes: the shells (:mod:`envs.env`, :mod:`envs.vector`) do.
"""

from envs.core.episodes import RESET_OPTIONS, EpisodeSource, decode_actions
from envs.core.simulator import SLOT_ATTRS, ShellAttributes, Simulator, SlotView, run_step
from envs.core.state import METRIC_FIELDS, EpisodeState
from envs.core.step import (
    INFO_COLUMNS,
    SCAN_ONLY,
    SKIP,
    STEP,
    BeliefArrays,
    ScratchArrays,
    SimSpec,
    SlotArrays,
    StepOutputs,
    StepParams,
    Workspace,
)

__all__ = [
    "INFO_COLUMNS",
    "METRIC_FIELDS",
    "RESET_OPTIONS",
    "SCAN_ONLY",
    "SKIP",
    "SLOT_ATTRS",
    "STEP",
    "BeliefArrays",
    "EpisodeSource",
    "EpisodeState",
    "ScratchArrays",
    "ShellAttributes",
    "SimSpec",
    "Simulator",
    "SlotArrays",
    "SlotView",
    "StepOutputs",
    "StepParams",
    "Workspace",
    "decode_actions",
    "run_step",
]
