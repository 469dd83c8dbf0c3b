"""Forward sensor models: the beam model (docs: The model and its math, model.md) and its presets.

For a return ``z`` in ``[z_min, z_max)`` and a first hit at distance ``d`` (the entry distance
of the first occupied cell of the ray):

    f(z | d)    = (1 - w_max) * [w_hit Nt(z; d, sigma(d)) + w_short Short(z; d) + w_rand U(z)]
    f(z | none) = (1 - q_max) * U(z)

with ``w_rand = 1 - w_hit - w_short``, ``Nt`` the Gaussian truncated to ``[z_min, z_max]``,
``U`` uniform on ``[z_min, z_max)``, ``Short`` the exponential of Thrun et al. (2005, sec. 6.3)
on ``[z_min, d)`` (its weight joins ``w_rand`` when ``d = z_min`` leaves it no room) and
``sigma(d) = sigma_a_m + sigma_linear * d + sigma_b_per_m * d**2`` (a floor, a term that grows with
range as a heading error makes it, and the quadratic term of depth cameras). A max reading (no
return) has mass ``w_max`` given a hit and ``q_max`` given nothing in range. Returns and the max
mass integrate to 1 for every ``d``.

Readings: ``z >= z_max``, ``+inf``, ``NaN`` and the sensor's ``no_return`` code are max
readings. A first hit closer than ``z_min`` (inside the blind zone) gives no return, as depth
cameras and lidars report nothing closer than their minimum range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from ism._checks import as_real_array, check_finite_scalar, check_fraction, check_positive_int, check_vector
from ism.sampling import pcg64_state, sample_from_uniforms_into, sample_into, set_pcg64_state, sigma_at

__all__ = ["BeamModel", "SensorParams", "lidar", "kinect", "xtion", "hokuyo"]

_SQRT2 = math.sqrt(2.0)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
# exp(-40) < 2**-57: a Gaussian term this far below the uniform floor is under 1/16 ulp of it.
_BELOW_ROUNDING = 40.0
# Below this the Gaussian's peak density leaves double range (and no range sensor is this exact).
_SIGMA_FLOOR_M = 1e-9
# Above this the noise is meaningless and its square overflows.
_SIGMA_CEILING_M = 1e100
# Past 8.5 sigma from both bounds the truncated Gaussian's normaliser 1 - Phi(-8.5) is 1.0 in double.
_UNIT_NORM = 8.5


class SensorParams(NamedTuple):
    """The scalars of a :class:`BeamModel` as the numba kernels take them
    (:meth:`BeamModel.kernel_params`); the kernels read them by name.

    ``cut_x2`` is the square of the distance, in sigmas, beyond which the Gaussian term is below
    rounding against the uniform floor (``inf``: never skipped).
    """

    z_min_m: float
    z_max_m: float
    w_hit: float
    sigma_a_m: float
    sigma_b_per_m: float
    sigma_linear: float
    w_max: float
    q_max: float
    w_short: float
    lambda_short_per_m: float
    cut_x2: float


@njit(cache=True, inline="always")
def _w_rand(w_hit: float, w_short: float) -> float:
    """``1 - w_hit - w_short``, never below 0 (0.9 + 0.1 leaves -2.8e-17 in double)."""
    return max(1.0 - w_hit - w_short, 0.0)


@njit(cache=True, inline="always")
def _obstacle_terms(z: float, d: float, params: SensorParams, uniform: float, reach: float) -> float:
    """``w_hit Nt(z; d) + w_short Short(z; d)`` for a return ``z`` and a hit at ``d`` in ``[z_min, z_max)``.

    Where ``d = z_min`` leaves the short term no room, its weight goes to the uniform term.
    ``params.cut_x2`` skips the Gaussian where it is below rounding against the uniform floor;
    ``reach`` (:func:`gaussian_reach`, or inf) skips it sooner, without a division, where the cut
    certainly would.
    """
    z_min = params.z_min_m
    z_max = params.z_max_m
    w_short = params.w_short
    w_hit = params.w_hit
    value = 0.0
    if w_short > 0.0:
        if d > z_min:
            if z < d:
                lam = params.lambda_short_per_m
                value = w_short * lam * math.exp(-lam * (z - z_min)) / (-math.expm1(-lam * (d - z_min)))
        else:
            value = w_short * uniform
    if w_hit > 0.0:
        s = sigma_at(d, params.sigma_a_m, params.sigma_linear, params.sigma_b_per_m)
        x = (z - d) / s if abs(z - d) < reach * s else math.inf
        if x * x < params.cut_x2:
            norm = 1.0
            if z_max - d < _UNIT_NORM * s or d - z_min < _UNIT_NORM * s:
                norm = 0.5 * (math.erf((z_max - d) / (s * _SQRT2)) - math.erf((z_min - d) / (s * _SQRT2)))
            value += w_hit * math.exp(-0.5 * x * x) * _INV_SQRT_2PI / (s * norm)
    return value


@njit(cache=True, inline="always")
def reading_density(z: float, d: float, params: SensorParams) -> float:
    """Density of return ``z`` (mass of a max reading if ``z >= z_max``) given first hit ``d``.

    ``d = inf`` (or ``d >= z_max``) means nothing in range; ``d < z_min`` lies in the blind zone.
    """
    z_min = params.z_min_m
    z_max = params.z_max_m
    nothing = not (d < z_max)
    if z >= z_max:
        if nothing:
            return params.q_max
        if d < z_min:
            return 1.0
        return params.w_max
    if z < z_min:
        return 0.0
    uniform = 1.0 / (z_max - z_min)
    if nothing:
        return (1.0 - params.q_max) * uniform
    if d < z_min:
        return 0.0
    floor = (1.0 - params.w_max) * (_w_rand(params.w_hit, params.w_short) * uniform)
    return floor + (1.0 - params.w_max) * _obstacle_terms(z, d, params, uniform, math.inf)


@njit(cache=True, inline="always")
def gaussian_reach(params: SensorParams) -> float:
    """Distance from the reading, in sigmas, from which on the cut certainly skips the Gaussian term.

    ``|z - d| >= reach * sigma(d)`` implies ``((z - d) / sigma(d))^2 >= cut_x2`` in floating point:
    ``reach = sqrt(cut_x2) (1 + 1e-6)``, a margin far above the few roundings of either test
    (inf where nothing is cut). Testing it first spares the division for the cells far from the
    reading and changes no result.
    """
    return math.sqrt(params.cut_x2) * (1.0 + 1e-6)


@njit(cache=True, inline="always")
def return_terms(params: SensorParams) -> tuple:
    """What the likelihood of a return shares across the cells of its ray:
    ``(uniform density, uniform floor (1 - w_max) w_rand U, gaussian_reach)``."""
    uniform = 1.0 / (params.z_max_m - params.z_min_m)
    floor = (1.0 - params.w_max) * (_w_rand(params.w_hit, params.w_short) * uniform)
    return uniform, floor, gaussian_reach(params)


@njit(cache=True, inline="always")
def return_likelihood(z: float, d: float, params: SensorParams, terms: tuple) -> float:
    """:func:`reading_density` of a return ``z`` in ``[z_min, z_max)``, bit for bit, with the terms
    of :func:`return_terms` computed once per reading."""
    if d < params.z_min_m or not d < params.z_max_m:
        return reading_density(z, d, params)
    uniform, floor, reach = terms
    return floor + (1.0 - params.w_max) * _obstacle_terms(z, d, params, uniform, reach)


@njit(cache=True, inline="always")
def _phi_between(a: float, b: float) -> float:
    """``Phi(b) - Phi(a)`` for ``a <= b``, from the tail that keeps it accurate."""
    if a >= 0.0:
        return 0.5 * (math.erfc(a / _SQRT2) - math.erfc(b / _SQRT2))
    if b <= 0.0:
        return 0.5 * (math.erfc(-b / _SQRT2) - math.erfc(-a / _SQRT2))
    return 0.5 * (math.erf(b / _SQRT2) - math.erf(a / _SQRT2))


@njit(cache=True)
def return_mass(lo: float, hi: float, d: float, params: SensorParams) -> float:
    """Probability of a return in ``[lo, hi)`` given the first hit at ``d``: :func:`reading_density`
    integrated in closed form (``d = inf``: nothing in range). The Gaussian term is left out where
    the whole interval lies beyond the cut on one side, as the density leaves it out there."""
    z_min = params.z_min_m
    z_max = params.z_max_m
    w_hit = params.w_hit
    w_short = params.w_short
    lo = max(lo, z_min)
    hi = min(hi, z_max)
    if not hi > lo:
        return 0.0
    span = z_max - z_min
    if not d < z_max:
        return (1.0 - params.q_max) * (hi - lo) / span
    if d < z_min:
        return 0.0
    mass = _w_rand(w_hit, w_short) * (hi - lo) / span
    if w_short > 0.0:
        if d > z_min:
            b = min(hi, d)
            if b > lo:
                lam = params.lambda_short_per_m
                mass += (
                    w_short
                    * math.exp(-lam * (lo - z_min))
                    * -math.expm1(-lam * (b - lo))
                    / -math.expm1(-lam * (d - z_min))
                )
        else:
            mass += w_short * (hi - lo) / span
    if w_hit > 0.0:
        s = sigma_at(d, params.sigma_a_m, params.sigma_linear, params.sigma_b_per_m)
        xa, xb = (lo - d) / s, (hi - d) / s
        cut_x2 = params.cut_x2
        if not (xa * xa >= cut_x2 and xb * xb >= cut_x2 and xa * xb > 0.0):
            norm = _phi_between((z_min - d) / s, (z_max - d) / s)
            mass += w_hit * _phi_between(xa, xb) / norm
    return (1.0 - params.w_max) * mass


@njit(cache=True, inline="always")
def max_reading_mass(d: float, z_min: float, z_max: float, w_max: float, q_max: float) -> float:
    """Probability of a max reading given the first hit at ``d`` (``inf``: nothing in range)."""
    if not d < z_max:
        return q_max
    return 1.0 if d < z_min else w_max


@njit(cache=True)
def likelihood_into(entry_m: np.ndarray, n: int, z: float, params: SensorParams, out: np.ndarray) -> None:
    """``out[k] = f_{k+1}(z)`` for the ``n`` ray cells with entry distances ``entry_m[:n]``, and
    ``out[n] = f_{n+1}(z)`` (nothing within range); equal to :func:`reading_density` cell by cell,
    with the terms that depend only on ``z`` computed once."""
    if not z < params.z_max_m or z < params.z_min_m:
        for k in range(n):
            out[k] = reading_density(z, entry_m[k], params)
    else:
        terms = return_terms(params)
        for k in range(n):
            out[k] = return_likelihood(z, entry_m[k], params, terms)
    out[n] = reading_density(z, math.inf, params)


@njit(cache=True)
def _density_many(z: np.ndarray, d: np.ndarray, params: SensorParams, out: np.ndarray) -> None:
    for i in range(z.size):
        out[i] = reading_density(z[i], d[i], params)


@njit(cache=True)
def _normalize_readings(z: np.ndarray, z_max: float, no_return: float, out: np.ndarray) -> int:
    """Max readings (``>= z_max``, NaN, the code) to inf into ``out``; index of a negative one or -1."""
    for i in range(z.size):
        v = z[i]
        if not v < z_max or v == no_return:
            out[i] = math.inf
        elif v < 0.0:
            return i
        else:
            out[i] = v
    return -1


_FLOAT_FIELDS = (
    "z_min_m",
    "z_max_m",
    "w_hit",
    "sigma_a_m",
    "sigma_b_per_m",
    "sigma_linear",
    "w_max",
    "q_max",
    "w_short",
    "lambda_short_per_m",
    "fov_rad",
)


@dataclass(frozen=True)
class BeamModel:
    """A range sensor: the beam model (docs: The model and its math, model.md) plus its ray layout.

    :param z_min_m: minimum range; cells entered closer than this are not observable.
    :param z_max_m: maximum range; rays end here and readings at or beyond it are max readings.
    :param w_hit: weight of the Gaussian hit term among the returns given an obstacle.
    :param sigma_a_m: constant part of the hit noise
        ``sigma(d) = sigma_a_m + sigma_linear d + sigma_b_per_m d^2``, > 0 (the floor), metres.
    :param sigma_b_per_m: quadratic part of the hit noise, >= 0 (depth cameras), 1/m.
    :param sigma_linear: linear part of the hit noise, >= 0, metres of noise per metre of range
        (dimensionless; a heading error of ``e`` rad moves a return at ``d`` by about ``e d``).
    :param w_max: probability of a max reading (no return) given an obstacle in range.
    :param q_max: probability of a max reading given nothing in range (close to 1).
    :param w_short: weight of the short-reading exponential term (0 disables it).
    :param lambda_short_per_m: rate of the short-reading term, 1/m.
    :param no_return: the code a device writes for "no return" (e.g. 0.0), or None.
    :param n_rays: rays per scan.
    :param fov_rad: field of view, in ``(0, 2 pi]``; rays are spread evenly over it.
    :param name: a label for tables and plots.
    """

    z_min_m: float = 0.1
    z_max_m: float = 10.0
    w_hit: float = 0.9
    sigma_a_m: float = 0.03
    sigma_b_per_m: float = 0.0
    w_max: float = 0.01
    q_max: float = 0.99
    w_short: float = 0.0
    lambda_short_per_m: float = 1.0
    no_return: float | None = None
    n_rays: int = 360
    fov_rad: float = 2.0 * math.pi
    name: str = "beam"
    sigma_linear: float = 0.0
    _cut_x2: float = field(init=False, repr=False, compare=False, default=math.inf)

    def __post_init__(self) -> None:
        z_min = check_finite_scalar(self.z_min_m, "z_min_m", nonnegative=True)
        z_max = check_finite_scalar(self.z_max_m, "z_max_m", positive=True)
        if not z_max > z_min:
            raise ValueError(f"z_max_m must be > z_min_m, got z_min_m={z_min}, z_max_m={z_max}")
        w_hit = check_fraction(self.w_hit, "w_hit")
        w_short = check_fraction(self.w_short, "w_short")
        if w_hit + w_short > 1.0:
            raise ValueError(f"w_hit + w_short must be <= 1, got {w_hit} + {w_short}")
        if check_finite_scalar(self.sigma_a_m, "sigma_a_m") < _SIGMA_FLOOR_M:
            raise ValueError(f"sigma_a_m must be >= {_SIGMA_FLOOR_M} m (a nanometre), got {self.sigma_a_m}")
        sigma_b = check_finite_scalar(self.sigma_b_per_m, "sigma_b_per_m", nonnegative=True)
        if not sigma_b * z_max * z_max < _SIGMA_CEILING_M:
            raise ValueError(
                f"sigma_b_per_m * z_max_m**2 must be < {_SIGMA_CEILING_M:.0e} m, got {sigma_b * z_max * z_max}"
            )
        sigma_lin = check_finite_scalar(self.sigma_linear, "sigma_linear", nonnegative=True)
        if not sigma_lin * z_max < _SIGMA_CEILING_M:
            raise ValueError(f"sigma_linear * z_max_m must be < {_SIGMA_CEILING_M:.0e} m, got {sigma_lin * z_max}")
        check_fraction(self.w_max, "w_max")
        check_fraction(self.q_max, "q_max")
        check_finite_scalar(self.lambda_short_per_m, "lambda_short_per_m", positive=True)
        if self.no_return is not None:
            check_finite_scalar(self.no_return, "no_return")
        object.__setattr__(self, "n_rays", check_positive_int(self.n_rays, "n_rays"))
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a string, got {type(self.name).__name__}")
        for field_name in _FLOAT_FIELDS:  # numpy scalars are stored as plain floats
            object.__setattr__(self, field_name, float(getattr(self, field_name)))
        if self.no_return is not None:
            object.__setattr__(self, "no_return", float(self.no_return))
        fov = check_finite_scalar(self.fov_rad, "fov_rad")
        if not 0.0 < fov <= 2.0 * math.pi + 1e-12:
            raise ValueError(f"fov_rad must lie in (0, 2*pi], got {fov}")
        floor = _w_rand(w_hit, w_short) / (z_max - z_min)
        if w_hit > 0.0 and floor > 0.0:
            # The truncated Gaussian's normaliser is >= 1/2 for a mean inside [z_min, z_max].
            s_min = float(self.sigma_m(z_min))  # sigma grows with d: its least value is at z_min
            peak = 2.0 * w_hit * _INV_SQRT_2PI / s_min
            object.__setattr__(self, "_cut_x2", 2.0 * (max(math.log(peak / floor), 0.0) + _BELOW_ROUNDING))

    # --------------------------------------------------------------- layout
    def angles(self) -> np.ndarray:
        """Ray angles relative to the heading, evenly spread over the field of view (radians)."""
        if self.fov_rad >= 2.0 * math.pi - 1e-12:
            return -math.pi + np.arange(self.n_rays) * (2.0 * math.pi / self.n_rays)
        if self.n_rays == 1:
            return np.zeros(1)
        return np.linspace(-0.5 * self.fov_rad, 0.5 * self.fov_rad, self.n_rays)

    def noiseless(self) -> BeamModel:
        """This sensor with its noise taken out: every reading is the true first hit (to within the
        nanometre of the least ``sigma_a_m``), a max reading where nothing is in range or the hit is
        in the blind zone, and never a short, random or dropped reading. The rays, range and
        ``no_return`` code are this sensor's. For simulating readings only (the rollout teacher's
        noise-free rollouts, :mod:`agents.rl.views_teacher`); as a mapping model it would trust every
        reading completely."""
        return replace(
            self,
            w_hit=1.0,
            sigma_a_m=_SIGMA_FLOOR_M,
            sigma_b_per_m=0.0,
            sigma_linear=0.0,
            w_max=0.0,
            q_max=1.0,
            w_short=0.0,
            name=f"{self.name}, noise-free",
        )

    def sigma_m(self, d_m: np.ndarray | float) -> np.ndarray:
        """Hit noise ``sigma(d) = sigma_a_m + sigma_linear * d + sigma_b_per_m * d**2`` in metres
        (summed as :func:`sigma_at` sums it)."""
        d = np.asarray(d_m, dtype=np.float64)
        return self.sigma_a_m + self.sigma_b_per_m * d * d + self.sigma_linear * d

    def kernel_params(self) -> SensorParams:
        """The scalars the numba kernels take, by name (:class:`SensorParams`)."""
        return SensorParams(
            self.z_min_m,
            self.z_max_m,
            self.w_hit,
            self.sigma_a_m,
            self.sigma_b_per_m,
            self.sigma_linear,
            self.w_max,
            self.q_max,
            self.w_short,
            self.lambda_short_per_m,
            self._cut_x2,
        )

    # ------------------------------------------------------------- readings
    def is_max_reading(self, ranges_m: np.ndarray) -> np.ndarray:
        """True where a reading is a max reading (``>= z_max``, inf, NaN or the no-return code)."""
        z = np.asarray(ranges_m)
        return np.isinf(self.normalize_readings(z.ravel(), name="ranges_m")).reshape(z.shape)

    def normalize_readings(self, ranges_m: ArrayLike, n: int | None = None, name: str = "ranges_m") -> np.ndarray:
        """Readings as a new float64 array with every max reading mapped to ``+inf``.

        Rejects negative readings (unless one is the ``no_return`` code) and -inf. float32
        readings are compared with ``z_max`` in float32, so that a device's own max value counts.
        """
        z = check_vector(ranges_m, name, n, allow_nan=True)
        z_max = float(np.float32(self.z_max_m)) if np.asarray(ranges_m).dtype == np.float32 else float(self.z_max_m)
        out = np.empty_like(z)
        code = math.nan if self.no_return is None else float(self.no_return)
        bad = _normalize_readings(z, min(z_max, float(self.z_max_m)), code, out)
        if bad >= 0:
            raise ValueError(f"{name} must be >= 0 (or NaN/inf for no return), found {z[bad]} at index {bad}")
        return out

    def likelihood(self, entry_m: np.ndarray, z_m: float) -> np.ndarray:
        """The likelihood vector ``f_1(z) .. f_{n+1}(z)`` for one reading (Sec. II of the paper).

        :param entry_m: entry distances of the ray's ``n`` cells, increasing, in ``[0, z_max)``;
            cells entered before ``z_min`` are in the blind zone (an obstacle there gives no return).
        :param z_m: the reading; a max reading as defined in :meth:`is_max_reading`.
        :return: shape ``(n+1,)``; the last entry is for "nothing in range".
        """
        d = check_vector(entry_m, "entry_m")
        if d.size and (d[0] < 0.0 or d[-1] >= self.z_max_m or np.any(np.diff(d) < 0.0)):
            raise ValueError(f"entry_m must be increasing within [0, z_max_m) = [0, {self.z_max_m})")
        z = float(self.normalize_readings(np.asarray([z_m]), name="z_m")[0])  # keeps float32 as float32
        out = np.empty(d.size + 1, dtype=np.float64)
        likelihood_into(d, d.size, z, self.kernel_params(), out)
        return out

    def pdf(self, z_m: np.ndarray | float, first_hit_m: np.ndarray | float) -> np.ndarray:
        """Density of each return, or mass of each max reading, given the true first-hit distance.

        ``first_hit_m`` is ``inf`` or NaN where nothing is in range. Arrays broadcast.
        """
        z, d = np.broadcast_arrays(as_real_array(z_m, "z_m"), as_real_array(first_hit_m, "first_hit_m"))
        z = z.ravel().astype(np.float32) if np.asarray(z_m).dtype == np.float32 else z.ravel()
        z = self.normalize_readings(z, name="z_m")
        d = np.where(np.isnan(d.ravel()), np.inf, d.ravel())
        if np.any(d < 0.0):
            raise ValueError("first_hit_m must be >= 0, inf or NaN")
        out = np.empty(z.size, dtype=np.float64)
        _density_many(z, np.ascontiguousarray(d), self.kernel_params(), out)
        return out.reshape(np.broadcast(np.asarray(z_m), np.asarray(first_hit_m)).shape)

    def return_probability(self, lo_m: float, hi_m: float, first_hit_m: float) -> float:
        """Probability of a return in ``[lo_m, hi_m)`` given the true first hit (``inf``: nothing in
        range): the density integrated in closed form. With the max-reading mass it sums to 1 over
        any partition of ``[z_min_m, z_max_m)``."""
        lo = check_finite_scalar(lo_m, "lo_m")
        hi = check_finite_scalar(hi_m, "hi_m")
        d = float(first_hit_m)
        if math.isnan(d) or d < 0.0:
            raise ValueError(f"first_hit_m must be >= 0 or inf, got {first_hit_m}")
        return float(return_mass(lo, hi, d, self.kernel_params()))

    def sample_params(self) -> tuple[float, ...]:
        """The fields :func:`ism.sampling.sample_into` takes after the first hits, in its order."""
        return (
            float(self.z_min_m),
            float(self.z_max_m),
            float(self.w_hit),
            float(self.sigma_a_m),
            float(self.sigma_b_per_m),
            float(self.sigma_linear),
            float(self.w_max),
            float(self.q_max),
            float(self.w_short),
            float(self.lambda_short_per_m),
        )

    def sample(self, first_hit_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Draw one reading per ray given its true first-hit distance (inverse-transform sampling).

        :param first_hit_m: true first-hit distances; ``inf`` or NaN where nothing is in range.
        :param rng: the numpy Generator to draw from (two uniforms per ray).
        :return: readings in metres; a max reading is reported as ``z_max_m``.
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        d = np.asarray(first_hit_m, dtype=np.float64).ravel()
        if np.any(d < 0.0) or np.any(np.isneginf(d)):
            raise ValueError("first_hit_m must be >= 0, inf or NaN")
        params = self.sample_params()
        z = np.empty(d.size, dtype=np.float64)
        if isinstance(rng.bit_generator, np.random.PCG64):
            # The kernel draws from the Generator's own stream and hands the advanced state back.
            state = pcg64_state(rng)
            sample_into(d, *params, state, np.empty(d.size), np.empty(d.size), z)
            set_pcg64_state(rng, state)
        else:  # other bit generators: the same 2n draws, made by numpy
            u_pick = rng.random(d.size)
            u = rng.random(d.size)
            sample_from_uniforms_into(d, *params, u_pick, u, z)
        return z.reshape(np.shape(first_hit_m))


def lidar(n_rays: int = 360, fov_rad: float = 2.0 * math.pi, max_range_m: float = 10.0, **overrides) -> BeamModel:
    """A 2-D laser scanner after the Hokuyo UTM-30LX data sheet (0.1-30 m, +-30 mm up to 10 m).

    ``sigma`` is a constant 3 cm; ``w_hit = 0.9`` as in the first author's configurations
    (evankaufman/ogm_ae, config/sensors.yaml); a max reading given an obstacle has probability
    0.01 (dark or grazing surfaces), given nothing in range 0.99. ``overrides`` go to
    :class:`BeamModel`.
    """
    defaults = dict(
        z_min_m=0.1,
        z_max_m=max_range_m,
        w_hit=0.9,
        sigma_a_m=0.03,
        sigma_b_per_m=0.0,
        w_max=0.01,
        q_max=0.99,
        n_rays=n_rays,
        fov_rad=fov_rad,
        name="lidar",
    )
    return BeamModel(**{**defaults, **overrides})


def kinect(n_rays: int = 64, max_range_m: float = 4.5, **overrides) -> BeamModel:
    """A Kinect-class depth camera, one row of its depth image as a planar scan.

    57 deg horizontal field of view and 0.5-4.5 m (Microsoft Kinect v1); the depth noise grows
    with the square of the range after Khoshelham & Elberink (2012, Sensors 12:1437), who report
    about 4 cm at 5 m: ``sigma(d) = 1 mm + 1.4e-3 d^2``. The device writes 0 for "no depth"
    (``no_return=0.0``). ``overrides`` go to :class:`BeamModel`.
    """
    defaults = dict(
        z_min_m=0.5,
        z_max_m=max_range_m,
        w_hit=0.9,
        sigma_a_m=1e-3,
        sigma_b_per_m=1.4e-3,
        w_max=0.01,
        q_max=0.99,
        no_return=0.0,
        n_rays=n_rays,
        fov_rad=math.radians(57.0),
        name="kinect",
    )
    return BeamModel(**{**defaults, **overrides})


def xtion(n_rays: int = 64, max_range_m: float = 4.0, **overrides) -> BeamModel:
    """The first author's Asus Xtion settings (evankaufman/ogm_ae, config/sensors.yaml).

    0.5-4.0 m, sigma 0.05 m, hit 0.9 / random 0.1, max reading 1e-6 given an obstacle and
    0.999999 given nothing in range; 58 deg field of view (Xtion PRO data sheet).
    """
    defaults = dict(
        z_min_m=0.5,
        z_max_m=max_range_m,
        w_hit=0.9,
        sigma_a_m=0.05,
        sigma_b_per_m=0.0,
        w_max=1e-6,
        q_max=0.999999,
        no_return=0.0,
        n_rays=n_rays,
        fov_rad=math.radians(58.0),
        name="xtion",
    )
    return BeamModel(**{**defaults, **overrides})


def hokuyo(n_rays: int = 270, max_range_m: float = 4.0, **overrides) -> BeamModel:
    """The first author's Hokuyo settings (evankaufman/ogm_ae, config/sensors.yaml).

    0.5-4.0 m, sigma 0.1 m, hit 0.9 / random 0.1, max reading 1e-6 given an obstacle and
    0.999999 given nothing in range; 270 deg field of view (URG/UTM series).
    """
    defaults = dict(
        z_min_m=0.5,
        z_max_m=max_range_m,
        w_hit=0.9,
        sigma_a_m=0.1,
        sigma_b_per_m=0.0,
        w_max=1e-6,
        q_max=0.999999,
        n_rays=n_rays,
        fov_rad=math.radians(270.0),
        name="hokuyo",
    )
    return BeamModel(**{**defaults, **overrides})
