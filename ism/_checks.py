"""Input checks shared by the public functions: each names the parameter and what is allowed."""

from __future__ import annotations

import math
from numbers import Real
from typing import Any

import numpy as np
from numba import njit


def check_finite_scalar(value: object, name: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    """``value`` as a finite float; ``positive`` demands > 0, ``nonnegative`` demands >= 0."""
    kind = type(value)
    # The abstract-class check is slow; plain floats and ints skip it (scans call this per pose).
    if (
        kind is not float
        and kind is not int
        and (isinstance(value, (bool, np.bool_)) or not isinstance(value, (Real, np.number)))
    ):
        raise TypeError(f"{name} must be a real number, got {value!r} of type {type(value).__name__}")
    v = float(value)  # type: ignore[arg-type]  # a Real or a numpy number: checked above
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


def check_positive_int(value: object, name: str) -> int:
    """``value`` as an int >= 1 (bools and floats are refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be a positive integer, got {value!r} of type {type(value).__name__}")
    if value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value}")
    return int(value)


def check_clamps(p_min: object, p_max: object) -> tuple[float, float]:
    """The probability clamps, with ``0 < p_min < p_max < 1``."""
    lo = check_finite_scalar(p_min, "p_min")
    hi = check_finite_scalar(p_max, "p_max")
    if not 0.0 < lo < hi < 1.0:
        raise ValueError(f"p_min and p_max must satisfy 0 < p_min < p_max < 1, got p_min={lo}, p_max={hi}")
    return lo, hi


def as_real_array(value: object, name: str) -> np.ndarray:
    """``value`` as a float64 array; only real numbers (ints, floats) are accepted, not bools,
    strings, complex numbers or None."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"{name} must hold real numbers, got an array of dtype {arr.dtype}")
    return arr.astype(np.float64, copy=False)


def check_probability_array(value: object, name: str) -> np.ndarray:
    """``value`` as a float64 array with every entry in ``[0, 1]`` (no NaN)."""
    arr = as_real_array(value, name)
    if arr.size and not (np.all(arr >= 0.0) and np.all(arr <= 1.0)):
        bad = arr[~((arr >= 0.0) & (arr <= 1.0))].ravel()[0]
        raise ValueError(f"{name} must hold probabilities in [0, 1] (no NaN), found {bad}")
    return arr


@njit(cache=True)
def first_outside(arr: np.ndarray, lo: float, hi: float) -> int:
    """Index of the first entry outside ``[lo, hi]`` (NaN included), or -1."""
    inside = 0
    for i in range(arr.size):  # a branch-free count vectorises; the search runs only on failure
        v = arr[i]
        inside += (v >= lo) & (v <= hi)
    if inside == arr.size:
        return -1
    for i in range(arr.size):
        if not (lo <= arr[i] <= hi):
            return i
    return -1


@njit(cache=True)
def first_bad(arr: np.ndarray, allow_nan: bool) -> int:
    """Index of the first entry that is not finite (NaN and +inf pass if ``allow_nan``), or -1."""
    for i in range(arr.size):
        v = arr[i]
        if allow_nan:
            if v == -np.inf:
                return i
        elif not np.isfinite(v):
            return i
    return -1


def check_vector(value: object, name: str, length: int | None = None, *, allow_nan: bool = False) -> np.ndarray:
    """``value`` as a contiguous 1-D float64 array, of ``length`` if given.

    Every entry must be finite; with ``allow_nan`` NaN and +inf are allowed too (never -inf).
    """
    arr = np.ascontiguousarray(as_real_array(value, name))
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    if length is not None and arr.shape[0] != length:
        raise ValueError(f"{name} must have length {length}, got {arr.shape[0]}")
    bad = first_bad(arr, allow_nan)
    if bad >= 0:
        allowed = "finite, NaN or +inf" if allow_nan else "finite"
        raise ValueError(f"{name} must be {allowed}, found {arr[bad]} at index {bad}")
    return arr


def check_pose(pose: object) -> tuple[float, float, float]:
    """``pose`` as ``(x_m, y_m, heading_rad)``, all finite."""
    try:
        items: tuple[Any, ...] = tuple(pose)  # type: ignore[arg-type]  # checked: TypeError below
    except TypeError:
        raise ValueError(f"pose must be (x_m, y_m, heading_rad), got {pose!r}") from None
    if len(items) != 3:
        raise ValueError(f"pose must be (x_m, y_m, heading_rad), got {len(items)} values")
    return (
        check_finite_scalar(items[0], "pose[0] (x_m)"),
        check_finite_scalar(items[1], "pose[1] (y_m)"),
        check_finite_scalar(items[2], "pose[2] (heading_rad)"),
    )
