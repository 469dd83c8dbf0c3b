"""The beam model: normalisation, likelihood vectors, and the sampler against its density."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats

import ism
from ism.oracles.reference import likelihood_numpy
from ism.sensor import SensorParams

MODELS = {
    "lidar": ism.lidar(),
    "lidar_short": ism.lidar(w_short=0.05, lambda_short_per_m=0.8, w_hit=0.8),
    "kinect": ism.kinect(),
    "xtion": ism.xtion(),
    "hokuyo": ism.hokuyo(),
    # all three noise terms: 2 cm + 1 cm per m + 0.5 mm per m^2, as a scanner with heading error
    "range_noise": ism.lidar(
        max_range_m=30.0, sigma_a_m=0.02, sigma_linear=0.01, sigma_b_per_m=5e-4, w_hit=0.8, w_short=0.1
    ),
}


def integrate_pdf(sensor: ism.BeamModel, d: float, a: float, b: float) -> float:
    """Mass of returns in [a, b): adaptive quadrature on pieces split around the hit peak."""
    cuts = [a, b]
    if np.isfinite(d):
        sig = float(sensor.sigma_m(d))
        cuts += [d + k * sig for k in (-12, -3, 0, 3, 12)]
    cuts = sorted({min(max(c, a), b) for c in cuts})
    f = lambda z: float(sensor.pdf(z, d))  # noqa: E731
    return sum(integrate.quad(f, lo, hi, limit=200, epsabs=1e-13)[0] for lo, hi in zip(cuts[:-1], cuts[1:]) if hi > lo)


def total_mass(sensor: ism.BeamModel, d: float) -> float:
    return integrate_pdf(sensor, d, sensor.z_min_m, sensor.z_max_m) + float(sensor.pdf(np.inf, d))


@pytest.mark.parametrize("name", sorted(MODELS))
def test_density_and_max_mass_integrate_to_one(name):
    sensor = MODELS[name]
    lo, hi = sensor.z_min_m, sensor.z_max_m
    for d in (np.inf, lo, lo + 1e-3, 0.5 * (lo + hi), hi - 1e-3, 0.5 * lo):
        assert total_mass(sensor, d) == pytest.approx(1.0, abs=1e-7), f"first hit {d}"


@pytest.mark.parametrize("name", sorted(MODELS))
def test_likelihood_vector_matches_density_and_full_gaussian(name):
    sensor = MODELS[name]
    rng = np.random.default_rng(0)
    entry = np.sort(rng.uniform(sensor.z_min_m, sensor.z_max_m, 40))
    entry[0] = sensor.z_min_m
    for z in [*rng.uniform(sensor.z_min_m, sensor.z_max_m, 20), entry[7], np.inf]:
        lik = sensor.likelihood(entry, z)
        np.testing.assert_array_equal(lik[:-1], sensor.pdf(z, entry))
        assert lik[-1] == sensor.pdf(z, np.inf)
        # The Gaussian cut-off is below rounding: equal to the full model to a few ulps.
        np.testing.assert_allclose(lik, likelihood_numpy(sensor, entry, min(z, np.inf)), rtol=1e-14, atol=0)


def test_max_reading_likelihood_and_codes():
    sensor = ism.kinect()
    entry = np.array([0.6, 1.0, 2.0])
    for z in (np.inf, np.nan, sensor.z_max_m, 10.0, 0.0):  # 0.0 is the Kinect's no-return code
        np.testing.assert_array_equal(sensor.likelihood(entry, z), [sensor.w_max] * 3 + [sensor.q_max])
    assert not ism.lidar().is_max_reading(np.array([0.0]))[0]


def histogram_check(sensor: ism.BeamModel, d: float, n: int = 200_000, seed: int = 1) -> None:
    rng = np.random.default_rng(seed)
    z = sensor.sample(np.full(n, d), rng)
    is_max = sensor.is_max_reading(z)
    p_max = float(sensor.pdf(np.inf, d))
    se = math.sqrt(max(p_max * (1 - p_max), 1e-12) / n)
    assert abs(is_max.mean() - p_max) < 5 * se + 1e-12, "max-reading frequency against its mass"
    returns = z[~is_max]
    assert np.all((returns >= sensor.z_min_m) & (returns < sensor.z_max_m))
    if returns.size == 0:
        return
    # Bins: fine near the hit, coarse elsewhere; expected counts from the integrated density.
    sig = float(sensor.sigma_m(d)) if np.isfinite(d) else 1.0
    edges = np.unique(
        np.clip(
            np.concatenate(
                [
                    np.linspace(sensor.z_min_m, sensor.z_max_m, 16),
                    d + sig * np.linspace(-3, 3, 13) if np.isfinite(d) else [],
                ]
            ),
            sensor.z_min_m,
            sensor.z_max_m,
        )
    )
    mass = np.array([integrate_pdf(sensor, d, a, b) for a, b in zip(edges[:-1], edges[1:])])
    observed, _ = np.histogram(returns, edges)
    expected = mass * n
    keep = expected > 20
    chi2 = np.sum((observed[keep] - expected[keep]) ** 2 / expected[keep])
    p_value = stats.chi2.sf(chi2, keep.sum() - 1)
    assert p_value > 1e-4, f"chi2={chi2:.1f} over {keep.sum()} bins"


@pytest.mark.parametrize("name", sorted(MODELS))
@pytest.mark.parametrize("where", ["near", "middle", "none"])
def test_sampler_matches_density(name, where):
    sensor = MODELS[name]
    d = {"near": sensor.z_min_m + 0.02, "middle": 0.45 * (sensor.z_min_m + sensor.z_max_m), "none": np.inf}[where]
    histogram_check(sensor, d)


def test_blind_zone_obstacle_gives_no_return():
    sensor = ism.kinect()
    z = sensor.sample(np.full(1000, 0.3), np.random.default_rng(0))
    assert np.all(sensor.is_max_reading(z))
    assert sensor.pdf(np.inf, 0.3) == 1.0 and sensor.pdf(1.0, 0.3) == 0.0


def test_sampler_is_seeded_and_keeps_shape():
    sensor = ism.lidar()
    d = np.array([[1.0, np.inf], [np.nan, 3.0]])
    a = sensor.sample(d, np.random.default_rng(5))
    b = sensor.sample(d, np.random.default_rng(5))
    assert a.shape == (2, 2)
    np.testing.assert_array_equal(a, b)


def test_presets_carry_cited_parameters():
    k = ism.kinect()
    assert k.fov_rad == pytest.approx(math.radians(57)) and (k.z_min_m, k.z_max_m) == (0.5, 4.5)
    assert float(k.sigma_m(5.0)) == pytest.approx(0.036, abs=0.005)  # about 4 cm at 5 m
    x, h = ism.xtion(), ism.hokuyo()
    assert (x.z_min_m, x.z_max_m, x.sigma_a_m, x.w_hit, x.w_max, x.q_max) == (0.5, 4.0, 0.05, 0.9, 1e-6, 0.999999)
    assert (h.sigma_a_m, h.w_max) == (0.1, 1e-6)
    lid = ism.lidar(n_rays=90, fov_rad=math.pi, max_range_m=6.0)
    assert lid.angles().shape == (90,) and lid.z_max_m == 6.0
    assert lid.angles()[0] == pytest.approx(-math.pi / 2) and lid.angles()[-1] == pytest.approx(math.pi / 2)
    full = ism.lidar(n_rays=4).angles()
    np.testing.assert_allclose(full, [-math.pi, -math.pi / 2, 0.0, math.pi / 2])


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(z_min_m=2.0, z_max_m=1.0), "z_max_m"),
        (dict(z_min_m=1.0, z_max_m=1.0), "z_max_m"),
        (dict(z_min_m=-0.1), "z_min_m"),
        (dict(fov_rad=0.0), "fov_rad"),
        (dict(fov_rad=7.0), "fov_rad"),
        (dict(w_hit=1.2), "w_hit"),
        (dict(w_hit=0.8, w_short=0.3), "w_hit \\+ w_short"),
        (dict(sigma_a_m=0.0), "sigma_a_m"),
        (dict(sigma_b_per_m=-1.0), "sigma_b_per_m"),
        (dict(sigma_linear=-0.01), "sigma_linear"),
        (dict(sigma_linear=float("inf")), "sigma_linear"),
        (dict(sigma_linear=1e99, z_max_m=100.0), "sigma_linear"),
        (dict(q_max=float("nan")), "q_max"),
        (dict(n_rays=0), "n_rays"),
        (dict(lambda_short_per_m=0.0), "lambda_short_per_m"),
    ],
)
def test_bad_sensor_parameters_are_rejected(kwargs, name):
    with pytest.raises(ValueError, match=name):
        ism.BeamModel(**kwargs)


def test_bad_sampler_and_likelihood_input():
    sensor = ism.lidar()
    with pytest.raises(TypeError, match="rng"):
        sensor.sample(np.array([1.0]), np.random.RandomState(0))
    with pytest.raises(ValueError, match="first_hit_m"):
        sensor.sample(np.array([-1.0]), np.random.default_rng(0))
    with pytest.raises(ValueError, match="entry_m"):
        sensor.likelihood(np.array([2.0, 1.0]), 1.5)
    with pytest.raises(ValueError, match="z_m"):
        sensor.likelihood(np.array([1.0]), -0.5)
    with pytest.raises(ValueError, match="z_m"):
        sensor.pdf(-0.5, 1.0)
    with pytest.raises(TypeError, match="ranges_m"):
        sensor.normalize_readings(np.array([None, 1.0]))
    with pytest.raises(ValueError, match="sigma_a_m"):
        ism.BeamModel(sigma_a_m=1e-310)
    with pytest.raises(TypeError, match="n_rays"):
        ism.BeamModel(n_rays="4")
    with pytest.raises(TypeError, match="name"):
        ism.BeamModel(name=3)


def test_float32_readings_at_max_range_are_max_readings():
    sensor = ism.lidar(max_range_m=5.6)
    z = np.array([5.6, 3.0, np.inf], dtype=np.float32)
    assert float(z[0]) < 5.6  # float32 cannot hold 5.6
    np.testing.assert_array_equal(sensor.is_max_reading(z), [True, False, True])
    assert sensor.pdf(z[0], 1.0) == sensor.w_max  # pdf and likelihood read float32 the same way
    assert sensor.likelihood(np.array([1.0]), z[0])[0] == sensor.w_max


def test_numpy_scalar_parameters_are_stored_as_floats():
    sensor = ism.BeamModel(z_max_m=np.float32(4.0), n_rays=np.int64(8))
    assert type(sensor.z_max_m) is float and type(sensor.n_rays) is int


def test_weights_summing_to_one_leave_no_negative_density():
    # 1 - 0.9 - 0.1 is -2.8e-17 in double; the uniform weight must be 0, not negative.
    sensor = ism.lidar(n_rays=1, max_range_m=1.0, z_min_m=0.05, sigma_a_m=0.04, w_hit=0.9, w_short=0.1)
    entry = np.arange(11) * 0.1 - 0.03
    entry[0] = 0.0
    for z in np.linspace(0.05, 0.999, 200):
        assert np.all(sensor.likelihood(entry, z) >= 0.0)
    assert np.all(likelihood_numpy(sensor, entry, 0.5) >= 0.0)


def test_kernel_params_name_every_field():
    sensor = ism.kinect(w_short=0.05)
    params = sensor.kernel_params()
    assert isinstance(params, SensorParams)
    for name in SensorParams._fields[:-1]:  # every field but the cut is the sensor's own parameter
        assert getattr(params, name) == getattr(sensor, name), name
    assert math.isfinite(params.cut_x2) and params.cut_x2 > 0.0
    assert ism.lidar(w_hit=0.0).kernel_params().cut_x2 == math.inf


def test_sigma_has_a_floor_a_linear_and_a_quadratic_term():
    sensor = ism.lidar(max_range_m=30.0, sigma_a_m=0.02, sigma_linear=0.01, sigma_b_per_m=5e-4)
    d = np.array([0.0, 1.0, 10.0, 20.0])
    np.testing.assert_allclose(sensor.sigma_m(d), 0.02 + 0.01 * d + 5e-4 * d**2, rtol=1e-15)
    # Without the linear term sigma is the quadratic model's, bit for bit (the frozen kernels rely on it).
    quad = ism.kinect()
    np.testing.assert_array_equal(quad.sigma_m(d), quad.sigma_a_m + quad.sigma_b_per_m * d * d)
    with pytest.raises(TypeError, match="sigma_linear"):
        ism.BeamModel(sigma_linear="0.1")


def test_linear_noise_widens_the_hit_peak_with_range():
    flat = ism.lidar(max_range_m=30.0, sigma_a_m=0.02, w_hit=1.0, w_max=0.0)
    grows = ism.lidar(max_range_m=30.0, sigma_a_m=0.02, sigma_linear=0.01, w_hit=1.0, w_max=0.0)
    for d in (1.0, 10.0, 20.0):
        s = 0.02 + 0.01 * d
        # the peak of a Gaussian of that sigma (the truncation is 1 this far from both ends)
        assert float(grows.pdf(d, d)) == pytest.approx(1.0 / (s * math.sqrt(2.0 * math.pi)), rel=1e-12)
        # one sigma out it keeps exp(-1/2) of the peak
        assert float(grows.pdf(d + s, d)) == pytest.approx(float(grows.pdf(d, d)) * math.exp(-0.5), rel=1e-12)
    assert float(flat.pdf(10.0, 10.0)) == pytest.approx(1.0 / (0.02 * math.sqrt(2.0 * math.pi)), rel=1e-12)


@pytest.mark.parametrize("sensor", [ism.lidar(), ism.kinect()], ids=["lidar", "kinect"])
def test_a_noiseless_sensor_reads_the_true_first_hit_with_the_same_rays(sensor):
    clean = sensor.noiseless()
    assert (clean.n_rays, clean.fov_rad, clean.z_min_m, clean.z_max_m, clean.no_return) == (
        sensor.n_rays,
        sensor.fov_rad,
        sensor.z_min_m,
        sensor.z_max_m,
        sensor.no_return,
    )
    assert np.array_equal(clean.angles(), sensor.angles())
    rng = np.random.default_rng(0)
    hits = rng.uniform(clean.z_min_m, clean.z_max_m, 5000)
    hits[::7] = np.inf  # nothing in range
    hits[::11] = 0.5 * clean.z_min_m  # in the blind zone
    readings = clean.sample(hits, rng)
    inside = np.isfinite(hits) & (hits >= clean.z_min_m)
    np.testing.assert_allclose(readings[inside], hits[inside], rtol=0, atol=1e-7)
    assert np.all(readings[~inside] == clean.z_max_m)
    noisy = sensor.sample(hits, np.random.default_rng(0))
    assert np.abs(noisy[inside] - hits[inside]).max() > 1e-3  # the test above tells them apart
