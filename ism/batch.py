"""A batch of occupancy grids of one shape, updated by many scans in one numba call.

:class:`GridBatch` holds N grids as one ``(N, rows, cols)`` array with per-grid clamps and
scratch; :func:`update_scan_batch` updates every grid with its own scan, the grids in parallel
over numba's threads. Each grid goes through the same kernel as :func:`ism.update_scan`, so a
batch update equals N single updates bit for bit. :func:`scan_slot` is that per-grid step; the
env simulation (:mod:`envs.core.step`) calls it inside its own batched step.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit, prange

from ism._checks import check_clamps, check_finite_scalar, check_fraction, check_positive_int, check_vector
from ism.approx import approx_params, approx_scan, logodds_params, logodds_scan
from ism.exact import exact_scan
from ism.grid import OccupancyGrid, _check_shape
from ism.scan import MAX_OUTSIDE_RAY_CELLS
from ism.scratch import SCRATCH, SCRATCH_ORDER
from ism.sensor import BeamModel, SensorParams

__all__ = ["BatchScanUpdate", "GridBatch", "method_kernel_args", "update_scan_batch"]

#: Method name -> the code :func:`scan_slot` dispatches on.
METHOD_CODES = {"exact": 0, "sequential": 1, "logodds": 2, "approx": 3}


class BatchScanUpdate(NamedTuple):
    """Result of one batch update.

    :param entropy_change_bits: float64 ``(N,)``, each grid's entropy after minus before.
    :param flat_cells: the cells each scan observed, concatenated: grid ``i``'s are
        ``flat_cells[offsets[i]:offsets[i + 1]]``, flat indices into that grid (``row * cols + col``).
    :param offsets: int64 ``(N + 1,)``.
    """

    entropy_change_bits: np.ndarray
    flat_cells: np.ndarray
    offsets: np.ndarray

    def cells(self, i: int) -> np.ndarray:
        """The cells grid ``i``'s scan observed."""
        return self.flat_cells[self.offsets[i] : self.offsets[i + 1]]


class GridBatch:
    """N occupancy grids of one shape, resolution and origin, as one ``(N, rows, cols)`` array.

    :param n: number of grids, >= 1.
    :param shape: ``(rows, cols)`` of every grid.
    :param resolution_m: cell side in metres.
    :param origin_m: world ``(x, y)`` of the outer corner of cell ``(0, 0)``.
    :param prior: initial occupancy of every cell, clamped into each grid's ``[p_min, p_max]``.
    :param p_min: lower clamp, a scalar or one per grid.
    :param p_max: upper clamp, a scalar or one per grid.
    :param outside_prior: occupancy assumed beyond the grid (see :class:`ism.OccupancyGrid`),
        a scalar or one per grid.
    """

    def __init__(
        self,
        n: int,
        shape: tuple[int, int],
        resolution_m: float,
        origin_m: tuple[float, float] = (0.0, 0.0),
        prior: float = 0.5,
        p_min: float | npt.ArrayLike = 1e-4,
        p_max: float | npt.ArrayLike = 1.0 - 1e-4,
        outside_prior: float | npt.ArrayLike = 0.0,
    ) -> None:
        self.n = check_positive_int(n, "n")
        rows, cols = _check_shape(shape)
        # One grid checks the geometry and the clamps as OccupancyGrid does, with its messages.
        lo = np.broadcast_to(np.asarray(p_min, dtype=np.float64), (self.n,)).copy()
        hi = np.broadcast_to(np.asarray(p_max, dtype=np.float64), (self.n,)).copy()
        out = np.broadcast_to(np.asarray(outside_prior, dtype=np.float64), (self.n,)).copy()
        for i in range(self.n):
            try:
                check_clamps(lo[i], hi[i])
                check_fraction(out[i], "outside_prior")
            except (TypeError, ValueError) as err:
                raise type(err)(f"grid {i}: {err}") from None
        probe = OccupancyGrid((1, 1), resolution_m, origin_m, prior, float(lo[0]), float(hi[0]), float(out[0]))
        self.resolution_m, self.origin_m = probe.resolution_m, probe.origin_m
        self.p_min, self.p_max, self.outside_prior = lo, hi, out
        self.prob = np.empty((self.n, rows, cols), dtype=np.float64)
        self.prob[...] = check_finite_scalar(prior, "prior")
        for i in range(self.n):
            np.clip(self.prob[i], lo[i], hi[i], out=self.prob[i])
        self._work: dict[str, np.ndarray] = {}

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)`` of every grid."""
        rows, cols = self.prob.shape[1:]
        return rows, cols

    def geometry(self) -> tuple[int, int, float, float, float]:
        """``(rows, cols, origin_x, origin_y, resolution_m)``, the form the kernels take."""
        rows, cols = self.shape
        return rows, cols, self.origin_m[0], self.origin_m[1], self.resolution_m

    def grid(
        self,
        i: int,
        shape: tuple[int, int] | None = None,
        origin_m: tuple[float, float] | None = None,
        resolution_m: float | None = None,
    ) -> OccupancyGrid:
        """Grid ``i`` as an :class:`ism.OccupancyGrid` whose ``prob`` is a view into the batch:
        updating either updates both.

        With ``shape`` (at most the batch's cells), the grid is a smaller map held in the first
        ``rows * cols`` cells of grid ``i``, row by row, with its own ``origin_m`` and
        ``resolution_m`` (the batch's by default): how a batch holds maps of several shapes
        (:class:`envs.core.state.EpisodeState`). The kernels take its :meth:`OccupancyGrid.geometry`.
        """
        g = OccupancyGrid.__new__(OccupancyGrid)
        g.resolution_m = self.resolution_m if resolution_m is None else float(resolution_m)
        g.origin_m = self.origin_m if origin_m is None else (float(origin_m[0]), float(origin_m[1]))
        g.p_min, g.p_max = float(self.p_min[i]), float(self.p_max[i])
        g.outside_prior = float(self.outside_prior[i])
        if shape is None:
            g.prob = self.prob[i]
        else:
            rows, cols = _check_shape(shape)
            if rows * cols > self.prob[i].size:
                raise ValueError(f"shape {shape} holds more cells than a grid of the batch, {self.shape}")
            g.prob = self.prob[i].reshape(-1)[: rows * cols].reshape(rows, cols)
        g._work = None
        return g

    def fill(self, i: int, prior: float) -> None:
        """Set every cell of grid ``i`` to ``prior``, clamped (a new episode's blank map)."""
        self.prob[i] = min(max(float(prior), self.p_min[i]), self.p_max[i])

    def scratch(self, method: str) -> tuple[np.ndarray, ...]:
        """The per-grid scratch arrays of every method, ``(N, rows * cols)`` where ``method`` uses
        them and ``(N, 0)`` where it does not, in :func:`scan_slot`'s order."""
        size = self.prob[0].size
        arrays: list[np.ndarray] = []
        for name in SCRATCH_ORDER:
            dtype, fill, users = SCRATCH[name]
            if method not in users:
                arrays.append(np.empty((self.n, 0), dtype=dtype))
                continue
            if name not in self._work:
                self._work[name] = np.full((self.n, size), fill, dtype=dtype)
            arrays.append(self._work[name])
        return tuple(arrays)

    def drop_scratch(self) -> None:
        """Forget the scratch arrays (after a failed kernel, so that no half-reset state survives)."""
        self._work = {}

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_work"] = {}  # scratch is rebuilt on demand
        return state

    def __repr__(self) -> str:
        return f"GridBatch(n={self.n}, shape={self.shape}, resolution_m={self.resolution_m})"


def method_kernel_args(method: str, resolution_m: float, **options) -> tuple[int, np.ndarray]:
    """``(code, params)`` of a method for :func:`scan_slot`, its options checked as the single
    update checks them (``p_hit``, ``p_miss``, ``alpha_m`` for logodds; ``k``, ``s``,
    ``length_unit`` for approx; none for the exact methods)."""
    if method not in METHOD_CODES:
        raise ValueError(f"method must be one of {sorted(METHOD_CODES)}, got {method!r}")
    params = np.zeros(3, dtype=np.float64)
    if method == "logodds":
        params[:] = logodds_params(resolution_m, **options)
    elif method == "approx":
        params[:2] = approx_params(resolution_m, **options)
    elif options:
        raise TypeError(f"method {method!r} takes no options, got {sorted(options)}")
    return METHOD_CODES[method], params


@njit(cache=True, nogil=True, error_model="numpy")
def scan_slot(
    code: int,
    mparams: np.ndarray,
    prob_flat: np.ndarray,
    geometry: tuple,
    x_m: float,
    y_m: float,
    heading_rad: float,
    angles_rad: np.ndarray,
    ranges_m: np.ndarray,
    sensor_params: SensorParams,
    p_min: float,
    p_max: float,
    outside_prior: float,
    ratio: np.ndarray,
    expo: np.ndarray,
    delta: np.ndarray,
    weight: np.ndarray,
    mark: np.ndarray,
    touched: np.ndarray,
    before: np.ndarray,
) -> tuple:
    """One grid's scan update by the method ``code`` (:data:`METHOD_CODES`), through the very
    kernel of the single update; returns ``(cells touched, entropy change in bits)``."""
    if code == 0 or code == 1:
        return exact_scan(
            prob_flat,
            geometry,
            x_m,
            y_m,
            heading_rad,
            angles_rad,
            ranges_m,
            sensor_params,
            p_min,
            p_max,
            outside_prior,
            code == 1,
            ratio,
            expo,
            mark,
            touched,
            before,
        )
    z_min, z_max = sensor_params.z_min_m, sensor_params.z_max_m
    if code == 2:
        return logodds_scan(
            prob_flat,
            geometry,
            x_m,
            y_m,
            heading_rad,
            angles_rad,
            ranges_m,
            z_min,
            z_max,
            mparams[0],
            mparams[1],
            mparams[2],
            p_min,
            p_max,
            ratio,
            expo,
            mark,
            touched,
        )
    return approx_scan(
        prob_flat,
        geometry,
        x_m,
        y_m,
        heading_rad,
        angles_rad,
        ranges_m,
        z_min,
        z_max,
        mparams[0],
        mparams[1],
        p_min,
        p_max,
        delta,
        weight,
        mark,
        touched,
    )


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def _update_batch(
    code: int,
    mparams: np.ndarray,
    prob: np.ndarray,
    geometry: tuple,
    poses: np.ndarray,
    angles_rad: np.ndarray,
    ranges_m: np.ndarray,
    sensor_params: SensorParams,
    p_min: np.ndarray,
    p_max: np.ndarray,
    outside_prior: np.ndarray,
    ratio: np.ndarray,
    expo: np.ndarray,
    delta: np.ndarray,
    weight: np.ndarray,
    mark: np.ndarray,
    touched: np.ndarray,
    before: np.ndarray,
    counts: np.ndarray,
    dh: np.ndarray,
) -> None:
    for i in prange(prob.shape[0]):
        nt, change = scan_slot(
            code,
            mparams,
            prob[i],
            geometry,
            poses[i, 0],
            poses[i, 1],
            poses[i, 2],
            angles_rad,
            ranges_m[i],
            sensor_params,
            p_min[i],
            p_max[i],
            outside_prior[i],
            ratio[i],
            expo[i],
            delta[i],
            weight[i],
            mark[i],
            touched[i],
            before[i],
        )
        counts[i] = nt
        dh[i] = change


@njit(cache=True, error_model="numpy")
def _first_outside_rows(prob: np.ndarray, p_min: np.ndarray, p_max: np.ndarray) -> tuple:
    """``(grid, flat index)`` of the first probability outside its grid's clamps, or ``(-1, -1)``."""
    for i in range(prob.shape[0]):
        for c in range(prob.shape[1]):
            v = prob[i, c]
            if not (p_min[i] <= v <= p_max[i]):
                return i, c
    return -1, -1


def _check_batch_input(
    batch: GridBatch, poses: npt.ArrayLike, angles_rad: npt.ArrayLike, ranges_m: npt.ArrayLike, sensor: BeamModel
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every check of :func:`ism.scan.prepare_scan`, once for the batch; errors name the grid."""
    if not isinstance(batch, GridBatch):
        raise TypeError(f"batch must be an ism.GridBatch, got {type(batch).__name__}")
    if not isinstance(sensor, BeamModel):
        raise TypeError(f"sensor must be an ism.BeamModel, got {type(sensor).__name__}")
    n = batch.n
    prob = batch.prob
    if not (prob.dtype == np.float64 and prob.ndim == 3 and prob.flags.c_contiguous and prob.flags.writeable):
        raise ValueError("batch.prob must be a writeable C-contiguous (N, rows, cols) float64 array")
    i, c = _first_outside_rows(prob.reshape(n, -1), batch.p_min, batch.p_max)
    if i >= 0:
        raise ValueError(
            f"grid {i}: batch.prob[{i}] must hold probabilities in [p_min, p_max] = "
            f"[{batch.p_min[i]}, {batch.p_max[i]}], found {prob.reshape(n, -1)[i, c]} at flat index {c}"
        )
    outside = batch.outside_prior
    if np.any(outside > 0.0) and sensor.z_max_m / batch.resolution_m > MAX_OUTSIDE_RAY_CELLS:
        i = int(np.flatnonzero(outside > 0.0)[0])
        raise ValueError(
            f"grid {i}: sensor.z_max_m / resolution_m must be at most {MAX_OUTSIDE_RAY_CELLS:.0e} cells when "
            f"outside_prior > 0, got {sensor.z_max_m / batch.resolution_m:.3g}"
        )
    p = np.asarray(poses)
    if p.dtype.kind not in "fiu" or p.shape != (n, 3):
        raise ValueError(f"poses must be real numbers of shape ({n}, 3) (x_m, y_m, heading_rad), got {p.shape}")
    p = np.ascontiguousarray(p, dtype=np.float64)
    bad = np.flatnonzero(~np.all(np.isfinite(p), axis=1))
    if bad.size:
        raise ValueError(f"grid {bad[0]}: poses[{bad[0]}] must be finite, got {p[bad[0]].tolist()}")
    angles = check_vector(angles_rad, "angles_rad")
    z = np.asarray(ranges_m)
    if z.ndim != 2 or z.shape != (n, angles.size):
        raise ValueError(f"ranges_m must have shape ({n}, {angles.size}) (one reading per grid and ray), got {z.shape}")
    ranges = np.empty(z.shape, dtype=np.float64)
    for i in range(n):
        try:
            ranges[i] = sensor.normalize_readings(z[i], angles.size, name=f"ranges_m[{i}]")
        except (TypeError, ValueError) as err:
            raise type(err)(f"grid {i}: {err}") from None
    return p, angles, ranges


def update_scan_batch(
    batch: GridBatch,
    poses: npt.ArrayLike,
    angles_rad: npt.ArrayLike,
    ranges_m: npt.ArrayLike,
    sensor: BeamModel,
    method: str = "exact",
    **options,
) -> BatchScanUpdate:
    """Update every grid of ``batch`` in place with its own scan, the grids in parallel.

    Grid ``i`` gets exactly what ``ism.update_scan_cells(batch.grid(i), poses[i], angles_rad,
    ranges_m[i], sensor, method, **options)`` would give it, bit for bit. The input is checked
    once, before any grid is touched: one bad grid refuses the whole call, its index in the
    message, and no grid changes.

    :param batch: the grids, updated in place.
    :param poses: ``(N, 3)`` sensor poses ``(x_m, y_m, heading_rad)``.
    :param angles_rad: ray angles relative to the heading, shared by every scan, ``(n_rays,)``.
    :param ranges_m: ``(N, n_rays)`` readings (max readings as in :func:`ism.update_scan`).
    :param sensor: the beam model.
    :param method: ``"exact"``, ``"sequential"``, ``"logodds"`` or ``"approx"``.
    :param options: the method's options, as for :func:`ism.update_scan`.
    """
    code, mparams = method_kernel_args(method, getattr(batch, "resolution_m", 1.0), **options)
    p, angles, ranges = _check_batch_input(batch, poses, angles_rad, ranges_m, sensor)
    n = batch.n
    counts = np.zeros(n, dtype=np.int64)
    dh = np.zeros(n, dtype=np.float64)
    scratch = batch.scratch(method)
    try:
        _update_batch(
            code,
            mparams,
            batch.prob.reshape(n, -1),
            batch.geometry(),
            p,
            angles,
            ranges,
            sensor.kernel_params(),
            batch.p_min,
            batch.p_max,
            batch.outside_prior,
            *scratch,
            counts,
            dh,
        )
    except BaseException:
        batch.drop_scratch()
        raise
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    touched = scratch[5]
    flat = np.concatenate([touched[i, : counts[i]] for i in range(n)]) if n else np.empty(0, np.int64)
    return BatchScanUpdate(dh, flat, offsets)
