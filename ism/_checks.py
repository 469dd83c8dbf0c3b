"""Input checks shared by the public functions: each names the parameter and what is allowed."""

from __future__ import annotations

import math
from numbers import Real

import numpy as np


def check_finite_scalar(value: object, name: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    """``value`` as a finite float; ``positive`` demands > 0, ``nonnegative`` demands >= 0."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (Real, np.number)):
        raise TypeError(f"{name} must be a real number, got {value!r} of type {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    if positive and not v > 0.0:
        raise ValueError(f"{name} must be > 0, got {v}")
    if nonnegative and not v >= 0.0:
        raise ValueError(f"{name} must be >= 0, got {v}")
    return v


def check_fraction(value: object, name: str, *, open_low: bool = False, open_high: bool = False) -> float:
    """``value`` as a float in ``[0, 1]`` (ends excluded where asked)."""
    v = check_finite_scalar(value, name)
    low_ok = v > 0.0 if open_low else v >= 0.0
    high_ok = v < 1.0 if open_high else v <= 1.0
    if not (low_ok and high_ok):
        lo = "(" if open_low else "["
        hi = ")" if open_high else "]"
        raise ValueError(f"{name} must lie in {lo}0, 1{hi}, got {v}")
    return v


def check_probability_array(value: object, name: str) -> np.ndarray:
    """``value`` as a float64 array with every entry in ``[0, 1]`` (no NaN)."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.size and not (np.all(arr >= 0.0) and np.all(arr <= 1.0)):
        bad = arr[~((arr >= 0.0) & (arr <= 1.0))].ravel()[0]
        raise ValueError(f"{name} must hold probabilities in [0, 1] (no NaN), found {bad}")
    return arr


def check_vector(value: object, name: str, length: int | None = None, *, allow_nan: bool = False) -> np.ndarray:
    """``value`` as a contiguous 1-D float64 array, of ``length`` if given; NaN only if allowed."""
    arr = np.ascontiguousarray(value, dtype=np.float64)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    if length is not None and arr.shape[0] != length:
        raise ValueError(f"{name} must have length {length}, got {arr.shape[0]}")
    if allow_nan:
        if np.any(np.isneginf(arr)):
            raise ValueError(f"{name} must not hold -inf")
    elif not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, found {arr[~np.isfinite(arr)][0]}")
    return arr


def check_pose(pose: object) -> tuple[float, float, float]:
    """``pose`` as ``(x_m, y_m, heading_rad)``, all finite."""
    try:
        items = tuple(pose)  # type: ignore[arg-type]
    except TypeError:
        raise ValueError(f"pose must be (x_m, y_m, heading_rad), got {pose!r}") from None
    if len(items) != 3:
        raise ValueError(f"pose must be (x_m, y_m, heading_rad), got {len(items)} values")
    x, y, h = (check_finite_scalar(v, f"pose[{i}]") for i, v in enumerate(items))
    return x, y, h
