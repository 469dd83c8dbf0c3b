"""The scratch arrays the scan kernels reuse between scans: one table for the single grid
(:class:`ism.grid.OccupancyGrid`) and the batch (:class:`ism.batch.GridBatch`).

Each array holds one value everywhere between scans (a kernel resets what it touched), so it is
made once, on first use, and only for the methods that use it.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

__all__ = ["SCRATCH", "SCRATCH_ORDER", "ScratchSpec", "scratch_array"]

#: The methods' codes in the batch kernel (:func:`ism.batch.scan_slot`).
_METHODS = ("exact", "sequential", "logodds", "approx")


class ScratchSpec(NamedTuple):
    """One scratch array: its dtype, its value between scans, and the scan-update methods that use it."""

    dtype: type
    fill: float
    users: tuple[str, ...]


#: Scratch arrays by name.
SCRATCH: dict[str, ScratchSpec] = {
    "ratio": ScratchSpec(np.float64, 1.0, ("exact", "logodds")),
    "expo": ScratchSpec(np.int64, 0, ("exact", "logodds")),
    "delta": ScratchSpec(np.float64, 0.0, ("approx",)),
    "weight": ScratchSpec(np.float64, 0.0, ("approx",)),
    "mark": ScratchSpec(np.uint8, 0, _METHODS),
    "touched": ScratchSpec(np.int64, 0, _METHODS),  # the flat indices a scan touched, in order (a prefix is used)
    "before": ScratchSpec(np.float64, 0.0, ("sequential",)),  # their probabilities before a ray-by-ray scan
}

#: The order in which the batch kernel takes them.
SCRATCH_ORDER = ("ratio", "expo", "delta", "weight", "mark", "touched", "before")


def scratch_array(holder: Any, name: str) -> np.ndarray:
    """The scratch array ``name`` of a grid (``holder``: its ``prob`` and its ``_work`` dict, or
    None), made on first use at the size of ``holder.prob``, so each grid holds only what its
    methods need; every array is made again when the map's size has changed."""
    work = holder._work
    if work is not None:  # every array in it has one size (the map's when it was last checked)
        arr = work.get(name)
        if arr is not None and arr.size == holder.prob.size:
            return arr
    if holder._work is None or any(a.size != holder.prob.size for a in holder._work.values()):
        holder._work = {}
    if name not in holder._work:
        dtype, fill, _ = SCRATCH[name]
        holder._work[name] = np.full(holder.prob.size, fill, dtype=dtype)
    return holder._work[name]
