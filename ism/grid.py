"""The occupancy grid: independent binary cells with occupancy probabilities.

Conventions, written once here and used everywhere:

* ``prob[row, col]`` holds ``P(m = 1)`` of the cell; rows grow with ``y``, columns with ``x``
  (``[row, col] = [y, x]``).
* ``origin_m = (x0, y0)`` is the world position of the outer corner of cell ``(0, 0)``; cell
  ``(row, col)`` covers ``[x0 + col*res, x0 + (col+1)*res) x [y0 + row*res, y0 + (row+1)*res)``.
* Probabilities live in ``[p_min, p_max]``: a cell at exactly 0 or 1 could never change again
  (ism.md section 4).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit

from ism._checks import check_finite_scalar, check_probability_array

__all__ = ["OccupancyGrid", "cell_entropy_bits", "entropy_bits"]

_FORMAT_VERSION = 1


@njit(cache=True, inline="always")
def binary_entropy_bits(p: float) -> float:
    """``H(p) = -p log2 p - (1-p) log2 (1-p)``; 0 at p in {0, 1} (ism.md section 6)."""
    if p <= 0.0 or p >= 1.0:
        return 0.0
    return -(p * math.log2(p) + (1.0 - p) * math.log2(1.0 - p))


@njit(cache=True)
def _entropy_sum(prob_flat: np.ndarray) -> float:
    total = 0.0
    for i in range(prob_flat.size):
        total += binary_entropy_bits(prob_flat[i])
    return total


@njit(cache=True)
def _entropy_cells(prob_flat: np.ndarray, out: np.ndarray) -> None:
    for i in range(prob_flat.size):
        out[i] = binary_entropy_bits(prob_flat[i])


def entropy_bits(prob: np.ndarray) -> float:
    """Total entropy in bits of independent cells with occupancy probabilities ``prob``."""
    p = check_probability_array(prob, "prob")
    return float(_entropy_sum(np.ascontiguousarray(p, dtype=np.float64).ravel()))


def cell_entropy_bits(prob: np.ndarray) -> np.ndarray:
    """Per-cell entropy in bits, same shape as ``prob``."""
    p = np.ascontiguousarray(check_probability_array(prob, "prob"), dtype=np.float64)
    out = np.empty(p.size, dtype=np.float64)
    _entropy_cells(p.ravel(), out)
    return out.reshape(p.shape)


class OccupancyGrid:
    """A 2-D grid of independent binary cells with float64 occupancy probabilities.

    :param shape: ``(rows, cols)``, both at least 1.
    :param resolution_m: side of a square cell in metres, > 0.
    :param origin_m: world ``(x, y)`` of the outer corner of cell ``(0, 0)``.
    :param prior: initial occupancy probability, a scalar or an array of ``shape``; values are
        clamped into ``[p_min, p_max]``.
    :param p_min: lower clamp of every probability, in ``(0, p_max)``.
    :param p_max: upper clamp of every probability, in ``(p_min, 1)``.
    """

    def __init__(
        self,
        shape: tuple[int, int],
        resolution_m: float,
        origin_m: tuple[float, float] = (0.0, 0.0),
        prior: float | np.ndarray = 0.5,
        p_min: float = 1e-4,
        p_max: float = 1.0 - 1e-4,
    ) -> None:
        rows, cols = _check_shape(shape)
        self.resolution_m = check_finite_scalar(resolution_m, "resolution_m", positive=True)
        if len(tuple(origin_m)) != 2:
            raise ValueError(f"origin_m must be a pair (x, y) in metres, got {origin_m!r}")
        ox, oy = (check_finite_scalar(v, "origin_m") for v in origin_m)
        self.origin_m = (ox, oy)
        self.p_min, self.p_max = _check_clamps(p_min, p_max)
        prior_arr = check_probability_array(np.asarray(prior, dtype=np.float64), "prior")
        if prior_arr.ndim != 0 and prior_arr.shape != (rows, cols):
            raise ValueError(
                f"prior must be a scalar or an array of shape {(rows, cols)}, got shape {prior_arr.shape}"
            )
        self.prob = np.empty((rows, cols), dtype=np.float64)
        self.prob[...] = prior_arr
        np.clip(self.prob, self.p_min, self.p_max, out=self.prob)
        self._work: dict[str, np.ndarray] | None = None

    # ----------------------------------------------------------------- geometry
    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        return self.prob.shape  # type: ignore[return-value]

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the grid in metres."""
        rows, cols = self.shape
        ox, oy = self.origin_m
        return (ox, ox + cols * self.resolution_m, oy, oy + rows * self.resolution_m)

    def world_to_cell(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Cell ``(row, col)`` that contains world point(s) ``(x, y)``; may lie outside the grid."""
        col = np.floor((np.asarray(x_m, dtype=np.float64) - self.origin_m[0]) / self.resolution_m)
        row = np.floor((np.asarray(y_m, dtype=np.float64) - self.origin_m[1]) / self.resolution_m)
        return row.astype(np.int64), col.astype(np.int64)

    def cell_to_world(self, row: np.ndarray | int, col: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
        """World ``(x, y)`` of the centre of cell(s) ``(row, col)``."""
        x = self.origin_m[0] + (np.asarray(col, dtype=np.float64) + 0.5) * self.resolution_m
        y = self.origin_m[1] + (np.asarray(row, dtype=np.float64) + 0.5) * self.resolution_m
        return x, y

    def contains(self, x_m: float, y_m: float) -> bool:
        """Whether world point ``(x, y)`` lies inside the grid."""
        row, col = self.world_to_cell(x_m, y_m)
        return bool(0 <= row < self.shape[0] and 0 <= col < self.shape[1])

    # ------------------------------------------------------------------ entropy
    def entropy(self) -> float:
        """Total map entropy in bits (ism.md section 6)."""
        return float(_entropy_sum(self.prob.ravel()))

    def cell_entropy(self) -> np.ndarray:
        """Per-cell entropy in bits, shape ``(rows, cols)``."""
        out = np.empty(self.prob.size, dtype=np.float64)
        _entropy_cells(self.prob.ravel(), out)
        return out.reshape(self.shape)

    # ----------------------------------------------------------------- copy, io
    def copy(self) -> "OccupancyGrid":
        """An independent copy (probabilities, geometry and clamps)."""
        new = OccupancyGrid.__new__(OccupancyGrid)
        new.resolution_m = self.resolution_m
        new.origin_m = self.origin_m
        new.p_min, new.p_max = self.p_min, self.p_max
        new.prob = self.prob.copy()
        new._work = None
        return new

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_work"] = None  # scratch buffers are rebuilt on demand
        return state

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, OccupancyGrid):
            return NotImplemented
        return (
            self.resolution_m == other.resolution_m
            and self.origin_m == other.origin_m
            and self.p_min == other.p_min
            and self.p_max == other.p_max
            and np.array_equal(self.prob, other.prob)
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (
            f"OccupancyGrid(shape={self.shape}, resolution_m={self.resolution_m}, "
            f"origin_m={self.origin_m}, entropy={self.entropy():.1f} bits)"
        )

    def save(self, path: str | Path) -> Path:
        """Write the grid to an ``.npz`` file (no pickle), atomically; returns the path written."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(
            tmp,
            format_version=np.int64(_FORMAT_VERSION),
            prob=self.prob,
            resolution_m=np.float64(self.resolution_m),
            origin_m=np.asarray(self.origin_m, dtype=np.float64),
            clamps=np.asarray((self.p_min, self.p_max), dtype=np.float64),
        )
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "OccupancyGrid":
        """Read a grid written by :meth:`save`; the file is checked like constructor input."""
        with np.load(Path(path), allow_pickle=False) as data:
            missing = {"format_version", "prob", "resolution_m", "origin_m", "clamps"} - set(data.files)
            if missing:
                raise ValueError(f"{path}: not an exactmap grid file, missing arrays {sorted(missing)}")
            version = int(data["format_version"])
            if version != _FORMAT_VERSION:
                raise ValueError(f"{path}: grid format_version {version}, this library reads {_FORMAT_VERSION}")
            prob = np.array(data["prob"], dtype=np.float64)
            if prob.ndim != 2:
                raise ValueError(f"{path}: prob must be 2-D, got shape {prob.shape}")
            p_min, p_max = (float(v) for v in data["clamps"])
            ox, oy = (float(v) for v in data["origin_m"])
            return cls(prob.shape, float(data["resolution_m"]), (ox, oy), prob, p_min, p_max)

    # ------------------------------------------------------------- internals
    def _workspace(self) -> dict[str, np.ndarray]:
        """Scratch arrays the scan kernels reuse between calls (reset after every scan)."""
        if self._work is None or self._work["ratio"].size != self.prob.size:
            n = self.prob.size
            self._work = {
                "ratio": np.ones(n, dtype=np.float64),
                "expo": np.zeros(n, dtype=np.int64),
                "delta": np.zeros(n, dtype=np.float64),
                "weight": np.zeros(n, dtype=np.float64),
                "mark": np.zeros(n, dtype=np.uint8),
                "touched": np.empty(n, dtype=np.int64),
                "before": np.empty(n, dtype=np.float64),
            }
        return self._work


def _check_shape(shape: tuple[int, int]) -> tuple[int, int]:
    try:
        rows, cols = (int(v) for v in shape)
    except (TypeError, ValueError):
        raise ValueError(f"shape must be a pair (rows, cols) of positive integers, got {shape!r}") from None
    if rows < 1 or cols < 1 or (rows, cols) != tuple(shape):
        raise ValueError(f"shape must be a pair (rows, cols) of positive integers, got {shape!r}")
    return rows, cols


def _check_clamps(p_min: float, p_max: float) -> tuple[float, float]:
    p_min = check_finite_scalar(p_min, "p_min")
    p_max = check_finite_scalar(p_max, "p_max")
    if not 0.0 < p_min < p_max < 1.0:
        raise ValueError(f"p_min and p_max must satisfy 0 < p_min < p_max < 1, got p_min={p_min}, p_max={p_max}")
    return p_min, p_max
