"""Enumeration of eq. 5 over all ``2^n`` configurations of a ray: the test oracle for
Proposition 1 and the slow side of the paper's timing comparison (docs: The model and its math, model.md)."""

from __future__ import annotations

import numpy as np
from numba import njit

from ism._checks import check_probability_array, check_vector

__all__ = ["MAX_CELLS", "ray_gain_bruteforce", "ray_posterior_bruteforce"]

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


def ray_gain_bruteforce(prior: np.ndarray, entry_m: np.ndarray, exit_m: np.ndarray, sensor) -> float:
    """Expected information gain of one ray by brute force: the test oracle of :mod:`ism.gain`.

    Independent of the closed forms there: the outcome probabilities are the sensor's density
    integrated numerically (``scipy.integrate.quad`` of :meth:`ism.BeamModel.pdf`) over the pieces
    of ``[z_min, z_max)`` that the cell boundaries cut out, plus the max reading; the posteriors
    are sums over all ``2^n`` configurations (eq. 5), and the gain is
    ``sum_o P(o) sum_k [H(p_k) - H(P(r_k | o))]`` over the cells entered at or after ``z_min``.
    """
    from scipy.integrate import quad

    p = check_probability_array(check_vector(prior, "prior"), "prior")
    if p.size > MAX_CELLS:
        raise ValueError(f"prior must have at most {MAX_CELLS} cells for enumeration, got {p.size}")
    d = check_vector(entry_m, "entry_m", p.size)
    e = check_vector(exit_m, "exit_m", p.size)
    z_min, z_max = sensor.z_min_m, sensor.z_max_m
    cuts = {z_min, z_max, *(float(v) for v in np.concatenate([d, e]) if z_min < v < z_max)}
    edges = sorted(cuts)
    hits = [*d.tolist(), np.inf]  # first hit in cell k at its entry, or nothing in range

    def mass(lo: float, hi: float, hit: float) -> float:
        f = lambda z: float(sensor.pdf(z, hit))
        inner = [hit] if lo < hit < hi else None
        return quad(f, lo, hi, points=inner, limit=200, epsabs=1e-15, epsrel=1e-13)[0]

    likelihoods = [np.array([mass(lo, hi, h) for h in hits]) for lo, hi in zip(edges[:-1], edges[1:])]
    likelihoods.append(np.array([float(sensor.pdf(np.inf, h)) for h in hits]))
    observable = d >= z_min

    def entropy(q: np.ndarray) -> np.ndarray:
        q = np.clip(q, 0.0, 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            h = -(q * np.log2(q) + (1.0 - q) * np.log2(1.0 - q))
        return np.nan_to_num(h, nan=0.0)

    h_prior = entropy(p)[observable].sum()
    gain = 0.0
    post = np.empty(p.size)
    for lik in likelihoods:
        z = enumerate_posterior(p, lik, post)
        if z > 0.0:
            gain += z * (h_prior - entropy(post)[observable].sum())
    return float(gain)
