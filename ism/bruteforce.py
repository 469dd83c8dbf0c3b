"""Enumeration of eq. 5 over all ``2^n`` configurations of a ray: the test oracle for
Proposition 1 and the slow side of the paper's timing comparison (README, The model)."""

from __future__ import annotations

import numpy as np
from numba import njit

from ism._checks import check_probability_array, check_vector

__all__ = ["MAX_CELLS", "ray_posterior_bruteforce"]

#: Largest ray the enumeration accepts (2^16 configurations).
MAX_CELLS = 16


@njit(cache=True)
def enumerate_posterior(prior: np.ndarray, likelihood: np.ndarray, out: np.ndarray) -> float:
    """``out[k] = P(r_k = 1 | z)`` by summing over every configuration; returns the evidence ``Z``."""
    n = prior.size
    z_total = 0.0
    for k in range(n):
        out[k] = 0.0
    for config in range(1 << n):
        prob = 1.0
        first = n  # index of the first occupied cell; n means none within range
        for k in range(n):
            if (config >> k) & 1:
                prob *= prior[k]
                if first == n:
                    first = k
            else:
                prob *= 1.0 - prior[k]
        joint = prob * likelihood[first]
        z_total += joint
        for k in range(n):
            if (config >> k) & 1:
                out[k] += joint
    if z_total > 0.0:
        for k in range(n):
            out[k] /= z_total
    return z_total


def ray_posterior_bruteforce(prior: np.ndarray, likelihood: np.ndarray) -> tuple[np.ndarray, float]:
    """Posterior occupancy of one ray by enumeration (eq. 5), unclamped, and the evidence ``Z``.

    :param prior: shape ``(n,)`` with ``n <= 16``, probabilities.
    :param likelihood: shape ``(n + 1,)``, ``f_1 .. f_{n+1}`` as in :func:`ism.exact.ray_posterior`.
    :return: ``(posterior, Z)``; where ``Z == 0`` the posterior is the prior.
    """
    p = check_probability_array(check_vector(prior, "prior"), "prior")
    if p.size > MAX_CELLS:
        raise ValueError(f"prior must have at most {MAX_CELLS} cells for enumeration, got {p.size}")
    f = check_vector(likelihood, "likelihood", p.size + 1)
    if np.any(f < 0.0):
        raise ValueError("likelihood must be >= 0")
    out = np.empty(p.size, dtype=np.float64)
    z_total = enumerate_posterior(p, f, out)
    if not z_total > 0.0:
        return p.copy(), 0.0
    return out, float(z_total)
