"""Sampling kernels: PCG64 on a plain state array, the normal CDF and its inverse, and the beam
model's sampler (:doc:`the model </model>`) as a numba kernel.

The simulation samples readings inside batched numba kernels, so a random stream must be an array
(one per env), not a Python object:

- :func:`next_double` is ``Generator.random()`` for a PCG64 bit generator (NumPy's default and
  gymnasium's ``np_random``), bit for bit, advancing a state array that :func:`pcg64_state` reads
  from and :func:`set_pcg64_state` writes back to a Generator. A seeded env therefore draws the
  same uniforms as ``np_random.random()`` would.
- :func:`ndtr` and :func:`ndtri` are the standard normal CDF and its inverse, accurate to a few
  ulps (the tests hold them to SciPy's): ``ndtr`` from the C library's ``erfc``, ``ndtri`` from a
  rational first guess refined by one Halley step on that ``erfc``.
- :func:`sample_into` turns two uniforms per ray into one reading by inverse transform, so a
  reading has exactly the beam model's distribution (up to rounding); the tests compare its
  histograms with the density :func:`ism.sensor.reading_density`.

State layout: ``np.ndarray`` of dtype uint64 and shape ``(4,)``:
``[state >> 64, state & (2**64 - 1), inc >> 64, inc & (2**64 - 1)]`` (128-bit state, then the
128-bit increment, each as high then low word).

Imports numpy, numba and math only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "ndtr",
    "ndtri",
    "next_double",
    "pcg64_state",
    "sample_from_uniforms_into",
    "sample_into",
    "set_pcg64_state",
    "sigma_at",
]


# ------------------------------------------------------------------------------------- PCG64
# Every constant is a uint64: numba turns uint64-int64 arithmetic into float64.
_MASK32 = np.uint64(0xFFFFFFFF)
_S11 = np.uint64(11)
_S32 = np.uint64(32)
_S58 = np.uint64(58)
_S63 = np.uint64(63)
_S64 = np.uint64(64)
_ONE_U = np.uint64(1)
# NumPy's PCG_DEFAULT_MULTIPLIER_128, 0x2360ED051FC65DA44385DF649FCCF645, as two words.
_MULT_HI = np.uint64(0x2360ED051FC65DA4)
_MULT_LO = np.uint64(0x4385DF649FCCF645)
_TWO_M53 = 1.0 / 9007199254740992.0
_WORD = (1 << 64) - 1


@njit(cache=True, inline="always")
def _mulhi64(a: np.uint64, b: np.uint64) -> np.uint64:
    """High 64 bits of the 128-bit product of two uint64 (schoolbook on 32-bit halves)."""
    a_lo = a & _MASK32
    a_hi = a >> _S32
    b_lo = b & _MASK32
    b_hi = b >> _S32
    lo_lo = a_lo * b_lo
    hi_lo = a_hi * b_lo
    lo_hi = a_lo * b_hi
    hi_hi = a_hi * b_hi
    cross = (lo_lo >> _S32) + (hi_lo & _MASK32) + lo_hi  # < 2**64: no carry is lost
    return hi_hi + (hi_lo >> _S32) + (cross >> _S32)


@njit(cache=True, inline="always")
def next_double(state: np.ndarray) -> float:
    """One draw of ``Generator.random()`` for PCG64: advances ``state`` in place.

    NumPy's step (``pcg_setseq_128_xsl_rr_64``): ``s = s * 0x2360ED051FC65DA44385DF649FCCF645 +
    inc (mod 2**128)``, output the XSL-RR of the new ``s`` (``rotr64(hi ^ lo, hi >> 58)``), and
    the double ``(x >> 11) * 2**-53``.

    :param state: uint64 array ``[state_hi, state_lo, inc_hi, inc_lo]`` (see the module docstring).
    :return: a float in ``[0, 1)``.
    """
    # The casts keep the arithmetic in uint64 if a caller hands an int64 array (same bits).
    s_hi = np.uint64(state[0])
    s_lo = np.uint64(state[1])
    lo = s_lo * _MULT_LO
    hi = _mulhi64(s_lo, _MULT_LO) + s_hi * _MULT_LO + s_lo * _MULT_HI
    new_lo = lo + np.uint64(state[3])
    new_hi = hi + np.uint64(state[2])
    if new_lo < lo:  # carry out of the low word
        new_hi += _ONE_U
    state[0] = new_hi
    state[1] = new_lo
    x = new_hi ^ new_lo
    rot = new_hi >> _S58
    # (64 - rot) & 63 keeps the shift below 64 (a shift by 64 is undefined in LLVM).
    out = (x >> rot) | (x << ((_S64 - rot) & _S63))
    return float(out >> _S11) * _TWO_M53


def _pcg64_bit_generator(generator: object, name: str) -> np.random.PCG64:
    if not isinstance(generator, np.random.Generator):
        raise TypeError(f"{name} must be a numpy.random.Generator, got {type(generator).__name__}")
    bit_generator = generator.bit_generator
    if not isinstance(bit_generator, np.random.PCG64):
        raise TypeError(
            f"{name} must be driven by a PCG64 bit generator (numpy.random.default_rng), "
            f"got {type(bit_generator).__name__}"
        )
    return bit_generator


def pcg64_state(generator: np.random.Generator) -> np.ndarray:
    """The PCG64 state of ``generator`` as a new uint64 array for :func:`next_double`.

    :param generator: a numpy Generator whose bit generator is PCG64 (not PCG64DXSM, not MT19937).
    :return: uint64 array ``[state_hi, state_lo, inc_hi, inc_lo]``.
    """
    bit_generator = _pcg64_bit_generator(generator, "generator")
    words = bit_generator.state["state"]
    s, inc = int(words["state"]), int(words["inc"])
    return np.array([s >> 64, s & _WORD, inc >> 64, inc & _WORD], dtype=np.uint64)


def set_pcg64_state(generator: np.random.Generator, state: np.ndarray) -> None:
    """Write a state array back into ``generator``; its buffered 32-bit draw (``has_uint32``,
    ``uinteger``) is kept as it was, as :func:`next_double` never touches it.

    :param generator: a numpy Generator whose bit generator is PCG64.
    :param state: uint64 array of shape ``(4,)``, as from :func:`pcg64_state`.
    """
    bit_generator = _pcg64_bit_generator(generator, "generator")
    if not isinstance(state, np.ndarray) or state.dtype != np.uint64 or state.shape != (4,):
        shape = getattr(state, "shape", None)
        dtype = getattr(state, "dtype", type(state).__name__)
        raise TypeError(f"state must be a uint64 array of shape (4,), got dtype {dtype} and shape {shape}")
    full = bit_generator.state
    hi, lo, inc_hi, inc_lo = (int(w) for w in state)
    full["state"] = {"state": (hi << 64) | lo, "inc": (inc_hi << 64) | inc_lo}
    bit_generator.state = full


# ------------------------------------------------------------------------------ ndtr and ndtri
_SQRT1_2 = 0.70710678118654752440
_SQRT2PI = 2.50662827463100050242
# The first guess of ndtri (P. J. Acklam's rational approximations, relative error below 1.2e-9):
# a central piece for p in [_P_LOW, 1/2] and a tail piece in sqrt(-2 log p) below it.
_P_LOW = 0.02425
_CENTRAL_NUM = (
    -3.969683028665376e01,
    2.209460984245205e02,
    -2.759285104469687e02,
    1.383577518672690e02,
    -3.066479806614716e01,
    2.506628277459239e00,
)
_CENTRAL_DEN = (
    -5.447609879822406e01,
    1.615858368580409e02,
    -1.556989798598866e02,
    6.680131188771972e01,
    -1.328068155288572e01,
)
_TAIL_NUM = (
    -7.784894002430293e-03,
    -3.223964580411365e-01,
    -2.400758277161838e00,
    -2.549732539343734e00,
    4.374664141464968e00,
    2.938163982698783e00,
)
_TAIL_DEN = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e00, 3.754408661907416e00)


@njit(cache=True, inline="always")
def ndtr(x: float) -> float:
    """The standard normal CDF ``Phi(x)``, from the C library's ``erfc``.

    Relative accuracy holds for ``x <= 0``, to a few ulps (about ``x^2`` ulps far out, the cost of
    rounding ``x / sqrt 2``) down to ``Phi(-38) ~ 3e-316``; above 0 the result is accurate to
    ``2^-52`` absolute, about what a float near 1 can hold (the upper tail is ``ndtr(-x)``).

    :param x: any float; NaN gives NaN.
    """
    return 0.5 * math.erfc(-x * _SQRT1_2)


@njit(cache=True, inline="always")
def _lower_ndtri(q: float) -> float:
    """``ndtri(q)`` for ``0 < q <= 1/2``: the rational guess, then one Halley step on ``ndtr``.

    Halley's step triples the guess's digits (1e-9 -> below 1e-16), so one is enough. Where the
    normal density underflows (``q`` below about 1e-314) the guess is returned as it is.
    """
    if q < _P_LOW:
        t = math.sqrt(-2.0 * math.log(q))
        c = _TAIL_NUM
        e = _TAIL_DEN
        x = (((((c[0] * t + c[1]) * t + c[2]) * t + c[3]) * t + c[4]) * t + c[5]) / (
            (((e[0] * t + e[1]) * t + e[2]) * t + e[3]) * t + 1.0
        )
        residual = ndtr(x) - q
    else:
        r = q - 0.5
        s = r * r
        a = _CENTRAL_NUM
        b = _CENTRAL_DEN
        x = (
            (((((a[0] * s + a[1]) * s + a[2]) * s + a[3]) * s + a[4]) * s + a[5])
            * r
            / (((((b[0] * s + b[1]) * s + b[2]) * s + b[3]) * s + b[4]) * s + 1.0)
        )
        # Near q = 1/2, Phi(x) - q as erf(x / sqrt 2) / 2 - r: the difference of two numbers near
        # 1/2 would keep only the absolute accuracy of 1/2, not the relative accuracy of x. Below
        # q = 1/4, r = q - 1/2 is no longer exact (Sterbenz), and Phi(x) - q is the better form.
        residual = 0.5 * math.erf(x * _SQRT1_2) - r if q >= 0.25 else ndtr(x) - q
    density = math.exp(-0.5 * x * x) / _SQRT2PI
    if density > 0.0:
        u = residual / density
        x = x - u / (1.0 + 0.5 * x * u)
    return x


@njit(cache=True, error_model="numpy")
def ndtri(p: float) -> float:
    """The inverse of :func:`ndtr`: ``x`` with ``Phi(x) = p``.

    Above 1/2 it is ``-ndtri(1 - p)``, where ``1 - p`` is exact (Sterbenz), so both halves are as
    accurate as the lower tail.

    :param p: a probability; 0 gives ``-inf``, 1 gives ``inf``, outside ``[0, 1]`` or NaN gives NaN.
    :return: ``x`` with ``ndtr(x) = p``.
    """
    if p == 0.0:
        return -math.inf
    if p == 1.0:
        return math.inf
    if not (0.0 < p < 1.0):
        return math.nan
    if p > 0.5:
        return -_lower_ndtri(1.0 - p)
    return _lower_ndtri(p)


# -------------------------------------------------------------------------------- the sampler
@njit(cache=True, inline="always")
def sigma_at(d: float, sigma_a: float, sigma_linear: float, sigma_b: float) -> float:
    """The hit noise ``sigma(d) = sigma_a + sigma_linear d + sigma_b d^2`` at a finite ``d >= 0``.

    Summed as ``(sigma_a + sigma_b d d) + sigma_linear d``: with ``sigma_linear = 0`` the last term
    adds an exact 0.0, so the value is, bit for bit, the quadratic model's ``sigma_a + sigma_b d d``.
    """
    return sigma_a + sigma_b * d * d + sigma_linear * d


@njit(cache=True, inline="always")
def _truncated_normal(a: float, b: float, u: float) -> float:
    """The ``u``-quantile of the standard normal truncated to ``[a, b]``, ``a <= 0 < b`` (a hit lies
    in range, so its own distance is inside the window).

    Below the median the lower tail's probability ``Phi(a) + u (Phi(b) - Phi(a))`` is inverted;
    above it the upper tail's ``Phi(-b) + (1 - u) (Phi(b) - Phi(a))``, so that a quantile far out on
    either side keeps its digits (a probability near 1 would hold the upper tail to an ulp of 1,
    about 8 sigma; near 0 a float keeps relative accuracy down to 1e-308).
    """
    lo = ndtr(a)
    hi = ndtr(b)
    mass = hi - lo
    p = lo + u * mass
    if p <= 0.5:
        return ndtri(p)
    return -ndtri(ndtr(-b) + (1.0 - u) * mass)


@njit(cache=True, nogil=True, error_model="numpy")
def _sample_core(
    d: np.ndarray,
    u_pick: np.ndarray,
    u: np.ndarray,
    z_min: float,
    z_max: float,
    w_hit: float,
    sigma_a: float,
    sigma_b: float,
    sigma_linear: float,
    w_max: float,
    q_max: float,
    w_short: float,
    lambda_short: float,
    out: np.ndarray,
) -> None:
    """One reading per first hit from two uniforms each, by inverse transform: the branch by
    ``u_pick``, the value by ``u``: each branch's inverse CDF at ``u`` (the Gaussian's truncated
    to ``[z_min, z_max]``, the short-reading exponential's to ``[z_min, d)``)."""
    top = np.nextafter(z_max, -np.inf)
    span = z_max - z_min
    keep = 1.0 - w_max
    hit_or_short = w_hit + w_short
    for i in range(d.shape[0]):
        di = d[i]
        pick = u_pick[i]
        ui = u[i]
        z = z_max  # a max reading unless a branch below returns
        returned = False
        if not di < z_max:  # nothing in range (inf or NaN): a spurious return or a max reading
            if pick >= q_max:
                z = z_min + ui * span
                returned = True
        elif di >= z_min and pick >= w_max:  # a hit in range that returns; blind zone: no return
            v = (pick - w_max) / keep if w_max < 1.0 else pick
            returned = True
            if v < w_hit:  # the truncated Gaussian, by inverting its CDF
                s = sigma_at(di, sigma_a, sigma_linear, sigma_b)
                z = di + s * _truncated_normal((z_min - di) / s, (z_max - di) / s, ui)
            elif v < hit_or_short and di > z_min:  # the short-reading exponential on [z_min, d)
                z = z_min - math.log1p(ui * math.expm1(-lambda_short * (di - z_min))) / lambda_short
            else:
                z = z_min + ui * span
        if returned:  # np.clip: a NaN passes, a value equal to a bound is kept as it is
            if z < z_min:
                z = z_min
            if z > top:
                z = top
        out[i] = z


@njit(cache=True, nogil=True, error_model="numpy")
def sample_into(
    first_hit_m: np.ndarray,
    z_min: float,
    z_max: float,
    w_hit: float,
    sigma_a: float,
    sigma_b: float,
    sigma_linear: float,
    w_max: float,
    q_max: float,
    w_short: float,
    lambda_short: float,
    state: np.ndarray,
    u_pick: np.ndarray,
    u: np.ndarray,
    out: np.ndarray,
) -> None:
    """One beam-model reading per ray into ``out``, drawing from a PCG64 state array.

    Draws all ``n`` branch uniforms, then all ``n`` value uniforms, as ``rng.random(n)`` twice
    does, so the readings and the final state are those of ``BeamModel.sample`` with a Generator
    in the same state. The parameters are :class:`~ism.sensor.BeamModel`'s fields, unchecked.

    :param first_hit_m: float64, shape ``(n,)``: true first-hit distances, ``>= 0``; ``inf`` or NaN
        where nothing is in range; below ``z_min`` (blind zone) gives a max reading.
    :param z_min: ``z_min_m``.
    :param z_max: ``z_max_m``.
    :param w_hit: ``w_hit``.
    :param sigma_a: ``sigma_a_m``.
    :param sigma_b: ``sigma_b_per_m``.
    :param sigma_linear: ``sigma_linear``.
    :param w_max: ``w_max``.
    :param q_max: ``q_max``.
    :param w_short: ``w_short``.
    :param lambda_short: ``lambda_short_per_m``.
    :param state: uint64 PCG64 state, shape ``(4,)`` (:func:`pcg64_state`); advanced by ``2 n`` draws.
    :param u_pick: float64 scratch, at least ``n`` entries; left holding the branch uniforms.
    :param u: float64 scratch, at least ``n`` entries; left holding the value uniforms.
    :param out: float64, at least ``n`` entries: the readings in metres, ``z_max`` for a max reading.
    """
    n = first_hit_m.shape[0]
    if u_pick.shape[0] < n or u.shape[0] < n or out.shape[0] < n:
        raise ValueError("u_pick, u and out must have at least first_hit_m.shape[0] entries")
    if state.shape[0] != 4:
        raise ValueError("state must have 4 entries (state_hi, state_lo, inc_hi, inc_lo)")
    for i in range(n):
        u_pick[i] = next_double(state)
    for i in range(n):
        u[i] = next_double(state)
    _sample_core(
        first_hit_m,
        u_pick,
        u,
        z_min,
        z_max,
        w_hit,
        sigma_a,
        sigma_b,
        sigma_linear,
        w_max,
        q_max,
        w_short,
        lambda_short,
        out,
    )


@njit(cache=True, nogil=True, error_model="numpy")
def sample_from_uniforms_into(
    first_hit_m: np.ndarray,
    z_min: float,
    z_max: float,
    w_hit: float,
    sigma_a: float,
    sigma_b: float,
    sigma_linear: float,
    w_max: float,
    q_max: float,
    w_short: float,
    lambda_short: float,
    u_pick: np.ndarray,
    u: np.ndarray,
    out: np.ndarray,
) -> None:
    """:func:`sample_into` with the uniforms drawn by the caller (any generator): ``u_pick[i]``
    picks the branch of ray ``i`` and ``u[i]`` its value. Parameters as in :func:`sample_into`.
    """
    n = first_hit_m.shape[0]
    if u_pick.shape[0] < n or u.shape[0] < n or out.shape[0] < n:
        raise ValueError("u_pick, u and out must have at least first_hit_m.shape[0] entries")
    _sample_core(
        first_hit_m,
        u_pick,
        u,
        z_min,
        z_max,
        w_hit,
        sigma_a,
        sigma_b,
        sigma_linear,
        w_max,
        q_max,
        w_short,
        lambda_short,
        out,
    )
