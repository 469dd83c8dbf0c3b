"""The sampling kernels against their oracles, bit for bit: PCG64 against numpy's Generator,
ndtr/ndtri against SciPy, log1p/expm1 against NumPy, and the beam-model sampler against the NumPy
sampler it replaced (kept below as the oracle)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from numba import njit
from scipy.special import ndtr as scipy_ndtr
from scipy.special import ndtri as scipy_ndtri

import ism
from ism import sampling


def numpy_sample(sensor: ism.BeamModel, first_hit_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The NumPy body of ``BeamModel.sample`` before it became a kernel (the oracle)."""
    d = np.asarray(first_hit_m, dtype=np.float64).ravel()
    z_min, z_max = sensor.z_min_m, sensor.z_max_m
    u_pick = rng.random(d.size)
    u = rng.random(d.size)
    top = np.nextafter(z_max, -np.inf)
    z = np.full(d.size, float(z_max))
    uniform = z_min + u * (z_max - z_min)

    nothing = ~(d < z_max)
    spurious = nothing & (u_pick >= sensor.q_max)
    z[spurious] = uniform[spurious]

    hit = (d >= z_min) & (d < z_max) & (u_pick >= sensor.w_max)
    v = (u_pick - sensor.w_max) / (1.0 - sensor.w_max) if sensor.w_max < 1.0 else u_pick
    gauss = hit & (v < sensor.w_hit)
    short = hit & ~gauss & (v < sensor.w_hit + sensor.w_short) & (d > z_min)
    rand = hit & ~gauss & ~short
    z[rand] = uniform[rand]
    if np.any(gauss):
        dg = d[gauss]
        s = sensor.sigma_m(dg)
        lo, hi = scipy_ndtr((z_min - dg) / s), scipy_ndtr((z_max - dg) / s)
        z[gauss] = dg + s * scipy_ndtri(lo + u[gauss] * (hi - lo))
    if np.any(short):
        ds = d[short]
        lam = sensor.lambda_short_per_m
        z[short] = z_min - np.log1p(u[short] * np.expm1(-lam * (ds - z_min))) / lam
    returns = spurious | gauss | short | rand
    z[returns] = np.clip(z[returns], z_min, top)
    return z.reshape(np.shape(first_hit_m))


def assert_bits_equal(actual: np.ndarray, expected: np.ndarray, what: str) -> None:
    """Equal bit patterns (so -0.0 differs from 0.0); any NaN equals any NaN."""
    actual, expected = np.asarray(actual, dtype=np.float64), np.asarray(expected, dtype=np.float64)
    assert actual.shape == expected.shape, what
    same = (actual.view(np.uint64) == expected.view(np.uint64)) | (np.isnan(actual) & np.isnan(expected))
    bad = np.flatnonzero(~same)
    assert bad.size == 0, f"{what}: {bad.size} of {same.size} differ, e.g. at {expected.ravel()[bad[:3]]}"


def assert_same_generator_state(a: np.random.Generator, b: np.random.Generator) -> None:
    np.testing.assert_equal(a.bit_generator.state, b.bit_generator.state)


@njit
def _draws(state: np.ndarray, n: int) -> np.ndarray:
    out = np.empty(n)
    for i in range(n):
        out[i] = sampling.next_double(state)
    return out


@njit
def _map(f, x: np.ndarray) -> np.ndarray:
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = f(x[i])
    return out


# --------------------------------------------------------------------------------------- PCG64
@pytest.mark.parametrize("seed", [0, 1, 42, 2**32 + 7, 2**127 + 12345])
def test_next_double_is_generator_random_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    rng.random(3)  # start mid-stream
    state = sampling.pcg64_state(rng)
    assert state.dtype == np.uint64 and state.shape == (4,)
    mine = _draws(state, 10**5)
    assert_bits_equal(mine, rng.random(10**5), "draws")
    np.testing.assert_array_equal(state, sampling.pcg64_state(rng))  # both advanced 10**5 steps


def test_state_round_trip_and_buffered_uint32_kept():
    rng = np.random.default_rng(3)
    rng.integers(0, 10, dtype=np.uint32)  # leaves a buffered 32-bit half in the bit generator
    before = rng.bit_generator.state
    assert before["has_uint32"] == 1
    state = sampling.pcg64_state(rng)
    twin = np.random.default_rng(3)
    twin.bit_generator.state = before
    _draws(state, 17)
    sampling.set_pcg64_state(rng, state)
    twin.random(17)
    assert_same_generator_state(rng, twin)
    assert rng.bit_generator.state["has_uint32"] == 1
    assert rng.bit_generator.state["uinteger"] == before["uinteger"]
    layout = rng.bit_generator.state["state"]
    assert (int(state[0]) << 64) | int(state[1]) == layout["state"]
    assert (int(state[2]) << 64) | int(state[3]) == layout["inc"]


@pytest.mark.parametrize(
    "generator",
    [
        np.random.Generator(np.random.MT19937(0)),
        np.random.Generator(np.random.PCG64DXSM(0)),
        np.random.RandomState(0),
        3,
    ],
    ids=["MT19937", "PCG64DXSM", "RandomState", "int"],
)
def test_state_functions_reject_other_generators(generator):
    with pytest.raises(TypeError, match="generator"):
        sampling.pcg64_state(generator)
    with pytest.raises(TypeError, match="generator"):
        sampling.set_pcg64_state(generator, np.zeros(4, dtype=np.uint64))


def test_set_state_rejects_bad_arrays_and_leaves_the_generator():
    rng = np.random.default_rng(0)
    before = rng.bit_generator.state
    for bad in (np.zeros(4, dtype=np.int64), np.zeros(3, dtype=np.uint64), [0, 0, 0, 1]):
        with pytest.raises(TypeError, match="state"):
            sampling.set_pcg64_state(rng, bad)
    assert rng.bit_generator.state == before


# ------------------------------------------------------------------------------- ndtr / ndtri
def test_ndtr_equals_scipy_bit_for_bit():
    rng = np.random.default_rng(0)
    tiny = np.geomspace(5e-324, 1.0, 100_000)  # subnormals up to 1
    x = np.concatenate(
        [
            rng.normal(0.0, 3.0, 300_000),
            rng.uniform(-40.0, 40.0, 200_000),  # both tails, past the underflow at -38.5
            rng.uniform(-1.5, 1.5, 200_000),  # around the erf/erfc switch at |x| = sqrt(2)
            tiny,
            -tiny,
            np.geomspace(1.0, 1e308, 50_000),
            -np.geomspace(1.0, 1e308, 50_000),
            [0.0, -0.0, np.inf, -np.inf, np.nan, math.sqrt(2.0), -math.sqrt(2.0), 8.0 * math.sqrt(2.0)],
        ]
    )
    assert_bits_equal(_map(sampling.ndtr, x), scipy_ndtr(x), "ndtr")


def test_ndtri_equals_scipy_bit_for_bit():
    rng = np.random.default_rng(1)
    p = np.concatenate(
        [
            rng.random(300_000),
            np.geomspace(5e-324, 0.5, 200_000),  # lower tail down to the smallest subnormal
            1.0 - np.geomspace(1e-17, 0.5, 200_000),  # upper tail up to the last double below 1
            rng.uniform(0.85, 0.88, 100_000),  # the switch at 1 - exp(-2)
            rng.uniform(0.12, 0.15, 100_000),  # the switch at exp(-2)
            rng.uniform(1e-14, 1.5e-14, 100_000),  # the switch at exp(-32)
            [0.0, -0.0, 1.0, 0.5, np.nextafter(1.0, 0.0), 5e-324, math.exp(-2.0), 1.0 - math.exp(-2.0)],
            [-1e-3, 1.5, -np.inf, np.inf, np.nan],  # outside [0, 1]: NaN
        ]
    )
    with np.errstate(all="ignore"):
        expected = scipy_ndtri(p)
    assert_bits_equal(_map(sampling.ndtri, p), expected, "ndtri")


# ---------------------------------------------------------------------------- log1p / expm1
def test_log1p_and_expm1_equal_numpy_bit_for_bit():
    """NumPy's own float64 loops (SVML with AVX-512, else the C library) on the sampler's domain
    (log1p on (-1, 0], expm1 on x <= 0) and beyond."""
    rng = np.random.default_rng(2)
    y = np.concatenate(
        [
            -rng.random(400_000),
            -np.geomspace(5e-324, 1.0, 200_000),
            -1.0 + np.geomspace(1.2e-16, 1.0, 100_000),
            np.geomspace(5e-324, 1e308, 100_000),
            rng.uniform(-1.0, 1.0, 100_000),
            [0.0, -0.0, np.nextafter(-1.0, 0.0)],
        ]
    )
    with np.errstate(divide="ignore"):  # log1p(-1) = -inf
        expected = np.log1p(y)
    assert_bits_equal(_map(sampling.log1p_numpy, y), expected, "log1p")
    x = np.concatenate(
        [
            -rng.random(300_000) * 60.0,
            -np.geomspace(5e-324, 1e308, 200_000),
            np.geomspace(5e-324, 707.0, 100_000),
            rng.uniform(-800.0, 707.0, 200_000),
            rng.normal(0.0, 1e-3, 100_000),
            [0.0, -0.0, -np.inf, -745.2, 709.0, 710.0, np.inf],
        ]
    )
    with np.errstate(over="ignore"):
        expected = np.expm1(x)
    assert_bits_equal(_map(sampling.expm1_numpy, x), expected, "expm1")


# ------------------------------------------------------------------------------------ sampler
SENSORS = {
    "lidar": ism.lidar(),
    "kinect": ism.kinect(),  # sigma_b > 0, no_return code 0.0
    "lidar_short": ism.lidar(w_short=0.05, lambda_short_per_m=0.8, w_hit=0.8),
    "kinect_short": ism.kinect(w_short=0.2, lambda_short_per_m=3.0, w_hit=0.5, w_max=0.05),
    "short_only": ism.lidar(w_hit=0.0, w_short=1.0, lambda_short_per_m=40.0),  # expm1 near -1
    "always_max": ism.lidar(w_max=1.0),
    "no_blind_zone": ism.lidar(z_min_m=0.0, sigma_a_m=0.5, q_max=0.5),
    "wide_noise": ism.kinect(sigma_a_m=2.0, sigma_b_per_m=0.5, w_hit=1.0, w_max=0.0, q_max=0.0),
    "hokuyo": ism.hokuyo(),
    "range_noise": ism.lidar(
        max_range_m=30.0, sigma_a_m=0.01, sigma_linear=0.01, sigma_b_per_m=1e-4, w_hit=0.8, w_short=0.1
    ),
}


def first_hits(sensor: ism.BeamModel, n: int, seed: int) -> np.ndarray:
    """In range, at the ends of the range, inside the blind zone, beyond it, NaN and inf."""
    rng = np.random.default_rng(seed)
    lo, hi = sensor.z_min_m, sensor.z_max_m
    special = [lo, hi, np.nextafter(hi, 0.0), np.nextafter(lo, np.inf), 0.0, -0.0, 0.5 * lo, np.inf, np.nan, 2 * hi]
    d = np.concatenate([rng.uniform(lo, hi, n), rng.uniform(0.0, lo, n // 10), np.repeat(special, n // 20)])
    d[rng.random(d.size) < 0.05] = np.inf
    d[rng.random(d.size) < 0.02] = np.nan
    return rng.permutation(d)


def sensor_args(sensor: ism.BeamModel) -> tuple[float, ...]:
    return (
        sensor.z_min_m,
        sensor.z_max_m,
        sensor.w_hit,
        sensor.sigma_a_m,
        sensor.sigma_b_per_m,
        sensor.sigma_linear,
        sensor.w_max,
        sensor.q_max,
        sensor.w_short,
        sensor.lambda_short_per_m,
    )


@pytest.mark.parametrize("name", sorted(SENSORS))
def test_sample_equals_numpy_sampler_bit_for_bit(name):
    sensor = SENSORS[name]
    d = first_hits(sensor, 40_000, seed=len(name))
    ours, theirs = np.random.default_rng(7), np.random.default_rng(7)
    z = sensor.sample(d, ours)
    assert_bits_equal(z, numpy_sample(sensor, d, theirs), name)
    assert_same_generator_state(ours, theirs)
    # The next call continues the same stream.
    assert_bits_equal(sensor.sample(d[:1000], ours), numpy_sample(sensor, d[:1000], theirs), f"{name}, second call")
    assert_same_generator_state(ours, theirs)


@given(
    z_min=st.floats(0.0, 2.0),
    span=st.floats(1e-3, 50.0),
    w_hit=st.floats(0.0, 1.0),
    short_share=st.floats(0.0, 1.0),
    sigma_a=st.floats(1e-9, 3.0),
    sigma_b=st.floats(0.0, 0.5),
    sigma_lin=st.floats(0.0, 0.5),
    w_max=st.floats(0.0, 1.0),
    q_max=st.floats(0.0, 1.0),
    lam=st.floats(1e-3, 1e3),
    seed=st.integers(0, 2**32 - 1),
)
def test_sample_equals_numpy_sampler_for_any_parameters(
    z_min, span, w_hit, short_share, sigma_a, sigma_b, sigma_lin, w_max, q_max, lam, seed
):
    w_short = (1.0 - w_hit) * short_share
    assume(w_hit + w_short <= 1.0)  # rounding can push the sum an ulp past 1
    sensor = ism.BeamModel(
        z_min_m=z_min,
        z_max_m=z_min + span,
        w_hit=w_hit,
        w_short=w_short,
        sigma_a_m=sigma_a,
        sigma_b_per_m=sigma_b,
        sigma_linear=sigma_lin,
        w_max=w_max,
        q_max=q_max,
        lambda_short_per_m=lam,
    )
    d = first_hits(sensor, 200, seed=seed % 1000)
    ours, theirs = np.random.default_rng(seed), np.random.default_rng(seed)
    assert_bits_equal(sensor.sample(d, ours), numpy_sample(sensor, d, theirs), repr(sensor))
    assert_same_generator_state(ours, theirs)


@pytest.mark.parametrize("name", ["kinect_short", "lidar"])
def test_sample_with_other_bit_generators_equals_numpy_sampler(name):
    sensor = SENSORS[name]
    d = first_hits(sensor, 5_000, seed=3)
    for make in (np.random.MT19937, np.random.Philox, np.random.PCG64DXSM, np.random.SFC64):
        ours, theirs = np.random.Generator(make(11)), np.random.Generator(make(11))
        assert_bits_equal(sensor.sample(d, ours), numpy_sample(sensor, d, theirs), f"{name}, {make.__name__}")
        assert_same_generator_state(ours, theirs)


def test_sample_keeps_shape_and_handles_empty_input():
    sensor = SENSORS["kinect_short"]
    d = first_hits(sensor, 600, seed=4)[:600].reshape(20, 30)
    ours, theirs = np.random.default_rng(1), np.random.default_rng(1)
    z = sensor.sample(d, ours)
    assert z.shape == (20, 30)
    assert_bits_equal(z, numpy_sample(sensor, d, theirs), "2-D")
    empty = sensor.sample(np.empty(0), ours)
    assert empty.shape == (0,)
    assert_same_generator_state(ours, theirs)
    assert sensor.sample(2.0, np.random.default_rng(0)).shape == ()


def test_sample_into_leaves_uniforms_and_matches_the_uniforms_kernel():
    sensor = SENSORS["lidar_short"]
    d = first_hits(sensor, 3_000, seed=5)
    n = d.size
    rng = np.random.default_rng(9)
    state = sampling.pcg64_state(rng)
    u_pick, u, out = np.empty(n + 5), np.empty(n + 5), np.full(n + 5, -7.0)
    sampling.sample_into(d, *sensor_args(sensor), state, u_pick, u, out)
    assert_bits_equal(u_pick[:n], rng.random(n), "u_pick")
    assert_bits_equal(u[:n], rng.random(n), "u")
    np.testing.assert_array_equal(out[n:], -7.0)  # past n nothing is written
    np.testing.assert_array_equal(state, sampling.pcg64_state(rng))
    again = np.empty(n)
    sampling.sample_from_uniforms_into(d, *sensor_args(sensor), u_pick, u, again)
    assert_bits_equal(again, out[:n], "same uniforms, same readings")


def test_kernels_refuse_short_scratch_arrays():
    sensor = SENSORS["lidar"]
    d = np.full(10, 3.0)
    state = sampling.pcg64_state(np.random.default_rng(0))
    with pytest.raises(ValueError, match="at least"):
        sampling.sample_into(d, *sensor_args(sensor), state, np.empty(9), np.empty(10), np.empty(10))
    with pytest.raises(ValueError, match="at least"):
        sampling.sample_from_uniforms_into(d, *sensor_args(sensor), np.empty(10), np.empty(10), np.empty(3))


@njit
def _sample_envs(first_hit, params, states, u_pick, u, out):
    """A batch as the simulation runs it: one state row and one row of rays per env."""
    z_min, z_max, w_hit, sigma_a, sigma_b, sigma_lin, w_max, q_max, w_short, lam = params
    for k in range(first_hit.shape[0]):
        sampling.sample_into(
            first_hit[k], z_min, z_max, w_hit, sigma_a, sigma_b, sigma_lin, w_max, q_max, w_short, lam,
            states[k], u_pick, u, out[k],
        )  # fmt: skip


def test_batched_states_reproduce_one_generator_per_env():
    sensor = SENSORS["kinect_short"]
    n_envs, n_rays = 4, 64
    d = first_hits(sensor, 2_000, seed=6)[: n_envs * n_rays].reshape(n_envs, n_rays)
    rngs = [np.random.default_rng(100 + k) for k in range(n_envs)]
    states = np.stack([sampling.pcg64_state(r) for r in rngs])
    out = np.empty((n_envs, n_rays))
    _sample_envs(d, sensor_args(sensor), states, np.empty(n_rays), np.empty(n_rays), out)
    for k, rng in enumerate(rngs):
        assert_bits_equal(out[k], numpy_sample(sensor, d[k], rng), f"env {k}")
        np.testing.assert_array_equal(states[k], sampling.pcg64_state(rng))


def test_numpy_dispatch_flags_follow_numpy():
    introspect = pytest.importorskip("numpy.lib.introspect")
    for name, flag in (("log1p", sampling.NUMPY_SVML_LOG1P), ("expm1", sampling.NUMPY_SVML_EXPM1)):
        current = introspect.opt_func_info(func_name=f"^{name}$", signature="float64")[name]["dd"]["current"]
        assert flag == (current in ("X86_V4", "AVX512_SKX"))
