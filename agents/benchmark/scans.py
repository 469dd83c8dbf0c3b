"""The scan-update figures: seconds per scan update of every method (:data:`ism.METHODS`) and of
the plain-NumPy exact update (:func:`ism.oracles.reference.synergistic_update_numpy`), on the seeded
cases of :mod:`ism.oracles.scan_cases`."""

from __future__ import annotations

import numpy as np

import ism
from ism.oracles.reference import synergistic_update_numpy
from ism.oracles.scan_cases import rooms_truth, scan_case
from ism.paper1d import best_time

__all__ = ["rooms_truth", "scan_case", "time_scan"]


def time_scan(case: dict, method: str, min_seconds: float, repeats: int) -> float:
    """Seconds per scan update; every call starts from the same map (restoring it is not counted)."""
    grid = case["grid"].copy()
    start = grid.prob.copy()
    args = (case["pose"], case["angles"], case["readings"], case["sensor"])

    def restore() -> None:
        np.copyto(grid.prob, start)

    def update() -> None:
        restore()
        if method == "numpy":
            synergistic_update_numpy(grid, *args)
        else:
            ism.update_scan(grid, *args, method=method)

    return best_time(update, min_seconds, repeats) - best_time(restore, min_seconds, repeats)
