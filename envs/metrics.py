"""Map quality against the ground truth, in one pass over the reachable region (a numba kernel)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from ism.grid import binary_entropy_bits

__all__ = ["MapMetrics", "cell_terms", "map_metrics", "region_sums"]


class MapMetrics(NamedTuple):
    """What the env reports about its belief.

    :param region_entropy_bits: entropy of the reachable region's cells.
    :param coverage: fraction of the reachable free cells below the free threshold.
    :param brier: mean squared error of the belief over the region (truth 1 = obstacle).
    :param log_loss_bits: mean ``-log2`` probability of the truth over the region's observed
        cells; NaN when no cell of the region has been observed.
    """

    region_entropy_bits: float
    coverage: float
    brier: float
    log_loss_bits: float


@njit(cache=True, nogil=True, inline="always")
def cell_terms(p: float, occupied: bool) -> tuple:
    """``(entropy bits, log-loss bits)`` of a cell at probability ``p`` whose truth is ``occupied``;
    both from the same two logs."""
    if p <= 0.0 or p >= 1.0:
        return 0.0, 0.0 if (p >= 1.0) == occupied else math.inf
    l1 = math.log2(p)
    l0 = math.log2(1.0 - p)
    return -(p * l1 + (1.0 - p) * l0), -(l1 if occupied else l0)


@njit(cache=True)
def region_sums(
    prob_flat: np.ndarray,
    truth_flat: np.ndarray,
    observed_flat: np.ndarray,
    region_idx: np.ndarray,
    free_idx: np.ndarray,
    free_threshold: float,
) -> tuple:
    """``(entropy bits, covered free cells, squared error, log-loss bits, observed region cells)``,
    summed over the region in one pass."""
    entropy = 0.0
    brier = 0.0
    loss = 0.0
    n_obs = 0
    for k in range(region_idx.size):
        c = region_idx[k]
        p = prob_flat[c]
        entropy += binary_entropy_bits(p)
        t = 1.0 if truth_flat[c] else 0.0
        brier += (p - t) * (p - t)
        if observed_flat[c]:
            loss -= math.log2(p if truth_flat[c] else 1.0 - p)
            n_obs += 1
    covered = 0
    for k in range(free_idx.size):
        if prob_flat[free_idx[k]] < free_threshold:
            covered += 1
    return entropy, covered, brier, loss, n_obs


def map_metrics(
    prob: np.ndarray,
    truth: np.ndarray,
    observed: np.ndarray,
    region_idx: np.ndarray,
    free_idx: np.ndarray,
    free_threshold: float,
) -> MapMetrics:
    """Region entropy, coverage, Brier score and log-loss of ``prob`` against ``truth``.

    :param prob: belief, float64 ``(rows, cols)``.
    :param truth: ground truth, bool, same shape.
    :param observed: bool, cells that some scan has updated.
    :param region_idx: flat indices of the region's cells (int64).
    :param free_idx: flat indices of the reachable free cells (int64).
    :param free_threshold: a free cell is explored below this probability.
    """
    entropy, covered, brier, loss, n_obs = region_sums(
        prob.ravel(), truth.ravel(), observed.ravel(), region_idx, free_idx, free_threshold
    )
    return MapMetrics(
        float(entropy),
        covered / max(free_idx.size, 1),
        brier / max(region_idx.size, 1),
        loss / n_obs if n_obs else math.nan,
    )
