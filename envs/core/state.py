"""The episode state of N envs: every array a step reads or writes, in one explicit structure.

:func:`envs.core.step.step_slots` advances it; :meth:`EpisodeState.load_episode` starts a new
episode in one slot (what ``reset`` does). :class:`envs.core.Simulator` holds one: the single env's
of one slot, the vector env's of N, so both step through the same kernel. Per-cell arrays are
flat, ``(N, rows * cols)``, indexed like ``grid.prob.ravel()``.

**Maps of several shapes.** The arrays are sized for a canvas, the largest map the slots may
hold; slot ``i``'s map has its own shape (``shape_rc[i]``), origin and resolution
(``frame_m[i]``) and lives in the first ``rows * cols`` cells of each per-cell array, row by row,
so a step and a reset of a slot cost what its own map costs. Only the observation, ``obs_map``,
is canvas-shaped: the map is placed at ``window[i]`` inside it and the rest is marked as known
obstacle. When every map has the canvas's shape (a generator, a fixed map, a padded folder),
the window is the whole canvas and nothing differs from one shape for all.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from envs.maps import GridMap, ReachableRegion
from envs.metrics import cell_terms, region_sums
from ism import GridBatch, OccupancyGrid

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
    :param obs_map: float32 ``(N, canvas cells)``, the belief as the observation gives it: the
        map's cells at its window, ``p_max`` (known obstacle) around it.
    :param pose: float64 ``(N, 3)``, ``(x_m, y_m, heading_rad)``.
    :param steps: int64 ``(N,)``; ``collisions`` likewise; ``path_length_m`` float64.
    :param entropy_bits: float64 ``(N,)``, the whole map's entropy.
    :param prior_region_entropy_bits: float64 ``(N,)``, the region's entropy before the first scan.
    :param metrics: float64 ``(N, 5)``, the running sums of :data:`METRIC_FIELDS`.
    :param rng: uint64 ``(N, 4)``, each slot's PCG64 state (:mod:`ism.sampling`), from which its
        readings are drawn.
    :param readings_m: float64 ``(N, rays)``, the last scan's readings as sampled.
    :param shape_rc: int64 ``(N, 2)``, each slot's map ``(rows, cols)``.
    :param frame_m: float64 ``(N, 3)``, each slot's map origin ``(x_m, y_m)`` and cell side.
    :param window: int64 ``(N,)``, the canvas index of the map's cell ``(0, 0)`` in ``obs_map``.
    :param mparams: float64 ``(N, 3)``, the update method's parameters at each slot's resolution
        (:func:`ism.batch.method_kernel_args`).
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
    shape_rc: np.ndarray
    frame_m: np.ndarray
    window: np.ndarray
    mparams: np.ndarray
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
            shape_rc=np.tile(np.array(shape, dtype=np.int64), (n, 1)),
            frame_m=np.tile(np.array([origin_m[0], origin_m[1], resolution_m], dtype=np.float64), (n, 1)),
            window=zeros(np.int64),
            mparams=zeros(np.float64, 3),
            maps=[None] * n,
            regions=[None] * n,
        )

    @property
    def n(self) -> int:
        """Number of slots."""
        return self.grids.n

    @property
    def canvas_shape(self) -> tuple[int, int]:
        """``(rows, cols)`` of the canvas: the observation's map and the most any slot's map holds."""
        rows, cols = self.grids.shape
        return rows, cols

    def cells(self, i: int) -> int:
        """The cells of slot ``i``'s map: its share of every per-cell array."""
        return int(self.shape_rc[i, 0] * self.shape_rc[i, 1])

    def belief(self, i: int) -> OccupancyGrid:
        """Slot ``i``'s belief as an :class:`ism.OccupancyGrid` of its own map's geometry, whose
        ``prob`` is a view of :attr:`grids`' cells."""
        rows, cols = (int(v) for v in self.shape_rc[i])
        ox, oy, res = (float(v) for v in self.frame_m[i])
        return self.grids.grid(i, (rows, cols), (ox, oy), res)

    def observed_cells(self, i: int) -> np.ndarray:
        """Slot ``i``'s ``observed`` as a bool ``(rows, cols)`` view of its own map."""
        rows, cols = (int(v) for v in self.shape_rc[i])
        return self.observed[i, : rows * cols].reshape(rows, cols)

    def obs_window(self, i: int) -> tuple[slice, slice]:
        """Where slot ``i``'s map lies in the canvas: ``obs_map[i].reshape(canvas)[rows, cols]``."""
        top, left = divmod(int(self.window[i]), self.canvas_shape[1])
        rows, cols = (int(v) for v in self.shape_rc[i])
        return slice(top, top + rows), slice(left, left + cols)

    def load_episode(
        self,
        i: int,
        grid_map: GridMap,
        start: tuple[float, float, float],
        region: ReachableRegion,
        prior: float,
        free_threshold: float,
        window: tuple[int, int] = (0, 0),
        mparams: np.ndarray | None = None,
    ) -> None:
        """Start a new episode in slot ``i``: its map, start pose and region, a blank belief at
        ``prior``, zero counters and the region's metrics in full (coverage below
        ``free_threshold``). The first scan is the caller's (a step of mode
        :data:`envs.core.step.SCAN_ONLY`).

        :param window: ``(top, left)``, the canvas cell where the map's cell ``(0, 0)`` is observed.
        :param mparams: the update method's parameters at the map's resolution (zeros by default).
        """
        rows, cols = grid_map.shape
        canvas_rows, canvas_cols = self.canvas_shape
        top, left = (int(v) for v in window)
        if not (0 <= top and top + rows <= canvas_rows and 0 <= left and left + cols <= canvas_cols):
            raise ValueError(
                f"map {grid_map.name!r} of shape {grid_map.shape} at {window} does not fit the canvas "
                f"{self.canvas_shape}"
            )
        n = rows * cols
        self.shape_rc[i] = rows, cols
        self.frame_m[i] = grid_map.origin_m[0], grid_map.origin_m[1], grid_map.resolution_m
        self.window[i] = top * canvas_cols + left
        self.mparams[i] = 0.0 if mparams is None else mparams
        self.grids.fill(i, prior)
        flat = self.grids.prob[i].reshape(-1)[:n]
        self.truth[i, :n] = grid_map.occupied.reshape(-1)
        self.region[i, :n] = region.region.reshape(-1)
        self.free[i, :n] = region.free.reshape(-1)
        self.region_cells[i] = np.count_nonzero(region.region)
        self.free_cells[i] = np.count_nonzero(region.free)
        self.observed[i, :n] = False
        self.seen[i, :n, 0] = flat
        # A blank belief: every cell at the same probability, so two sets of terms cover the map.
        p = float(flat[0])
        h, loss_occupied = cell_terms(p, True)
        _, loss_free = cell_terms(p, False)
        self.seen[i, :n, 1] = h
        self.seen[i, :n, 2] = np.where(self.truth[i, :n], loss_occupied, loss_free)
        if n == self.obs_map.shape[1]:
            self.obs_map[i] = flat
        else:  # the canvas around the map is known obstacle
            self.obs_map[i] = np.float32(self.grids.p_max[i])
            self.obs_map[i].reshape(self.canvas_shape)[self.obs_window(i)] = flat.reshape(rows, cols)
        self.pose[i] = start
        self.steps[i] = self.collisions[i] = 0
        self.path_length_m[i] = 0.0
        self.entropy_bits[i] = self.belief(i).entropy()
        self.metrics[i] = self.full_metrics(i, free_threshold)
        self.prior_region_entropy_bits[i] = self.metrics[i, 0]
        self.readings_m[i] = np.nan
        self.maps[i], self.regions[i] = grid_map, region

    def full_metrics(self, i: int, free_threshold: float) -> np.ndarray:
        """Slot ``i``'s :data:`METRIC_FIELDS` recomputed in one pass over its region (the running
        sums must equal this, up to rounding)."""
        n = self.cells(i)
        entropy, covered, brier, loss, n_obs = region_sums(
            self.grids.prob[i].reshape(-1)[:n],
            self.truth[i, :n],
            self.observed[i, :n],
            np.flatnonzero(self.region[i, :n]).astype(np.int64),
            np.flatnonzero(self.free[i, :n]).astype(np.int64),
            free_threshold,
        )
        return np.array([entropy, brier, loss, n_obs, covered], dtype=np.float64)

    def copy(self) -> EpisodeState:
        """An independent deep copy."""
        return copy.deepcopy(self)
