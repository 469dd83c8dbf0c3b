"""The occupancy grid: independent binary cells with occupancy probabilities.

Conventions, written once here and used everywhere:

* ``prob[row, col]`` holds ``P(m = 1)`` of the cell; rows grow with ``y``, columns with ``x``
  (``[row, col] = [y, x]``).
* ``origin_m = (x0, y0)`` is the world position of the outer corner of cell ``(0, 0)``; cell
  ``(row, col)`` covers ``[x0 + col*res, x0 + (col+1)*res) x [y0 + row*res, y0 + (row+1)*res)``.
* Probabilities live in ``[p_min, p_max]``: a cell at exactly 0 or 1 could never change again
  (docs: The model and its math, model.md).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from ism._checks import (
    as_real_array,
    check_clamps,
    check_finite_scalar,
    check_fraction,
    check_positive_int,
    check_probability_array,
)
from ism.files import write_atomic
from ism.scratch import scratch_array

__all__ = ["OccupancyGrid", "cell_entropy_bits", "density_prior", "entropy_bits"]


def density_prior(resolution_m: float) -> float:
    """The prior per cell (or voxel) with the first author's obstacle density: 0.1 per 7.5 cm cell
    (ogm_ae). A ray survives a metre with the same probability whatever the cell size, so the
    exact model reads a return the same way on 5 cm and on 2.5 cm cells."""
    return 1.0 - 0.9 ** (resolution_m / 0.075)


_FORMAT_VERSION = 2  # 2 added outside_prior; version 1 files load with outside_prior = 0


@njit(cache=True, inline="always")
def binary_entropy_bits(p: float) -> float:
    """``H(p) = -p log2 p - (1-p) log2 (1-p)``; 0 at p in {0, 1} (docs: The model and its math, model.md)."""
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
    :param outside_prior: occupancy probability assumed for space beyond the grid, where a ray
        may run on before ``z_max``. The default 0 says the grid is the whole world (nothing
        outside can block or return a beam), as :func:`ism.cast_ranges` simulates it. When the
        grid may be smaller than what the sensor sees, pass the prior: the exact methods then run
        rays on through virtual cells at this probability, at a cost that grows with
        ``z_max / resolution_m``.
    """

    def __init__(
        self,
        shape: tuple[int, int],
        resolution_m: float,
        origin_m: tuple[float, float] = (0.0, 0.0),
        prior: float | np.ndarray = 0.5,
        p_min: float = 1e-4,
        p_max: float = 1.0 - 1e-4,
        outside_prior: float = 0.0,
    ) -> None:
        rows, cols = _check_shape(shape)
        self.resolution_m = check_finite_scalar(resolution_m, "resolution_m", positive=True)
        try:
            ox, oy = (check_finite_scalar(v, "origin_m") for v in origin_m)
        except (TypeError, ValueError) as err:
            raise ValueError(f"origin_m must be a pair (x, y) of finite numbers in metres, got {origin_m!r}") from err
        self.origin_m = (ox, oy)
        self.p_min, self.p_max = check_clamps(p_min, p_max)
        prior_arr = check_probability_array(prior, "prior")
        if prior_arr.ndim != 0 and prior_arr.shape != (rows, cols):
            raise ValueError(f"prior must be a scalar or an array of shape {(rows, cols)}, got shape {prior_arr.shape}")
        self.outside_prior = check_fraction(outside_prior, "outside_prior")
        self.prob = np.empty((rows, cols), dtype=np.float64)
        self.prob[...] = prior_arr
        np.clip(self.prob, self.p_min, self.p_max, out=self.prob)
        self._work: dict[str, np.ndarray] | None = None

    # ----------------------------------------------------------------- geometry
    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        rows, cols = self.prob.shape
        return rows, cols

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the grid in metres."""
        rows, cols = self.shape
        ox, oy = self.origin_m
        return (ox, ox + cols * self.resolution_m, oy, oy + rows * self.resolution_m)

    def geometry(self) -> tuple[int, int, float, float, float]:
        """``(rows, cols, origin_x, origin_y, resolution_m)``, the form the kernels take."""
        rows, cols = self.shape
        return rows, cols, self.origin_m[0], self.origin_m[1], self.resolution_m

    def world_to_cell(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Cell ``(row, col)`` that contains world point(s) ``(x, y)``; may lie outside the grid.

        :param x_m: world x in metres, a scalar or an array; finite.
        :param y_m: world y in metres, broadcastable with ``x_m``; finite.
        :return: int64 ``(row, col)`` arrays of the broadcast shape.
        """
        x = as_real_array(x_m, "x_m")
        y = as_real_array(y_m, "y_m")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise ValueError("x_m and y_m must be finite")
        gx, gy = to_grid_units.py_func(x, y, self.origin_m[0], self.origin_m[1], self.resolution_m)
        return np.floor(gy).astype(np.int64), np.floor(gx).astype(np.int64)

    def cell_to_world(self, row: np.ndarray | int, col: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
        """World ``(x, y)`` in metres of the centre of cell(s) ``(row, col)``."""
        return cell_centre_world.py_func(
            as_real_array(row, "row"), as_real_array(col, "col"), self.origin_m[0], self.origin_m[1], self.resolution_m
        )

    def contains(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray | bool:
        """Whether world point(s) ``(x, y)`` lie inside the grid (a bool, or a bool array)."""
        row, col = self.world_to_cell(x_m, y_m)
        inside = (row >= 0) & (row < self.shape[0]) & (col >= 0) & (col < self.shape[1])
        return bool(inside) if inside.ndim == 0 else inside

    # ------------------------------------------------------------------ entropy
    def entropy(self) -> float:
        """Total map entropy in bits (docs: The model and its math, model.md)."""
        return float(_entropy_sum(self.prob.ravel()))

    def cell_entropy(self) -> np.ndarray:
        """Per-cell entropy in bits, shape ``(rows, cols)``."""
        out = np.empty(self.prob.size, dtype=np.float64)
        _entropy_cells(self.prob.ravel(), out)
        return out.reshape(self.shape)

    # ----------------------------------------------------------------- copy, io
    def copy(self) -> OccupancyGrid:
        """An independent copy (probabilities, geometry and clamps)."""
        new = type(self).__new__(type(self))
        new.resolution_m = self.resolution_m
        new.origin_m = self.origin_m
        new.p_min, new.p_max = self.p_min, self.p_max
        new.outside_prior = self.outside_prior
        new.prob = self.prob.copy()
        new._work = None
        return new

    __copy__ = copy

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
            and self.outside_prior == other.outside_prior
            and np.array_equal(self.prob, other.prob)
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (
            f"OccupancyGrid(shape={self.shape}, resolution_m={self.resolution_m}, "
            f"origin_m={self.origin_m}, entropy={self.entropy():.1f} bits)"
        )

    def save(self, path: str | Path) -> Path:
        """Write the grid to an ``.npz`` file (no pickle), atomically; returns the path written.

        ``.npz`` is appended to ``path`` unless it already ends so (in any case).
        """
        return write_atomic(
            _npz_path(path),
            lambda tmp: np.savez_compressed(
                tmp,
                format_version=np.int64(_FORMAT_VERSION),
                prob=self.prob,
                resolution_m=np.float64(self.resolution_m),
                origin_m=np.asarray(self.origin_m, dtype=np.float64),
                clamps=np.asarray((self.p_min, self.p_max), dtype=np.float64),
                outside_prior=np.float64(self.outside_prior),
            ),
        )

    @classmethod
    def load(cls, path: str | Path) -> OccupancyGrid:
        """Read a grid written by :meth:`save` (``.npz`` may be left off ``path``); the contents
        are checked like constructor input."""
        path = Path(path)
        if not path.exists():
            path = _npz_path(path)
        try:
            data = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as err:
            raise ValueError(f"{path}: not a readable .npz grid file ({err})") from err
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError(f"{path}: not an .npz grid file (it holds a single array)")
        with data:
            if "format_version" not in data.files:
                raise ValueError(f"{path}: not an exactmap grid file, missing arrays ['format_version']")
            version = int(data["format_version"])
            if version not in (1, _FORMAT_VERSION):
                raise ValueError(f"{path}: grid format_version {version}, this library reads 1 and {_FORMAT_VERSION}")
            needed = {"prob", "resolution_m", "origin_m", "clamps"} | ({"outside_prior"} if version >= 2 else set())
            missing = needed - set(data.files)
            if missing:
                raise ValueError(f"{path}: not an exactmap grid file, missing arrays {sorted(missing)}")
            outside = float(data["outside_prior"]) if version >= 2 else 0.0
            prob = np.array(data["prob"], dtype=np.float64)
            clamps = np.asarray(data["clamps"], dtype=np.float64).ravel()
            origin = np.asarray(data["origin_m"], dtype=np.float64).ravel()
            if prob.ndim != 2 or clamps.size != 2 or origin.size != 2 or data["resolution_m"].size != 1:
                raise ValueError(
                    f"{path}: malformed grid file (prob shape {prob.shape}, clamps {clamps.size}, origin {origin.size})"
                )
            return cls(
                prob.shape,
                float(data["resolution_m"]),
                (float(origin[0]), float(origin[1])),
                prob,
                float(clamps[0]),
                float(clamps[1]),
                outside,
            )

    # ------------------------------------------------------------- internals
    def _scratch(self, name: str) -> np.ndarray:
        """A scratch array of the grid's size that the scan kernels reuse and reset after every
        scan (:func:`ism.scratch.scratch_array`)."""
        return scratch_array(self, name)


def _npz_path(path: str | Path) -> Path:
    path = Path(path)
    return path if path.suffix.lower() == ".npz" else path.with_name(path.name + ".npz")


@njit(cache=True)
def to_grid_units(x_m, y_m, origin_x: float, origin_y: float, resolution_m: float):
    """World metres to continuous cell units ``(gx, gy)``: cell ``(row, col)`` is
    ``[col, col+1) x [row, row+1)``. Scalars or arrays; the one world-to-grid transform."""
    return (x_m - origin_x) / resolution_m, (y_m - origin_y) / resolution_m


@njit(cache=True)
def cell_centre_world(row, col, origin_x: float, origin_y: float, resolution_m: float):
    """World ``(x, y)`` of the centre of cell ``(row, col)``; scalars or arrays."""
    return origin_x + (col + 0.5) * resolution_m, origin_y + (row + 0.5) * resolution_m


def _check_shape(shape: object) -> tuple[int, int]:
    try:
        items: tuple[Any, ...] = tuple(shape)  # type: ignore[arg-type]  # checked: TypeError below
    except TypeError:
        raise ValueError(f"shape must be a pair (rows, cols) of positive integers, got {shape!r}") from None
    if len(items) != 2:
        raise ValueError(f"shape must be a pair (rows, cols) of positive integers, got {shape!r}")
    return check_positive_int(items[0], "shape[0] (rows)"), check_positive_int(items[1], "shape[1] (cols)")
