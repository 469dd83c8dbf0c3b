"""The paper's 1-D example, timed: brute-force enumeration (eq. 5), Proposition 1 and the
approximate model on the same ray and reading.

The paper (Sec. V) times MATLAB code on 11 cells, 10 of them visible, and one reading: brute
force 2.3314 s, Proposition 1 0.0027 s (874.77 times faster), the approximate model 0.0011 s;
the theoretical ratio is ``n 2^n / (n + 1)``, 931 for ``n = 10``. Here all three are numba
kernels called in a compiled loop, so the ratios compare the algorithms, not the cost of calling
from Python.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit

from ism.approx import approx_ray
from ism.exact import ray_posterior, ray_posterior_odds
from ism.oracles.bruteforce import enumerate_posterior, ray_posterior_bruteforce
from ism.sensor import BeamModel, SensorParams, lidar, likelihood_into

__all__ = ["PAPER_1D", "best_time", "speedup_table", "theory_ratio", "time_1d"]

#: The paper's figures for its 1-D example (MATLAB, a Mac desktop).
PAPER_1D: dict[str, Any] = {"cells": 10, "brute_s": 2.3314, "prop1_s": 0.0027, "approx_s": 0.0011, "ratio": 874.77}


def best_time(fn: Callable[[], object], min_seconds: float, repeats: int) -> float:
    """Seconds per call: the best of ``repeats`` rounds, each at least ``min_seconds / repeats`` long."""
    fn()  # compile and warm caches
    calls = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        elapsed = time.perf_counter() - t0
        if elapsed >= min_seconds / repeats or calls > 1 << 20:
            break
        calls *= 2
    best = elapsed / calls
    for _ in range(repeats - 1):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


@njit(cache=True)
def _repeat_bruteforce(prior: np.ndarray, lik: np.ndarray, out: np.ndarray, reps: int) -> float:
    acc = 0.0
    for _ in range(reps):
        enumerate_posterior(prior, lik, out)
        acc += out[0]
    return acc


@njit(cache=True)
def _repeat_prop1(
    prior: np.ndarray, lik: np.ndarray, w: np.ndarray, bf: np.ndarray, odds: np.ndarray, reps: int
) -> float:
    acc = 0.0
    n = prior.size
    for _ in range(reps):
        ray_posterior_odds(prior, lik, n, w, bf, odds, 1e-300, 1e300, False)
        acc += odds[0]
    return acc


@njit(cache=True)
def _repeat_prop1_with_likelihood(
    prior: np.ndarray,
    entry: np.ndarray,
    z: float,
    params: SensorParams,
    lik: np.ndarray,
    w: np.ndarray,
    bf: np.ndarray,
    odds: np.ndarray,
    reps: int,
) -> float:
    acc = 0.0
    n = prior.size
    for _ in range(reps):
        likelihood_into(entry, n, z, params, lik)
        ray_posterior_odds(prior, lik, n, w, bf, odds, 1e-300, 1e300, False)
        acc += odds[0]
    return acc


@njit(cache=True)
def _repeat_approx(centres: np.ndarray, z: float, k: float, s: float, out: np.ndarray, reps: int) -> float:
    acc = 0.0
    for _ in range(reps):
        approx_ray(centres, z, True, k, s, out)
        acc += out[0]
    return acc


def ray_input(n: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, BeamModel]:
    """A ray of ``n`` visible 10 cm cells with random priors and one reading inside it.

    :return: ``(prior, entry_m, likelihood, z_m, sensor)``.
    """
    rng = np.random.default_rng(seed)
    prior = rng.uniform(0.05, 0.95, n)
    entry = np.arange(n) * 0.1
    z = 0.1 * (0.43 * n)
    sensor = lidar(n_rays=1, max_range_m=0.1 * n + 0.1, z_min_m=0.0, sigma_a_m=0.05)
    return prior, entry, sensor.likelihood(entry, z), z, sensor


def time_1d(n: int = PAPER_1D["cells"], min_seconds: float = 0.15, repeats: int = 5, approx: bool = True) -> dict:
    """Time brute force, Proposition 1 and (optionally) the approximate model on one ray of ``n`` cells.

    Brute force and ``prop1_s`` take the likelihood vector as given (the paper's operation count
    compares the two on the same vector); the approximate model computes its own cell values, so
    it is compared with ``prop1_with_likelihood_s``, Proposition 1 plus the forward model.

    :return: seconds per call of each (``brute_s``, ``prop1_s``, and with ``approx``
        ``prop1_with_likelihood_s`` and ``approx_s``), ``ratio`` (brute over Proposition 1), the
        paper's ``theory`` ratio ``n 2^n / (n + 1)``, and ``max_abs_diff``, the largest difference
        between the two posteriors.
    """
    prior, entry, lik, z, sensor = ray_input(n)
    out, w, bf, odds = np.empty(n), np.empty(n + 1), np.empty(n + 1), np.empty(n)
    reps_brute = max(1, 2_000_000 // (n * 2**n))
    reps_prop1 = 200_000
    t_brute = best_time(lambda: _repeat_bruteforce(prior, lik, out, reps_brute), min_seconds, repeats) / reps_brute
    t_prop1 = best_time(lambda: _repeat_prop1(prior, lik, w, bf, odds, reps_prop1), min_seconds, repeats) / reps_prop1
    brute, _ = ray_posterior_bruteforce(prior, lik)
    diff = float(np.max(np.abs(ray_posterior(prior, lik, 1e-300, 1 - 1e-16) - brute)))
    result = dict(
        cells=n, brute_s=t_brute, prop1_s=t_prop1, ratio=t_brute / t_prop1, theory=theory_ratio(n), max_abs_diff=diff
    )
    if approx:
        scratch = np.empty(n + 1)
        t_full = best_time(
            lambda: _repeat_prop1_with_likelihood(
                prior, entry, z, sensor.kernel_params(), scratch, w, bf, odds, reps_prop1
            ),
            min_seconds,
            repeats,
        )
        result["prop1_with_likelihood_s"] = t_full / reps_prop1
        centres = entry + 0.05
        # The paper's k = s = 0.6, read in cells of 10 cm (ism.approx_update's default unit).
        t_approx = best_time(lambda: _repeat_approx(centres, z, 0.06, 0.06, out, reps_prop1), min_seconds, repeats)
        result["approx_s"] = t_approx / reps_prop1
    return result


def speedup_table(sizes: range = range(4, 17), min_seconds: float = 0.1, repeats: int = 3) -> list[dict]:
    """:func:`time_1d` for every ray length in ``sizes`` (brute force and Proposition 1 only)."""
    return [time_1d(n, min_seconds, repeats, approx=False) for n in sizes]


def theory_ratio(n: int) -> float:
    """The paper's operation-count ratio of brute force over Proposition 1, ``n 2^n / (n + 1)``."""
    return n * math.pow(2.0, n) / (n + 1)
