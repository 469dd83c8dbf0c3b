"""The episode state of N envs: every array a step reads or writes, in one explicit structure.

:func:`envs.core.step.step_slots` advances it; :meth:`EpisodeState.load_episode` starts a new
episode in one slot (what ``reset`` does). :class:`envs.core.Simulator` holds one: the single env's
of one slot, the vector env's of N, so both step through the same kernel. Per-cell arrays are
flat, ``(N, rows * cols)``, indexed like ``grid.prob.ravel()``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from envs.maps import GridMap, ReachableRegion
from envs.metrics import cell_terms, region_sums
from ism import GridBatch

__all__ = ["EpisodeState", "METRIC_FIELDS"]

#: Columns of :attr:`EpisodeState.metrics`: running sums over the region, updated from the cells
#: each scan touches (region entropy in bits, squared error, log-loss in bits, observed region
#: cells, covered free cells).
METRIC_FIELDS = ("region_entropy_bits", "brier_sum", "log_loss_sum_bits", "observed_cells", "covered_cells")


@dataclass(eq=False)
class EpisodeState:
    """Everything that changes during the episodes of N slots.

    :param grids: the beliefs (:class:`ism.GridBatch`).
    :param truth: bool ``(N, cells)``, the ground-truth obstacles of each slot's map.
    :param region: bool ``(N, cells)``, the cells of the reachable region (metrics).
    :param free: bool ``(N, cells)``, the reachable free cells (coverage).
    :param region_cells: int64 ``(N,)``, cells in the region; ``free_cells`` likewise.
    :param observed: bool ``(N, cells)``, cells some scan of the episode has updated.
    :param seen: float64 ``(N, cells, 3)``, each cell's probability, entropy and log-loss when the
        metrics last saw it, so that a scan's touched cells update the running sums without a
        full pass (and without recomputing the old terms).
    :param obs_map: float32 ``(N, cells)``, the belief as the observation gives it.
    :param pose: float64 ``(N, 3)``, ``(x_m, y_m, heading_rad)``.
    :param steps: int64 ``(N,)``; ``collisions`` likewise; ``path_length_m`` float64.
    :param entropy_bits: float64 ``(N,)``, the whole map's entropy.
    :param prior_region_entropy_bits: float64 ``(N,)``, the region's entropy before the first scan.
    :param metrics: float64 ``(N, 5)``, the running sums of :data:`METRIC_FIELDS`.
    :param rng: uint64 ``(N, 4)``, each slot's PCG64 state (:mod:`ism.sampling`), from which its
        readings are drawn.
    :param readings_m: float64 ``(N, rays)``, the last scan's readings as sampled.
    :param maps: each slot's :class:`envs.GridMap`; ``regions`` its :class:`envs.ReachableRegion`.
    """

    grids: GridBatch
    truth: np.ndarray
    region: np.ndarray
    free: np.ndarray
    region_cells: np.ndarray
    free_cells: np.ndarray
    observed: np.ndarray
    seen: np.ndarray
    obs_map: np.ndarray
    pose: np.ndarray
    steps: np.ndarray
    collisions: np.ndarray
    path_length_m: np.ndarray
    entropy_bits: np.ndarray
    prior_region_entropy_bits: np.ndarray
    metrics: np.ndarray
    rng: np.ndarray
    readings_m: np.ndarray
    maps: list = field(default_factory=list)
    regions: list = field(default_factory=list)

    @classmethod
    def empty(
        cls,
        n: int,
        shape: tuple[int, int],
        resolution_m: float,
        origin_m: tuple[float, float],
        n_rays: int,
        prior: float,
        p_min: float,
        p_max: float,
    ) -> EpisodeState:
        """A state of ``n`` slots with no episode loaded yet."""
        grids = GridBatch(n, shape, resolution_m, origin_m, prior=prior, p_min=p_min, p_max=p_max)
        cells = shape[0] * shape[1]

        def zeros(dtype, *tail):
            return np.zeros((n, *tail), dtype=dtype)

        return cls(
            grids=grids,
            truth=zeros(np.bool_, cells),
            region=zeros(np.bool_, cells),
            free=zeros(np.bool_, cells),
            region_cells=zeros(np.int64),
            free_cells=zeros(np.int64),
            observed=zeros(np.bool_, cells),
            seen=np.zeros((n, cells, 3)),
            obs_map=grids.prob.reshape(n, cells).astype(np.float32),
            pose=zeros(np.float64, 3),
            steps=zeros(np.int64),
            collisions=zeros(np.int64),
            path_length_m=zeros(np.float64),
            entropy_bits=zeros(np.float64),
            prior_region_entropy_bits=zeros(np.float64),
            metrics=zeros(np.float64, len(METRIC_FIELDS)),
            rng=zeros(np.uint64, 4),
            readings_m=np.full((n, n_rays), np.nan),
            maps=[None] * n,
            regions=[None] * n,
        )

    @property
    def n(self) -> int:
        """Number of slots."""
        return self.grids.n

    def load_episode(
        self,
        i: int,
        grid_map: GridMap,
        start: tuple[float, float, float],
        region: ReachableRegion,
        prior: float,
        free_threshold: float,
    ) -> None:
        """Start a new episode in slot ``i``: its map, start pose and region, a blank belief at
        ``prior``, zero counters and the region's metrics in full (coverage below
        ``free_threshold``). The first scan is the caller's (a step of mode
        :data:`envs.core.step.SCAN_ONLY`)."""
        self.grids.fill(i, prior)
        flat = self.grids.prob[i].reshape(-1)
        self.truth[i] = grid_map.occupied.reshape(-1)
        self.region[i] = region.region.reshape(-1)
        self.free[i] = region.free.reshape(-1)
        self.region_cells[i] = np.count_nonzero(self.region[i])
        self.free_cells[i] = np.count_nonzero(self.free[i])
        self.observed[i] = False
        self.seen[i, :, 0] = flat
        # A blank belief: every cell at the same probability, so two sets of terms cover the map.
        p = float(flat[0])
        h, loss_occupied = cell_terms(p, True)
        _, loss_free = cell_terms(p, False)
        self.seen[i, :, 1] = h
        self.seen[i, :, 2] = np.where(self.truth[i], loss_occupied, loss_free)
        self.obs_map[i] = flat
        self.pose[i] = start
        self.steps[i] = self.collisions[i] = 0
        self.path_length_m[i] = 0.0
        self.entropy_bits[i] = self.grids.grid(i).entropy()
        self.metrics[i] = self.full_metrics(i, free_threshold)
        self.prior_region_entropy_bits[i] = self.metrics[i, 0]
        self.readings_m[i] = np.nan
        self.maps[i], self.regions[i] = grid_map, region

    def full_metrics(self, i: int, free_threshold: float) -> np.ndarray:
        """Slot ``i``'s :data:`METRIC_FIELDS` recomputed in one pass over its region (the running
        sums must equal this, up to rounding)."""
        entropy, covered, brier, loss, n_obs = region_sums(
            self.grids.prob[i].reshape(-1),
            self.truth[i],
            self.observed[i],
            np.flatnonzero(self.region[i]).astype(np.int64),
            np.flatnonzero(self.free[i]).astype(np.int64),
            free_threshold,
        )
        return np.array([entropy, brier, loss, n_obs, covered], dtype=np.float64)

    def copy(self) -> EpisodeState:
        """An independent deep copy."""
        return copy.deepcopy(self)
