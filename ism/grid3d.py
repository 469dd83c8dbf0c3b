"""The voxel grid: the occupancy grid of :mod:`ism.grid` in three dimensions.

Conventions, the 2-D grid's with a third axis:

* ``prob[layer, row, col]`` holds ``P(m = 1)`` of the voxel; layers grow with ``z``, rows with
  ``y``, columns with ``x`` (``[layer, row, col] = [z, y, x]``), and the flat index is
  ``(layer * rows + row) * cols + col``, as in ``prob.ravel()``. A grid of one layer is a 2-D
  grid's cells with the same flat indices.
* ``origin_m = (x0, y0, z0)`` is the world position of the outer corner of voxel ``(0, 0, 0)``;
  voxels are cubes of side ``resolution_m``, half-open as the 2-D cells are.
* Probabilities live in ``[p_min, p_max]`` and the entropy is the 2-D grid's, voxel by voxel.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ism._checks import check_clamps, check_finite_scalar, check_fraction, check_positive_int, check_probability_array
from ism.grid import _entropy_cells, _entropy_sum
from ism.scratch import scratch_array

__all__ = ["MAX_VOXELS", "OccupancyGrid3D", "check_voxel_grid"]

#: The most voxels a grid may hold (2^30, 8 GiB of float64 probabilities): a larger shape is a
#: mistake in its units far more often than a map.
MAX_VOXELS = 1 << 30


class OccupancyGrid3D:
    """A 3-D grid of independent binary voxels with float64 occupancy probabilities.

    :param shape: ``(layers, rows, cols)``, each at least 1, at most :data:`MAX_VOXELS` voxels.
    :param resolution_m: side of a cubic voxel in metres, > 0.
    :param origin_m: world ``(x, y, z)`` of the outer corner of voxel ``(0, 0, 0)``.
    :param prior: initial occupancy probability, a scalar or an array of ``shape``; values are
        clamped into ``[p_min, p_max]``.
    :param p_min: lower clamp of every probability, in ``(0, p_max)``.
    :param p_max: upper clamp of every probability, in ``(p_min, 1)``.
    :param outside_prior: occupancy probability of space beyond the grid, as
        :class:`ism.OccupancyGrid`'s (0: the grid is the whole world).
    """

    def __init__(
        self,
        shape: tuple[int, int, int],
        resolution_m: float,
        origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
        prior: float | np.ndarray = 0.5,
        p_min: float = 1e-4,
        p_max: float = 1.0 - 1e-4,
        outside_prior: float = 0.0,
    ) -> None:
        layers, rows, cols = _check_shape(shape)
        self.resolution_m = check_finite_scalar(resolution_m, "resolution_m", positive=True)
        try:
            ox, oy, oz = (check_finite_scalar(v, "origin_m") for v in origin_m)
        except (TypeError, ValueError) as err:
            raise ValueError(f"origin_m must be (x, y, z), three finite numbers in metres, got {origin_m!r}") from err
        self.origin_m = (ox, oy, oz)
        self.p_min, self.p_max = check_clamps(p_min, p_max)
        prior_arr = check_probability_array(prior, "prior")
        if prior_arr.ndim != 0 and prior_arr.shape != (layers, rows, cols):
            raise ValueError(
                f"prior must be a scalar or an array of shape {(layers, rows, cols)}, got shape {prior_arr.shape}"
            )
        self.outside_prior = check_fraction(outside_prior, "outside_prior")
        self.prob = np.empty((layers, rows, cols), dtype=np.float64)
        self.prob[...] = prior_arr
        np.clip(self.prob, self.p_min, self.p_max, out=self.prob)
        self._work: dict[str, np.ndarray] | None = None

    # ----------------------------------------------------------------- geometry
    @property
    def shape(self) -> tuple[int, int, int]:
        """``(layers, rows, cols)``."""
        layers, rows, cols = self.prob.shape
        return layers, rows, cols

    @property
    def extent_m(self) -> tuple[float, float, float, float, float, float]:
        """``(x_min, x_max, y_min, y_max, z_min, z_max)`` of the grid in metres."""
        layers, rows, cols = self.shape
        ox, oy, oz = self.origin_m
        res = self.resolution_m
        return ox, ox + cols * res, oy, oy + rows * res, oz, oz + layers * res

    def geometry(self) -> tuple[int, int, int, float, float, float, float]:
        """``(layers, rows, cols, origin_x, origin_y, origin_z, resolution_m)``, the form the kernels take."""
        layers, rows, cols = self.shape
        return layers, rows, cols, *self.origin_m, self.resolution_m

    def world_to_voxel(self, x_m: Any, y_m: Any, z_m: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Voxel ``(layer, row, col)`` that contains world point(s) ``(x, y, z)``; may lie outside the grid."""
        ox, oy, oz = self.origin_m
        res = self.resolution_m
        col = np.floor((np.asarray(x_m, dtype=np.float64) - ox) / res).astype(np.int64)
        row = np.floor((np.asarray(y_m, dtype=np.float64) - oy) / res).astype(np.int64)
        layer = np.floor((np.asarray(z_m, dtype=np.float64) - oz) / res).astype(np.int64)
        return layer, row, col

    def voxel_to_world(self, layer: Any, row: Any, col: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World ``(x, y, z)`` of the centre of voxel(s) ``(layer, row, col)``."""
        ox, oy, oz = self.origin_m
        res = self.resolution_m
        return (
            ox + (np.asarray(col) + 0.5) * res,
            oy + (np.asarray(row) + 0.5) * res,
            oz + (np.asarray(layer) + 0.5) * res,
        )

    def contains(self, x_m: Any, y_m: Any, z_m: Any) -> np.ndarray | bool:
        """Whether world point(s) lie inside the grid."""
        layer, row, col = self.world_to_voxel(x_m, y_m, z_m)
        layers, rows, cols = self.shape
        inside = (layer >= 0) & (layer < layers) & (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        return bool(inside) if inside.ndim == 0 else inside

    # ------------------------------------------------------------------ entropy
    def entropy(self) -> float:
        """Total map entropy in bits."""
        return float(_entropy_sum(self.prob.ravel()))

    def cell_entropy(self) -> np.ndarray:
        """Per-voxel entropy in bits, shape ``(layers, rows, cols)``."""
        out = np.empty(self.prob.size, dtype=np.float64)
        _entropy_cells(self.prob.ravel(), out)
        return out.reshape(self.shape)

    # --------------------------------------------------------------------- copy
    def copy(self) -> OccupancyGrid3D:
        """An independent copy (probabilities, geometry and clamps)."""
        new = type(self).__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.prob = self.prob.copy()
        new._work = None
        return new

    __copy__ = copy

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_work"] = None  # scratch buffers are rebuilt on demand
        return state

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, OccupancyGrid3D):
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
            f"OccupancyGrid3D(shape={self.shape}, resolution_m={self.resolution_m}, "
            f"origin_m={self.origin_m}, entropy={self.entropy():.1f} bits)"
        )

    # ------------------------------------------------------------- internals
    def _scratch(self, name: str) -> np.ndarray:
        """A scratch array of the grid's size (:func:`ism.scratch.scratch_array`)."""
        return scratch_array(self, name)


def _check_shape(shape: object) -> tuple[int, int, int]:
    form = f"shape must be (layers, rows, cols), three positive integers, got {shape!r}"
    try:
        items: tuple[Any, ...] = tuple(shape)  # type: ignore[arg-type]  # checked: TypeError below
    except TypeError:
        raise ValueError(form) from None
    if len(items) != 3:
        raise ValueError(form)
    layers = check_positive_int(items[0], "shape[0] (layers)")
    rows = check_positive_int(items[1], "shape[1] (rows)")
    cols = check_positive_int(items[2], "shape[2] (cols)")
    if layers * rows * cols > MAX_VOXELS:
        raise ValueError(f"shape must hold at most {MAX_VOXELS:,} voxels, got {shape!r} ({layers * rows * cols:,})")
    return layers, rows, cols


def check_voxel_grid(grid: object, name: str = "grid") -> OccupancyGrid3D:
    """``grid`` if it is an :class:`OccupancyGrid3D`, else a TypeError naming ``name``."""
    if not isinstance(grid, OccupancyGrid3D):
        raise TypeError(f"{name} must be an ism.OccupancyGrid3D, got {type(grid).__name__}")
    return grid
