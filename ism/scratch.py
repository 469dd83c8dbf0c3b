"""The scratch arrays the scan kernels reuse between scans: one table for the single grid
(:class:`ism.grid.OccupancyGrid`) and the batch (:class:`ism.batch.GridBatch`).

Each array holds one value everywhere between scans (a kernel resets what it touched), so it is
made once, on first use, and only for the methods that use it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["SCRATCH", "SCRATCH_ORDER", "ScratchSpec"]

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
