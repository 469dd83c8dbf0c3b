"""Sampling kernels: PCG64 on a plain state array, the normal CDF and its inverse, and the beam
model's sampler (README, The model) as a numba kernel, bit-identical to NumPy and SciPy.

The simulation samples readings inside batched numba kernels, so a random stream must be an array
(one per env), not a Python object. These kernels reproduce, bit for bit, what the NumPy sampler
``BeamModel.sample`` drew from a ``numpy.random.Generator`` before it became a kernel:

- :func:`next_double` is ``Generator.random()`` for a PCG64 bit generator (NumPy's default and
  gymnasium's ``np_random``), advancing a state array that :func:`pcg64_state` reads from and
  :func:`set_pcg64_state` writes back to a Generator.
- :func:`ndtr` and :func:`ndtri` are ``scipy.special.ndtr`` and ``ndtri`` (SciPy's Cephes code,
  ``xsf/cephes/ndtr.h`` and ``ndtri.h``), with the same operations in the same order; their
  ``exp``, ``log`` and ``sqrt`` are the C library's, as in SciPy.
- :func:`log1p_numpy` and :func:`expm1_numpy` are ``numpy.log1p`` and ``numpy.expm1`` on float64
  arrays. On x86-64 Linux with AVX-512, NumPy runs these two with Intel's SVML
  (``__svml_log1p8_ha``, ``__svml_expm18_ha``), whose results differ from the C library's by
  one ulp in a few percent of inputs; the kernels then run a port of those routines, made from
  NumPy 2.4's binary and checked against NumPy by the tests. Elsewhere NumPy calls the C library
  and so do the kernels. Which one NumPy uses is read once, at import (:data:`NUMPY_SVML_LOG1P`,
  :data:`NUMPY_SVML_EXPM1`), and numba compiles that choice in. Numba's cache is keyed by the CPU,
  so a cached kernel follows the machine; after changing ``NPY_DISABLE_CPU_FEATURES``, delete
  numba's cache files (``ism/__pycache__/sampling.*.nbi`` and ``.nbc``).

State layout: ``np.ndarray`` of dtype uint64 and shape ``(4,)``:
``[state >> 64, state & (2**64 - 1), inc >> 64, inc & (2**64 - 1)]`` (128-bit state, then the
128-bit increment, each as high then low word).

Imports numpy, numba and math only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

__all__ = [
    "NUMPY_SVML_EXPM1",
    "NUMPY_SVML_LOG1P",
    "expm1_numpy",
    "log1p_numpy",
    "ndtr",
    "ndtri",
    "next_double",
    "pcg64_state",
    "sample_from_uniforms_into",
    "sample_into",
    "set_pcg64_state",
    "sigma_at",
]


# ----------------------------------------------------------------------------- bit-level helpers
@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` with one rounding (LLVM ``llvm.fma.f64``): SVML's fused multiply-adds."""
    if not all(isinstance(t, types.Float) for t in (a, b, c)):
        return None
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(args[0], args[1], args[2])

    return sig, codegen


@intrinsic
def _bits(typingctx, x):
    """The IEEE-754 bit pattern of a float64, as uint64."""
    if not isinstance(x, types.Float):
        return None
    sig = types.uint64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], context.get_value_type(types.uint64))

    return sig, codegen


@intrinsic
def _from_bits(typingctx, u):
    """The float64 whose IEEE-754 bit pattern is the uint64 ``u``."""
    if not isinstance(u, types.Integer):
        return None
    sig = types.float64(types.uint64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], context.get_value_type(types.float64))

    return sig, codegen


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
# Cephes' coefficients as in SciPy's xsf/cephes/ndtr.h (erfc: P/Q for x < 8, R/S beyond; erf: T/U).
_ERFC_P = np.array(
    [
        2.46196981473530512524e-10,
        5.64189564831068821977e-1,
        7.46321056442269912687e0,
        4.86371970985681366614e1,
        1.96520832956077098242e2,
        5.26445194995477358631e2,
        9.34528527171957607540e2,
        1.02755188689515710272e3,
        5.57535335369399327526e2,
    ]
)
_ERFC_Q = np.array(  # leading coefficient 1 omitted (p1evl)
    [
        1.32281951154744992508e1,
        8.67072140885989742329e1,
        3.54937778887819891062e2,
        9.75708501743205489753e2,
        1.82390916687909736289e3,
        2.24633760818710981792e3,
        1.65666309194161350182e3,
        5.57535340817727675546e2,
    ]
)
_ERFC_R = np.array(
    [
        5.64189583547755073984e-1,
        1.27536670759978104416e0,
        5.01905042251180477414e0,
        6.16021097993053585195e0,
        7.40974269950448939160e0,
        2.97886665372100240670e0,
    ]
)
_ERFC_S = np.array(  # leading 1 omitted
    [
        2.26052863220117276590e0,
        9.39603524938001434673e0,
        1.20489539808096656605e1,
        1.70814450747565897222e1,
        9.60896809063285878198e0,
        3.36907645100081516050e0,
    ]
)
_ERF_T = np.array(
    [
        9.60497373987051638749e0,
        9.00260197203842689217e1,
        2.23200534594684319226e3,
        7.00332514112805075473e3,
        5.55923013010394962768e4,
    ]
)
_ERF_U = np.array(  # leading 1 omitted
    [
        3.35617141647503099647e1,
        5.21357949780152679795e2,
        4.59432382970980127987e3,
        2.26290000613890934246e4,
        4.92673942608635921086e4,
    ]
)
# Cephes' ndtri.c: P0/Q0 for |y - 1/2| <= 3/8, P1/Q1 for sqrt(-2 log y) in [2, 8), P2/Q2 beyond.
_NDTRI_P0 = np.array(
    [
        -5.99633501014107895267e1,
        9.80010754185999661536e1,
        -5.66762857469070293439e1,
        1.39312609387279679503e1,
        -1.23916583867381258016e0,
    ]
)
_NDTRI_Q0 = np.array(  # leading 1 omitted
    [
        1.95448858338141759834e0,
        4.67627912898881538453e0,
        8.63602421390890590575e1,
        -2.25462687854119370527e2,
        2.00260212380060660359e2,
        -8.20372256168333339912e1,
        1.59056225126211695515e1,
        -1.18331621121330003142e0,
    ]
)
_NDTRI_P1 = np.array(
    [
        4.05544892305962419923e0,
        3.15251094599893866154e1,
        5.71628192246421288162e1,
        4.40805073893200834700e1,
        1.46849561928858024014e1,
        2.18663306850790267539e0,
        -1.40256079171354495875e-1,
        -3.50424626827848203418e-2,
        -8.57456785154685413611e-4,
    ]
)
_NDTRI_Q1 = np.array(  # leading 1 omitted
    [
        1.57799883256466749731e1,
        4.53907635128879210584e1,
        4.13172038254672030440e1,
        1.50425385692907503408e1,
        2.50464946208309415979e0,
        -1.42182922854787788574e-1,
        -3.80806407691578277194e-2,
        -9.33259480895457427372e-4,
    ]
)
_NDTRI_P2 = np.array(
    [
        3.23774891776946035970e0,
        6.91522889068984211695e0,
        3.93881025292474443415e0,
        1.33303460815807542389e0,
        2.01485389549179081538e-1,
        1.23716634817820021358e-2,
        3.01581553508235416007e-4,
        2.65806974686737550832e-6,
        6.23974539184983293730e-9,
    ]
)
_NDTRI_Q2 = np.array(  # leading 1 omitted
    [
        6.02427039364742014255e0,
        3.67983563856160859403e0,
        1.37702099489081330271e0,
        2.16236993594496635890e-1,
        1.34204006088543189037e-2,
        3.28014464682127739104e-4,
        2.89247864745380683936e-6,
        6.79019408009981274425e-9,
    ]
)
_MAXLOG = 7.09782712893383996732e2  # log(DBL_MAX), Cephes' MAXLOG
_SQRT1_2 = 0.70710678118654752440  # M_SQRT1_2
_SQRT2PI = 2.50662827463100050242  # Cephes' s2pi
_EXP_M2 = 0.13533528323661269189  # exp(-2), where ndtri switches to the tail


@njit(cache=True, inline="always")
def _polevl(x: float, coef: np.ndarray) -> float:
    """Horner's rule, highest degree first (Cephes ``polevl``)."""
    ans = coef[0]
    for i in range(1, coef.size):
        ans = ans * x + coef[i]
    return ans


@njit(cache=True, inline="always")
def _p1evl(x: float, coef: np.ndarray) -> float:
    """Horner's rule with an implicit leading coefficient 1 (Cephes ``p1evl``)."""
    ans = x + coef[0]
    for i in range(1, coef.size):
        ans = ans * x + coef[i]
    return ans


@njit(cache=True, inline="always")
def _erf_small(x: float) -> float:
    """Cephes ``erf`` for ``|x| <= 1``: ``x T(x^2) / U(x^2)``."""
    z = x * x
    return x * _polevl(z, _ERF_T) / _p1evl(z, _ERF_U)


@njit(cache=True, inline="always")
def _erfc_large(a: float) -> float:
    """Cephes ``erfc`` for ``|a| >= 1`` (not NaN), underflowing to 0 (or 2) as Cephes does."""
    x = -a if a < 0.0 else a
    z = -a * a
    if z < -_MAXLOG:
        return 2.0 if a < 0.0 else 0.0
    z = math.exp(z)
    if x < 8.0:
        p = _polevl(x, _ERFC_P)
        q = _p1evl(x, _ERFC_Q)
    else:
        p = _polevl(x, _ERFC_R)
        q = _p1evl(x, _ERFC_S)
    y = (z * p) / q
    if a < 0.0:
        y = 2.0 - y
    if y == 0.0:
        return 2.0 if a < 0.0 else 0.0
    return y


@njit(cache=True, inline="always")
def _erf(x: float) -> float:
    """Cephes ``erf`` (``erf(x) = -erf(-x)`` for negative ``x``; ``1 - erfc`` beyond 1)."""
    if math.isnan(x):
        return math.nan
    if x < 0.0:
        ax = -x
        return -(1.0 - _erfc_large(ax)) if ax > 1.0 else -_erf_small(ax)
    if x > 1.0:
        return 1.0 - _erfc_large(x)
    return _erf_small(x)


@njit(cache=True, error_model="numpy")
def ndtr(x: float) -> float:
    """The standard normal CDF, bit-identical to ``scipy.special.ndtr`` (Cephes ``ndtr``).

    :param x: any float; NaN gives NaN.
    :return: ``Phi(x)`` in ``[0, 1]``.
    """
    if math.isnan(x):
        return math.nan
    t = x * _SQRT1_2
    z = abs(t)
    if z < 1.0:
        return 0.5 + 0.5 * _erf(t)
    y = 0.5 * _erfc_large(z)
    if t > 0.0:
        y = 1.0 - y
    return y


@njit(cache=True, error_model="numpy")
def ndtri(p: float) -> float:
    """The inverse of :func:`ndtr`, bit-identical to ``scipy.special.ndtri`` (Cephes ``ndtri``).

    :param p: a probability; 0 gives ``-inf``, 1 gives ``inf``, outside ``[0, 1]`` or NaN gives NaN
        (SciPy also returns NaN there, with a domain warning that a kernel cannot raise).
    :return: ``x`` with ``ndtr(x) = p``.
    """
    if p == 0.0:
        return -math.inf
    if p == 1.0:
        return math.inf
    if p < 0.0 or p > 1.0:
        return math.nan
    negate = True
    y = p
    if y > 1.0 - _EXP_M2:
        y = 1.0 - y
        negate = False
    if y > _EXP_M2:
        y = y - 0.5
        y2 = y * y
        return (y + y * (y2 * _polevl(y2, _NDTRI_P0) / _p1evl(y2, _NDTRI_Q0))) * _SQRT2PI
    x = math.sqrt(-2.0 * math.log(y))
    x0 = x - math.log(x) / x
    z = 1.0 / x
    if x < 8.0:  # y > exp(-32)
        x1 = z * _polevl(z, _NDTRI_P1) / _p1evl(z, _NDTRI_Q1)
    else:
        x1 = z * _polevl(z, _NDTRI_P2) / _p1evl(z, _NDTRI_Q2)
    x = x0 - x1
    return -x if negate else x


# ------------------------------------------------------------------- numpy.log1p / numpy.expm1
def _numpy_dispatches_to_svml(name: str) -> bool:
    """True when NumPy runs ``name`` on float64 with its AVX-512 (SVML) loop on this machine."""
    try:
        from numpy.lib.introspect import opt_func_info
    except ImportError:  # NumPy < 2.0: the same SVML loops exist, but we cannot tell; assume libm
        return False
    info = opt_func_info(func_name=f"^{name}$", signature="float64").get(name, {})
    current = info.get("dd", {}).get("current", "")
    return current in ("X86_V4", "AVX512_SKX")


#: NumPy's float64 ``log1p`` runs Intel's SVML here (x86-64 with AVX-512); else the C library's.
NUMPY_SVML_LOG1P: bool = _numpy_dispatches_to_svml("log1p")
#: NumPy's float64 ``expm1`` runs Intel's SVML here; else the C library's.
NUMPY_SVML_EXPM1: bool = _numpy_dispatches_to_svml("expm1")

_SIGN = np.uint64(0x8000000000000000)
_LOW4 = np.uint64(15)
_S36 = np.uint64(36)
_S52 = np.uint64(52)
_EXP_MASK = np.uint64(0x7FF)
_MANT_MASK = np.uint64(0x000FFFFFFFFFFFFF)
_TOP16 = np.uint64(0xFFFF)
_ONE_BITS = np.uint64(0x3FF0000000000000)
_NOT_BIT62 = np.uint64(0xBFFFFFFFFFFFFFFF)


@njit(cache=True, inline="always")
def _with_sign_of(value: float, x: float) -> float:
    """``value`` with the sign bit of ``x`` ORed in (SVML's last step: log1p(-0) = -0)."""
    return _from_bits(_bits(value) | (_bits(x) & _SIGN))


# SVML log1p, AVX-512 high-accuracy variant (__svml_log1p8_ha, which NumPy calls for float64):
# with 1 + x = 2^e m, m in [1, 2), and rcp = VRCP14(m) rounded to j/32 (j = 16..32),
# log(1 + x) = e ln2 - log(rcp) + log(1 + r), r = rcp m - 1 (+ the low part of 1 + x, scaled).
# -log(j/32) is a table in two parts, less ln2 where j < 24 (there e is raised by one instead).
_LOG1P_T_HI = np.array(
    [
        0.0,
        float.fromhex("-0x1.f0a30c0120000p-5"),
        float.fromhex("-0x1.e27076e2b0000p-4"),
        float.fromhex("-0x1.5ff3070a78000p-3"),
        float.fromhex("-0x1.c8ff7c79a8000p-3"),
        float.fromhex("-0x1.1675cababc000p-2"),
        float.fromhex("-0x1.4618bc21c4000p-2"),
        float.fromhex("-0x1.739d7f6bbc000p-2"),
        float.fromhex("0x1.269621134c000p-2"),
        float.fromhex("0x1.f991c6cb38000p-3"),
        float.fromhex("0x1.a93ed3c8b0000p-3"),
        float.fromhex("0x1.5bf406b540000p-3"),
        float.fromhex("0x1.1178e82280000p-3"),
        float.fromhex("0x1.9335e5d590000p-4"),
        float.fromhex("0x1.08598b59e0000p-4"),
        float.fromhex("0x1.0415d89e80000p-5"),
    ]
)
_LOG1P_T_LO = np.array(
    [
        0.0,
        float.fromhex("0x1.3ab33d066d1d2p-42"),
        float.fromhex("0x1.a342c2af0003cp-45"),
        float.fromhex("-0x1.3d3c873e20a07p-43"),
        float.fromhex("-0x1.a21ac25d81ef3p-43"),
        float.fromhex("0x1.9f1fc63382a8fp-42"),
        float.fromhex("-0x1.ec27d0b7b37b3p-42"),
        float.fromhex("-0x1.0069ce24c53fbp-42"),
        float.fromhex("0x1.b92783beb7677p-42"),
        float.fromhex("0x1.9bcbecca0cdf3p-42"),
        float.fromhex("-0x1.30e486a0ac42dp-42"),
        float.fromhex("0x1.ed8fdc149767ep-42"),
        float.fromhex("-0x1.b8421cc74be04p-43"),
        float.fromhex("0x1.2622b8757a8fbp-42"),
        float.fromhex("0x1.d034451fecdfbp-43"),
        float.fromhex("-0x1.77771fd187145p-42"),
    ]
)
# VRCP14 reads the top 16 mantissa bits of m; rounded to 1/32 it steps from j = 32 down to 16 at
# these values of those bits (measured with the instruction itself over all 2**16 of them; the
# tests check the whole log1p against NumPy's).
_RCP_STEPS = np.array(
    [1039, 3223, 5556, 8048, 10726, 13603, 16707, 20063, 23705, 27669, 32007, 36764, 42010, 47824, 54300, 61568],
    dtype=np.uint64,
)
_L_LN2_HI = float.fromhex("0x1.62e42fefa0000p-1")
_L_LN2_LO = float.fromhex("0x1.cf79abc9e0000p-40")
# log(1 + r) - r = r^2 (c2 + c3 r + ... + c9 r^7), SVML's coefficients.
_L_C2 = float.fromhex("-0x1.fffffffffffc6p-2")
_L_C3 = float.fromhex("0x1.5555555555466p-2")
_L_C4 = float.fromhex("-0x1.00000000c05bdp-2")
_L_C5 = float.fromhex("0x1.9999999cc9f5cp-3")
_L_C6 = float.fromhex("-0x1.55553fb28db06p-3")
_L_C7 = float.fromhex("0x1.249229cee81efp-3")
_L_C8 = float.fromhex("-0x1.007357e93af62p-3")
_L_C9 = float.fromhex("0x1.c81cd309d7c70p-4")


@njit(cache=True, inline="always")
def _log1p_svml(x: float) -> float:
    """Port of ``__svml_log1p8_ha``'s main path, for ``-1 < x < inf`` (else the C library's)."""
    if not (x > -1.0 and x < math.inf):
        return math.log1p(x)  # SVML's rare path; the IEEE results (NaN, -inf, inf) agree
    s = 1.0 + x
    big = 1.0 if 1.0 > x else x
    small = 1.0 if 1.0 < x else x
    low = small - (s - big)  # 1 + x = s + low exactly
    sb = _bits(s)  # s >= 2**-53 is normal: exponent and mantissa straight from the bits
    biased = np.int64((sb >> _S52) & _EXP_MASK)
    mant_bits = (sb & _MANT_MASK) | _ONE_BITS
    mant = _from_bits(mant_bits)
    top16 = (mant_bits >> _S36) & _TOP16
    j = 32
    for k in range(_RCP_STEPS.size):
        if top16 >= _RCP_STEPS[k]:
            j -= 1
    rcp = j / 32.0
    expon = float(biased - 1023) + (1.0 if j < 24 else 0.0)
    low_scaled = rcp * math.ldexp(low, 1023 - biased)
    r_hi = _fma(rcp, mant, -1.0)
    r = r_hi + low_scaled
    r_lo = low_scaled - (r - r_hi)
    t_lo = _LOG1P_T_LO[j & 15] + r_lo
    head = _fma(_L_LN2_HI, expon, _LOG1P_T_HI[j & 15])
    total = head + r
    tail = r - (total - head)  # head + r = total + tail exactly
    r2 = r * r
    r4 = r2 * r2
    upper = _fma(r2, _fma(_L_C9, r, _L_C8), _fma(_L_C7, r, _L_C6))
    lower = _fma(r2, _fma(_L_C5, r, _L_C4), _fma(_L_C3, r, _L_C2))
    poly = _fma(r2, _fma(r4, upper, lower), tail)
    low_sum = poly + _fma(_L_LN2_LO, expon, t_lo)
    return _with_sign_of(total + low_sum, x)


# SVML expm1, AVX-512 high-accuracy variant (__svml_expm18_ha): x = (k + i/16) ln2 + r;
# exp(x) - 1 = (T 2^k - 1) + T 2^k (t + r + r^2 P(r)) with T + t = 2^(i/16) in two parts, the sum
# formed in double-double.
_EXPM1_HI = np.array(
    [
        1.0,
        float.fromhex("0x1.0b5586cf9890fp+0"),
        float.fromhex("0x1.172b83c7d517bp+0"),
        float.fromhex("0x1.2387a6e756238p+0"),
        float.fromhex("0x1.306fe0a31b715p+0"),
        float.fromhex("0x1.3dea64c123422p+0"),
        float.fromhex("0x1.4bfdad5362a27p+0"),
        float.fromhex("0x1.5ab07dd485429p+0"),
        float.fromhex("0x1.6a09e667f3bcdp+0"),
        float.fromhex("0x1.7a11473eb0187p+0"),
        float.fromhex("0x1.8ace5422aa0dbp+0"),
        float.fromhex("0x1.9c49182a3f090p+0"),
        float.fromhex("0x1.ae89f995ad3adp+0"),
        float.fromhex("0x1.c199bdd85529cp+0"),
        float.fromhex("0x1.d5818dcfba487p+0"),
        float.fromhex("0x1.ea4afa2a490dap+0"),
    ]
)
_EXPM1_LO = np.array(
    [
        0.0,
        float.fromhex("0x1.79aa65d837b6dp-54"),
        float.fromhex("-0x1.01b15eaa59348p-55"),
        float.fromhex("0x1.68efde3a8a894p-54"),
        float.fromhex("0x1.34d754db0abb6p-55"),
        float.fromhex("0x1.59f48a72a4c6dp-55"),
        float.fromhex("0x1.690cebb7aafb0p-56"),
        float.fromhex("0x1.063e1e21c5409p-54"),
        float.fromhex("-0x1.3b3efbf5e2228p-54"),
        float.fromhex("-0x1.b32dcb94da51dp-56"),
        float.fromhex("0x1.db72fc1f0eab4p-55"),
        float.fromhex("0x1.1affc2b91ce27p-56"),
        float.fromhex("0x1.c1a7792cb3387p-55"),
        float.fromhex("0x1.36eae30af0cb3p-56"),
        float.fromhex("0x1.4a385a63d07a7p-56"),
        float.fromhex("-0x1.ff7128fd391f0p-55"),
    ]
)
_LOG2E = float.fromhex("0x1.71547652b82fep+0")
# 1.5 * 2**48 + 1023: adding it rounds x log2(e) to 1/16 and leaves i in the low 4 bits.
_SHIFTER = float.fromhex("0x1.8000000003ff0p+48")
_E_LN2_HI = float.fromhex("0x1.62e42fefa39efp-1")
_E_LN2_LO = float.fromhex("0x1.abc9e3b39803fp-56")
_EXPM1_RARE = float.fromhex("0x1.61da04cbafe44p+9")  # 707.70...: SVML's overflow-range path from here
_E_C2 = 0.5
_E_C3 = float.fromhex("0x1.55555555555f9p-3")
_E_C4 = float.fromhex("0x1.555555555560ap-5")
_E_C5 = float.fromhex("0x1.1111110a65711p-7")
_E_C6 = float.fromhex("0x1.6c16c16304601p-10")
_E_C7 = float.fromhex("0x1.a01f8f4b129c3p-13")
_E_C8 = float.fromhex("0x1.a01f8f4be0bb2p-16")


@njit(cache=True, inline="always")
def _expm1_svml(x: float) -> float:
    """Port of ``__svml_expm18_ha``'s main path, for ``x < 707.7`` (else the C library's)."""
    if not x < _EXPM1_RARE:
        return math.expm1(x)  # SVML's rare path (overflow range, NaN)
    shifted = _fma(x, _LOG2E, _SHIFTER)
    k16 = shifted - _SHIFTER  # x log2(e) rounded to 1/16
    i = _bits(shifted) & _LOW4
    r_hi = _fma(-k16, _E_LN2_HI, x)
    r = _fma(-k16, _E_LN2_LO, r_hi)
    r_err = _fma(-_E_LN2_LO, k16, r_hi - r)  # r + r_err = r_hi - k16 ln2_lo
    # SVML clears bit 62 so that |r| < 2 even for huge or infinite x.
    r = _from_bits(_bits(r) & _NOT_BIT62)
    r_err = _from_bits(_bits(r_err) & _NOT_BIT62)
    scale = k16 if k16 > -128.0 else -128.0
    t = math.ldexp(_EXPM1_HI[i], int(math.floor(scale)))
    t_lo = _EXPM1_LO[i]
    # t - 1 in two parts (Fast2Sum, the larger magnitude first).
    big, small = (-1.0, t) if t < 1.0 else (t, -1.0)
    t_m1 = t + -1.0
    t_m1_lo = (big - t_m1) + small
    r2 = r * r
    poly = _fma(r2, _fma(_E_C8, r, _E_C7), _fma(_E_C6, r, _E_C5))
    poly = _fma(r2, poly, _fma(_E_C4, r, _E_C3))
    poly = _fma(r, poly, _E_C2)
    poly = _fma(r2, poly, _fma(r, t_lo, r_err + t_lo))
    head = _fma(r, t, t_m1)
    head_err = _fma(r, t, -(head - t_m1))  # r t + t_m1 = head + head_err
    rest = _fma(poly, t, t_m1_lo) + head_err
    return _with_sign_of(head + rest, x)


@njit(cache=True, inline="always")
def log1p_numpy(x: float) -> float:
    """``numpy.log1p`` on a float64 array element, bit for bit, on this machine.

    :param x: the argument; the SVML port covers ``-1 < x < inf``, other values go to the C
        library, whose results there (NaN, -inf, inf) are NumPy's too.
    """
    if NUMPY_SVML_LOG1P:
        return _log1p_svml(x)
    return math.log1p(x)


@njit(cache=True, inline="always")
def expm1_numpy(x: float) -> float:
    """``numpy.expm1`` on a float64 array element, bit for bit, on this machine.

    :param x: the argument; the SVML port covers ``x < 707.7``, larger values and NaN go to the
        C library (SVML's rare path there was not ported; the sampler only passes ``x <= 0``).
    """
    if NUMPY_SVML_EXPM1:
        return _expm1_svml(x)
    return math.expm1(x)


# -------------------------------------------------------------------------------- the sampler
@njit(cache=True, inline="always")
def sigma_at(d: float, sigma_a: float, sigma_linear: float, sigma_b: float) -> float:
    """The hit noise ``sigma(d) = sigma_a + sigma_linear d + sigma_b d^2`` at a finite ``d >= 0``.

    Summed as ``(sigma_a + sigma_b d d) + sigma_linear d``: with ``sigma_linear = 0`` the last term
    adds an exact 0.0, so the value is, bit for bit, the quadratic model's ``sigma_a + sigma_b d d``.
    """
    return sigma_a + sigma_b * d * d + sigma_linear * d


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
    ``u_pick``, the value by ``u``. Every operation is the NumPy sampler's, in its order."""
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
                lo = ndtr((z_min - di) / s)
                hi = ndtr((z_max - di) / s)
                z = di + s * ndtri(lo + ui * (hi - lo))
            elif v < hit_or_short and di > z_min:  # the short-reading exponential on [z_min, d)
                z = z_min - log1p_numpy(ui * expm1_numpy(-lambda_short * (di - z_min))) / lambda_short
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
