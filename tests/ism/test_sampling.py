"""The sampling kernels against their oracles: PCG64 against numpy's Generator bit for bit,
ndtr/ndtri against SciPy to a few ulps, and every reading of the beam-model sampler against the
branch its uniforms pick and that branch's CDF evaluated at the reading (the inverse-transform
round trip). The histograms against the density are in test_sensor.py."""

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


def check_readings(sensor: ism.BeamModel, d: np.ndarray, u_pick: np.ndarray, u: np.ndarray, z: np.ndarray) -> None:
    """``z`` is what the beam model's inverse CDFs give for these uniforms: the branch ``u_pick``
    picks (README's mixture), and within it the reading whose CDF is ``u`` (checked in probability,
    where the round trip is well conditioned, from the tail the reading lies in)."""
    d, u_pick, u, z = (np.asarray(a, dtype=np.float64).ravel() for a in (d, u_pick, u, z))
    z_min, z_max = sensor.z_min_m, sensor.z_max_m
    top = np.nextafter(z_max, -np.inf)
    nothing = ~(d < z_max)
    spurious = nothing & (u_pick >= sensor.q_max)
    hit = (d >= z_min) & (d < z_max) & (u_pick >= sensor.w_max)
    v = (u_pick - sensor.w_max) / (1.0 - sensor.w_max) if sensor.w_max < 1.0 else u_pick
    gauss = hit & (v < sensor.w_hit)
    short = hit & ~gauss & (v < sensor.w_hit + sensor.w_short) & (d > z_min)
    uniform = spurious | (hit & ~gauss & ~short)
    returns = uniform | gauss | short
    np.testing.assert_array_equal(z[~returns], z_max, "a max reading is z_max")
    assert np.all((z[returns] >= z_min) & (z[returns] <= top)), "a return lies in [z_min, z_max)"
    np.testing.assert_array_equal(z[uniform], np.clip(z_min + u[uniform] * (z_max - z_min), z_min, top))
    inside = (z > z_min) & (z < top)  # a quantile rounded past an end is clipped; nothing to invert

    def brackets(cdf, target: np.ndarray, z: np.ndarray, what: str) -> None:
        """``cdf`` (increasing in z) crosses ``target`` within 4 ulps of ``z``: z is the quantile to
        the digits a float near z can hold, however steep or flat the CDF is there."""
        step = 4.0 * np.spacing(z)
        below, above = cdf(z - step), cdf(z + step)
        slack = 1e-12 + 1e-9 * np.abs(target)
        bad = ~((below - slack <= target) & (target <= above + slack))
        assert not bad.any(), f"{what}: CDF does not cross u near z, at u = {target[bad][:3]}, z = {z[bad][:3]}"

    g = gauss & inside
    dg, sg = d[g], sensor.sigma_m(d[g])
    a, b = (z_min - dg) / sg, (z_max - dg) / sg
    mass = scipy_ndtr(b) - scipy_ndtr(a)
    low = z[g] <= dg  # each half checked from its own tail, where the probabilities keep their digits
    brackets(lambda t: (scipy_ndtr((t - dg[low]) / sg[low]) - scipy_ndtr(a[low])) / mass[low],
             u[g][low], z[g][low], "Gaussian, lower half")  # fmt: skip
    brackets(lambda t: -(scipy_ndtr((dg[~low] - t) / sg[~low]) - scipy_ndtr(-b[~low])) / mass[~low],
             -(1.0 - u[g][~low]), z[g][~low], "Gaussian, upper half")  # fmt: skip
    sh = short & inside
    lam, span = sensor.lambda_short_per_m, d[sh] - z_min
    brackets(lambda t: np.expm1(-lam * (t - z_min)) / np.expm1(-lam * span), u[sh], z[sh], "short reading")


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
def ulps(actual: np.ndarray, expected: np.ndarray) -> np.ndarray:
    """|actual - expected| in units of the last place of ``expected`` (0 where both are equal)."""
    return np.where(actual == expected, 0.0, np.abs(actual - expected) / np.spacing(np.abs(expected)))


def test_ndtr_is_scipys_to_a_few_ulps():
    rng = np.random.default_rng(0)
    lower = np.concatenate(
        [
            -np.abs(rng.normal(0.0, 3.0, 200_000)),
            rng.uniform(-38.0, 0.0, 200_000),  # the lower tail, down to Phi(-38) ~ 3e-316
            -np.geomspace(5e-324, 1.0, 50_000),
            [0.0, -0.0, -math.sqrt(2.0), -8.0 * math.sqrt(2.0)],
        ]
    )
    phi, ref = _map(sampling.ndtr, lower), scipy_ndtr(lower)
    normal = ref > 2.3e-308  # below that the reference itself is subnormal and coarse
    # Rounding x / sqrt(2) costs about x^2 ulps of Phi(x) far out: SciPy pays it too, and both are
    # up to about 17 ulps from the true Phi on [-3, 0] (checked with mpmath).
    within = ulps(phi[normal], ref[normal]) <= 8.0 * (1.0 + lower[normal] ** 2)
    assert within.all(), f"relative accuracy in the lower tail, e.g. at x = {lower[normal][~within][:3]}"
    upper = np.concatenate([rng.uniform(0.0, 40.0, 200_000), np.geomspace(5e-324, 1e308, 50_000)])
    assert np.abs(_map(sampling.ndtr, upper) - scipy_ndtr(upper)).max() <= 2.0**-52, (
        "absolute accuracy above 0: two ulps below 1"
    )
    special = np.array([-np.inf, np.inf, np.nan, -40.0])
    np.testing.assert_array_equal(_map(sampling.ndtr, special), [0.0, 1.0, np.nan, 0.0])


def test_ndtri_is_scipys_to_a_few_ulps_and_inverts_ndtr():
    rng = np.random.default_rng(1)
    p = np.concatenate(
        [
            rng.random(300_000),
            np.geomspace(1e-300, 0.5, 200_000),  # the lower tail
            1.0 - np.geomspace(1e-16, 0.5, 200_000),  # the upper tail up to the last doubles below 1
            0.5 + rng.uniform(-1e-4, 1e-4, 100_000),  # near the median, where x is tiny
            rng.uniform(0.02, 0.03, 100_000),  # the switch between the first guesses
            [0.5, np.nextafter(1.0, 0.0), np.nextafter(0.5, 0.0), np.nextafter(0.5, 1.0)],
        ]
    )
    x = _map(sampling.ndtri, p)
    # SciPy's Cephes ndtri is itself within 3 ulps of the true quantile (checked with mpmath).
    assert ulps(x, scipy_ndtri(p)).max() <= 6
    back = _map(sampling.ndtr, x)  # the same x^2 ulps as in ndtr's test
    assert np.all(np.abs(back - p) <= 4.0 * (1.0 + x**2) * np.spacing(p))
    # The ends, and NaN outside [0, 1] (SciPy's values there, without its warning).
    ends = np.array([0.0, -0.0, 1.0, -1e-3, 1.5, -np.inf, np.inf, np.nan, 5e-324])
    got = _map(sampling.ndtri, ends)
    np.testing.assert_array_equal(got[:8], [-np.inf, -np.inf, np.inf, np.nan, np.nan, np.nan, np.nan, np.nan])
    assert -39.0 < got[8] < -38.0  # the smallest subnormal: a finite quantile, no NaN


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
def test_sample_inverts_the_branch_its_uniforms_pick(name):
    sensor = SENSORS[name]
    d = first_hits(sensor, 40_000, seed=len(name))
    ours, twin = np.random.default_rng(7), np.random.default_rng(7)
    z = sensor.sample(d, ours)
    check_readings(sensor, d, twin.random(d.size), twin.random(d.size), z)
    assert_same_generator_state(ours, twin)  # two uniforms per ray, branch draws first
    # The next call continues the same stream.
    check_readings(sensor, d[:1000], twin.random(1000), twin.random(1000), sensor.sample(d[:1000], ours))
    assert_same_generator_state(ours, twin)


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
def test_sample_inverts_the_branch_for_any_parameters(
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
    ours, twin = np.random.default_rng(seed), np.random.default_rng(seed)
    z = sensor.sample(d, ours)
    check_readings(sensor, d, twin.random(d.size), twin.random(d.size), z)
    assert_same_generator_state(ours, twin)


@pytest.mark.parametrize("name", ["kinect_short", "lidar"])
def test_sample_with_other_bit_generators_draws_the_same_way(name):
    """Other bit generators: numpy draws the 2 n uniforms, the same kernel turns them into readings."""
    sensor = SENSORS[name]
    d = first_hits(sensor, 5_000, seed=3)
    for make in (np.random.MT19937, np.random.Philox, np.random.PCG64DXSM, np.random.SFC64):
        ours, twin = np.random.Generator(make(11)), np.random.Generator(make(11))
        z = sensor.sample(d, ours)
        u_pick, u = twin.random(d.size), twin.random(d.size)
        check_readings(sensor, d, u_pick, u, z)
        expected = np.empty(d.size)
        sampling.sample_from_uniforms_into(d, *sensor_args(sensor), u_pick, u, expected)
        assert_bits_equal(z, expected, f"{name}, {make.__name__}")
        assert_same_generator_state(ours, twin)


def test_sample_keeps_shape_and_handles_empty_input():
    sensor = SENSORS["kinect_short"]
    d = first_hits(sensor, 600, seed=4)[:600].reshape(20, 30)
    ours, flat = np.random.default_rng(1), np.random.default_rng(1)
    z = sensor.sample(d, ours)
    assert z.shape == (20, 30)
    assert_bits_equal(z, sensor.sample(d.ravel(), flat).reshape(20, 30), "2-D is the flat draw, reshaped")
    empty = sensor.sample(np.empty(0), ours)
    assert empty.shape == (0,)
    assert_same_generator_state(ours, flat)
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
        assert_bits_equal(out[k], sensor.sample(d[k], rng), f"env {k}")
        np.testing.assert_array_equal(states[k], sampling.pcg64_state(rng))
