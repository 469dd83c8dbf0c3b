"""Proposition 1 and the scan ISM against enumeration, Table I, and the product formula."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import ism
from ism import OccupancyGrid, ray_posterior, ray_posterior_bruteforce, traverse_ray, update_scan, update_scan_cells

P_MIN, P_MAX = 1e-4, 1.0 - 1e-4


def enumerate_python(prior: list[float], likelihood: list[float]) -> list[float] | None:
    """Eq. 5 in plain Python, the oracle of the numba enumeration: ``None`` where ``Z == 0``."""
    n = len(prior)
    z = 0.0
    marg = [0.0] * n
    for config in itertools.product((0, 1), repeat=n):
        joint = math.prod(p if m else 1.0 - p for p, m in zip(prior, config))
        first = config.index(1) if 1 in config else n
        joint *= likelihood[first]
        z += joint
        for k in range(n):
            marg[k] += joint * config[k]
    return None if z == 0.0 else [m / z for m in marg]


priors = st.one_of(st.floats(0.0, 1.0), st.sampled_from([P_MIN, P_MAX, 0.0, 1.0, 0.5]))
likelihood_values = st.one_of(st.just(0.0), st.floats(1e-6, 50.0), st.sampled_from([1e-100, 1e100]))


@st.composite
def rays(draw, n_min=1, n_max=12, open_priors=False):
    n = draw(st.integers(n_min, n_max))
    p_strategy = st.one_of(st.floats(1e-4, 1 - 1e-4), st.sampled_from([P_MIN, P_MAX])) if open_priors else priors
    prior = draw(st.lists(p_strategy, min_size=n, max_size=n))
    lik = draw(st.lists(likelihood_values, min_size=n + 1, max_size=n + 1))
    return np.array(prior), np.array(lik)


@given(rays(n_max=7))
def test_numba_enumeration_equals_python_enumeration(ray):
    prior, lik = ray
    expected = enumerate_python(list(prior), list(lik))
    got, z = ray_posterior_bruteforce(prior, lik)
    if expected is None:
        assert z == 0.0
        np.testing.assert_array_equal(got, prior)
    else:
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13)


@given(rays())
def test_ray_posterior_equals_bruteforce(ray):
    prior, lik = ray
    brute, z = ray_posterior_bruteforce(prior, lik)
    got = ray_posterior(prior, lik, P_MIN, P_MAX)
    np.testing.assert_allclose(got, np.clip(brute, P_MIN, P_MAX), rtol=0, atol=1e-12)
    assert np.all((got >= P_MIN) & (got <= P_MAX))


@pytest.mark.parametrize("n", range(1, 13))
def test_ray_posterior_equals_bruteforce_every_length(n):
    rng = np.random.default_rng(n)
    for _ in range(30):
        prior = rng.uniform(0, 1, n)
        prior[rng.random(n) < 0.2] = P_MIN
        prior[rng.random(n) < 0.2] = P_MAX
        lik = rng.exponential(1.0, n + 1) * (rng.random(n + 1) > 0.2)
        brute, _ = ray_posterior_bruteforce(prior, lik)
        np.testing.assert_allclose(ray_posterior(prior, lik), np.clip(brute, P_MIN, P_MAX), rtol=0, atol=1e-12)


def table_one(prior: np.ndarray, lik: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paper's a_k, b_k, c_k with the corrected c_k recursion (README, The model)."""
    n = prior.size
    b = np.empty(n)
    a = np.empty(n)
    b[0], a[0] = 1.0, 0.0
    for k in range(1, n):
        b[k] = b[k - 1] * (1.0 - prior[k - 1])
        a[k] = a[k - 1] + b[k - 1] * prior[k - 1] * lik[k - 1]
    c = np.empty(n)
    p_next = np.append(prior[1:], 1.0)  # p_{n+1} := 1
    c_next = 0.0  # c_{n+1} = 0
    for k in range(n - 1, -1, -1):
        ratio = (1.0 - p_next[k]) / (1.0 - prior[k])
        c[k] = ratio * c_next + b[k] * p_next[k] * lik[k + 1]
        c_next = c[k]
    return a, b, c


@given(rays(open_priors=True))
def test_corrected_table_one_equals_ray_posterior(ray):
    prior, lik = ray
    a, b, c = table_one(prior, lik)
    occ = prior * (a + b * lik[:-1])
    free = (1.0 - prior) * (a + c)
    if not np.all(occ + free > 0):
        return  # Z == 0: covered by test_zero_evidence_leaves_prior
    expected = np.clip(occ / (occ + free), P_MIN, P_MAX)
    np.testing.assert_allclose(ray_posterior(prior, lik), expected, rtol=0, atol=1e-12)


def test_printed_table_one_is_wrong():
    """The recursion as printed (without the (1-p_{k+1})/(1-p_k) factor) disagrees with enumeration."""
    prior = np.array([0.3, 0.6, 0.2, 0.7])
    lik = np.array([0.5, 2.0, 0.1, 1.5, 0.3])
    a, b, _ = table_one(prior, lik)
    c_printed = np.empty(4)
    c_next, p_next = 0.0, np.append(prior[1:], 1.0)
    for k in range(3, -1, -1):
        c_printed[k] = c_next + b[k] * p_next[k] * lik[k + 1]
        c_next = c_printed[k]
    occ = prior * (a + b * lik[:-1])
    printed = occ / (occ + (1 - prior) * (a + c_printed))
    brute, _ = ray_posterior_bruteforce(prior, lik)
    assert np.max(np.abs(printed - brute)) > 0.01
    np.testing.assert_allclose(ray_posterior(prior, lik), brute, atol=1e-12)


def test_zero_evidence_leaves_prior():
    prior = np.array([0.2, 0.5, 0.9])
    np.testing.assert_array_equal(ray_posterior(prior, np.zeros(4)), prior)
    # A reading only "nothing in range" explains, with a certainly occupied first cell.
    np.testing.assert_array_equal(ray_posterior(np.array([1.0, 0.5]), np.array([0.0, 1.0, 1.0])), [P_MAX, 0.5])


def test_ray_posterior_keeps_tiny_evidence():
    """Only cell 1 (prior 1.6e-233) can explain the reading: no rescaling may underflow it away."""
    prior = np.zeros(11)
    prior[1], prior[10] = 1.63734477e-233, 1.0
    lik = np.zeros(12)
    lik[1], lik[11] = 1.0, 1e100
    brute, z = ray_posterior_bruteforce(prior, lik)
    assert z > 0
    np.testing.assert_allclose(ray_posterior(prior, lik), np.clip(brute, P_MIN, P_MAX), atol=1e-12)
    assert ray_posterior(prior, lik)[1] == P_MAX


def test_kernel_never_returns_nan_for_overflowing_likelihoods():
    from ism.exact import ray_posterior_odds

    prior = np.array([0.5, 0.5, 0.5])
    lik = np.array([np.inf, np.inf, 1.0, 1.0])  # inf / inf inside the kernel
    odds = np.empty(3)
    for as_ratio in (False, True):
        assert ray_posterior_odds(prior, lik, 3, np.empty(4), np.empty(4), odds, 1e-4, 1e4, as_ratio)
        assert np.all((odds >= 1e-4) & (odds <= 1e4))
    lik = np.array([1e308, 1e308, 1e308, 1.0])
    ray_posterior_odds(prior, lik, 3, np.empty(4), np.empty(4), odds, 1e-4, 1e4, False)
    assert np.all((odds >= 1e-4) & (odds <= 1e4))
    np.testing.assert_allclose(ray_posterior(prior, lik), ray_posterior_bruteforce(prior, lik / 1e308)[0], atol=1e-12)


@given(rays(n_max=30), st.floats(1e-6, 0.1))
def test_posterior_in_range_never_nan(ray, p_min):
    prior, lik = ray
    post = ray_posterior(prior, lik, p_min, 1.0 - p_min)
    assert np.all(np.isfinite(post))
    assert np.all((post >= p_min) & (post <= 1.0 - p_min))


# ----------------------------------------------------------------- scan updates on a grid
def random_grid(seed: int, shape=(30, 30), res=0.1) -> OccupancyGrid:
    """Random priors; nothing outside the grid (outside_prior=0), so a ray is its grid cells."""
    rng = np.random.default_rng(seed)
    return OccupancyGrid(shape, res, prior=rng.uniform(0.05, 0.95, shape), outside_prior=0.0)


def ray_cells(grid: OccupancyGrid, pose, angle: float, sensor: ism.BeamModel):
    """Flat indices and entry distances of the grid cells a ray crosses (those the update writes)."""
    ray = traverse_ray(grid, pose[0], pose[1], pose[2] + angle, sensor.z_max_m)
    seen = ray.entry_m >= sensor.z_min_m
    return ray.rows[seen] * grid.shape[1] + ray.cols[seen], ray.entry_m[seen]


SENSOR = ism.lidar(n_rays=1, max_range_m=2.5, sigma_a_m=0.1, z_min_m=0.0)
POSE = (1.52, 1.47, 0.3)


@pytest.mark.parametrize("reading", [0.83, 1.4, np.inf, 2.1])
@pytest.mark.parametrize("seed", range(3))
def test_synergistic_one_ray_equals_ray_posterior(reading, seed):
    grid = random_grid(seed)
    before = grid.prob.copy()
    angle = 0.7
    cells, entry = ray_cells(grid, POSE, angle, SENSOR)
    expected = ray_posterior(before.ravel()[cells], SENSOR.likelihood(entry, reading))
    update = update_scan_cells(grid, POSE, [angle], [reading], SENSOR)
    np.testing.assert_allclose(grid.prob.ravel()[cells], expected, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.sort(update.flat_cells), np.sort(cells))
    others = np.setdiff1d(np.arange(grid.prob.size), cells)
    np.testing.assert_array_equal(grid.prob.ravel()[others], before.ravel()[others])
    h = lambda p: -(p * np.log2(p) + (1 - p) * np.log2(1 - p))  # noqa: E731
    assert update.entropy_change_bits == pytest.approx(np.sum(h(expected) - h(before.ravel()[cells])), abs=1e-9)


RANGE_SENSOR = ism.lidar(n_rays=1, max_range_m=1.2, z_min_m=0.05, sigma_a_m=0.01, sigma_linear=0.04, sigma_b_per_m=0.03)


@pytest.mark.parametrize("method", ["exact", "sequential"])
@pytest.mark.parametrize("reading", [0.31, 0.77, 1.05, np.inf])
def test_update_with_range_noise_equals_enumeration(method, reading):
    """A 12-cell ray under sigma(d) = a + b d + c d^2: the kernel's posterior equals enumeration of
    eq. 5 over the NumPy reference likelihood (which computes sigma on its own)."""
    from ism.oracles.reference import likelihood_numpy

    rng = np.random.default_rng(int(100 * min(reading, 9.0)))
    grid = OccupancyGrid((1, 12), 0.1, prior=rng.uniform(0.05, 0.9, (1, 12)), outside_prior=0.0)
    pose = (0.02, 0.05, 0.0)
    ray = traverse_ray(grid, pose[0], pose[1], pose[2], RANGE_SENSOR.z_max_m)  # the first cell is blind
    prior = grid.prob[ray.rows, ray.cols].copy()
    brute, _ = ray_posterior_bruteforce(prior, likelihood_numpy(RANGE_SENSOR, ray.entry_m, reading))
    update_scan(grid, pose, [0.0], [reading], RANGE_SENSOR, method=method)
    seen = ray.entry_m >= RANGE_SENSOR.z_min_m
    got = grid.prob[ray.rows, ray.cols]
    np.testing.assert_allclose(got[seen], np.clip(brute, grid.p_min, grid.p_max)[seen], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(got[~seen], prior[~seen])
    if np.isfinite(reading):  # the linear term matters for a return: without it the posterior differs
        flat = ism.lidar(n_rays=1, max_range_m=1.2, z_min_m=0.05, sigma_a_m=0.01, sigma_b_per_m=0.03)
        other, _ = ray_posterior_bruteforce(prior, likelihood_numpy(flat, ray.entry_m, reading))
        assert np.max(np.abs(other - brute)) > 1e-3


def test_synergistic_two_rays_equals_product_formula():
    grid = random_grid(7)
    before = grid.prob.ravel().copy()
    angles, readings = [0.0, 0.12], [1.9, 1.1]
    ratio = np.ones_like(before)  # prod over rays of (a + b f) / (a + c), eq. 11-15
    per_ray = []
    for angle, z in zip(angles, readings):
        cells, entry = ray_cells(grid, POSE, angle, SENSOR)
        lik = SENSOR.likelihood(entry, z)
        a, b, c = table_one(before[cells], lik)
        ratio[cells] *= (a + b * lik[:-1]) / (a + c)
        post = ray_posterior(before[cells], lik)
        assert np.all((post > P_MIN) & (post < P_MAX)), "test needs per-ray posteriors inside the clamps"
        per_ray.append(set(cells))
    shared = per_ray[0] & per_ray[1]
    assert len(shared) >= 3
    odds = before / (1 - before) * ratio
    expected = np.clip(odds / (1 + odds), P_MIN, P_MAX)
    update_scan(grid, POSE, angles, readings, SENSOR, method="exact")
    np.testing.assert_allclose(grid.prob.ravel(), expected, rtol=0, atol=1e-12)


def test_synergistic_is_order_independent_sequential_is_not():
    sensor = ism.lidar(n_rays=24, max_range_m=2.5, z_min_m=0.0, sigma_a_m=0.08)
    angles = sensor.angles()
    readings = np.random.default_rng(3).uniform(0.3, 3.0, angles.size)
    order = np.random.default_rng(4).permutation(angles.size)
    out = {}
    for method in ("exact", "sequential"):
        g1, g2 = random_grid(5), random_grid(5)
        update_scan(g1, POSE, angles, readings, sensor, method=method)
        update_scan(g2, POSE, angles[order], readings[order], sensor, method=method)
        out[method] = np.max(np.abs(g1.prob - g2.prob))
    assert out["exact"] < 1e-12
    assert out["sequential"] > 1e-6


def test_sequential_equals_ray_posterior_in_order():
    grid = random_grid(11)
    angles, readings = [0.0, 0.1, 0.2], [1.3, np.inf, 0.9]
    expected = grid.prob.ravel().copy()
    for angle, z in zip(angles, readings):
        cells, entry = ray_cells(grid, POSE, angle, SENSOR)
        expected[cells] = ray_posterior(expected[cells], SENSOR.likelihood(entry, z))
    update_scan(grid, POSE, angles, readings, SENSOR, method="sequential")
    np.testing.assert_allclose(grid.prob.ravel(), expected, rtol=0, atol=1e-12)


BLIND_SENSOR = ism.lidar(n_rays=1, max_range_m=3.0, z_min_m=0.5, sigma_a_m=0.03)


@pytest.mark.parametrize("method", ["exact", "sequential"])
def test_max_reading_lowers_every_observable_cell(method):
    grid = OccupancyGrid((40, 40), 0.1, prior=0.3)
    pose = (2.03, 2.01, 0.0)
    update_scan(grid, pose, [0.4], [np.nan], BLIND_SENSOR, method=method)
    cells, _ = ray_cells(grid, pose, 0.4, BLIND_SENSOR)
    assert cells.size > 10
    assert np.all(grid.prob.ravel()[cells] < 0.3)


@pytest.mark.parametrize("method", ["exact", "sequential"])
def test_return_raises_hit_cell_lowers_cells_before_and_keeps_blind_zone(method):
    grid = OccupancyGrid((40, 40), 0.1, prior=0.3)
    pose = (2.03, 2.01, 0.0)
    ray = traverse_ray(grid, pose[0], pose[1], 0.4, BLIND_SENSOR.z_max_m)
    k_hit = int(np.flatnonzero(ray.entry_m > 1.5)[0])
    z = float(ray.entry_m[k_hit]) + 0.01
    update_scan(grid, pose, [0.4], [z], BLIND_SENSOR, method=method)
    p = grid.prob[ray.rows, ray.cols]
    assert p[k_hit] > 0.3
    well_before = (ray.entry_m >= BLIND_SENSOR.z_min_m) & (ray.entry_m < z - 4 * BLIND_SENSOR.sigma_a_m)
    assert well_before.sum() > 5 and np.all(p[well_before] < 0.3)
    blind = ray.entry_m < BLIND_SENSOR.z_min_m
    assert blind.sum() >= 3 and np.all(p[blind] == 0.3)
    untouched = np.ones(grid.shape, bool)
    untouched[ray.rows, ray.cols] = False
    assert np.all(grid.prob[untouched] == 0.3)


def test_scan_with_zero_evidence_leaves_grid_unchanged():
    # No uniform floor, no spurious returns, and a return 50 sigma from every cell's entry.
    sensor = ism.BeamModel(z_min_m=0.0, z_max_m=3.0, w_hit=1.0, sigma_a_m=0.001, q_max=1.0, n_rays=1)
    grid = OccupancyGrid((10, 40), 0.1, prior=0.4)
    before = grid.copy()
    update = update_scan_cells(grid, (0.05, 0.55, 0.0), [0.0], [1.0], sensor)
    assert grid == before and update.entropy_change_bits == 0.0 and update.flat_cells.size == 0


finite_or_special = st.one_of(st.floats(0.0, 20.0), st.sampled_from([np.nan, np.inf, 0.0, 1e300]))


@given(
    st.integers(0, 1000),
    st.lists(finite_or_special, min_size=8, max_size=8),
    st.sampled_from(sorted(ism.METHODS)),
    st.sampled_from([0.5, P_MIN, P_MAX]),
)
def test_every_method_keeps_probabilities_in_range(seed, readings, method, extreme):
    rng = np.random.default_rng(seed)
    prior = rng.uniform(0, 1, (20, 20))
    prior[rng.random((20, 20)) < 0.3] = extreme
    grid = OccupancyGrid((20, 20), 0.1, prior=prior)
    sensor = ism.lidar(n_rays=8, max_range_m=2.0, z_min_m=0.05)
    for _ in range(3):
        dh = update_scan(grid, (1.0, 1.0, rng.uniform(-3, 3)), sensor.angles(), readings, sensor, method=method)
        assert math.isfinite(dh)
    assert np.all(np.isfinite(grid.prob))
    assert np.all((grid.prob >= P_MIN) & (grid.prob <= P_MAX))


# ------------------------------------------------------------------------- calibration
def test_exact_posterior_is_calibrated_and_logodds_is_not():
    """Cells i.i.d. from the prior, readings from the sensor model: the exact posterior's binned
    frequency of occupancy matches its mean within Monte Carlo error. The ray runs past the grid's
    end (cells there at ``outside_prior``), and its first cells lie in the blind zone."""
    n_world, n_grid, res, p0 = 40, 12, 0.1, 0.12
    sensor = ism.BeamModel(
        z_min_m=0.25, z_max_m=n_world * res, sigma_a_m=0.05, w_hit=0.8, w_max=0.05, q_max=0.95, n_rays=1
    )
    rng = np.random.default_rng(2016)
    trials = 10000
    occupied = rng.random((trials, n_world)) < p0
    first = np.where(occupied.any(axis=1), occupied.argmax(axis=1) * res, np.inf)
    readings = sensor.sample(first, rng)
    seen = np.arange(n_grid) * res >= sensor.z_min_m
    posts = {"exact": [], "logodds": []}
    for method in posts:
        for z in readings:
            grid = OccupancyGrid((1, n_grid), res, prior=p0, outside_prior=p0)
            update_scan(grid, (0.0, 0.05, 0.0), [0.0], [z], sensor, method=method)
            posts[method].append(grid.prob[0][seen].copy())
    occupied = occupied[:, :n_grid][:, seen]
    truth = occupied.ravel()
    bins = np.linspace(0, 1, 11)
    report = {}
    for method, values in posts.items():
        p = np.concatenate(values)
        which = np.clip(np.digitize(p, bins) - 1, 0, 9)
        worst = 0.0
        ece = 0.0
        for b in range(10):
            sel = which == b
            if sel.sum() < 200:
                continue
            mean_p, freq = p[sel].mean(), truth[sel].mean()
            se = math.sqrt(max(mean_p * (1 - mean_p), 1e-4) / sel.sum())
            worst = max(worst, abs(freq - mean_p) / se)
            ece += sel.mean() * abs(freq - mean_p)
        report[method] = (worst, ece)
    print(
        f"\ncalibration, |frequency - mean posterior| in standard errors (worst bin) and ECE: "
        f"exact {report['exact'][0]:.1f} se, ECE {report['exact'][1]:.4f}; "
        f"logodds {report['logodds'][0]:.1f} se, ECE {report['logodds'][1]:.4f}"
    )
    # Cells of one ray are dependent, which widens the error a little past the binomial one.
    assert report["exact"][0] < 5.0
    assert report["exact"][1] < 0.01
    assert report["logodds"][0] > 10.0


# ------------------------------------------------- blind zone, outside the grid, clamps
def full_ray(grid: OccupancyGrid, pose, angle: float, sensor: ism.BeamModel, extra: int = 0):
    """Prior and entry distance of every cell of a ray along +x from the left edge of a one-row
    grid, continued for ``extra`` virtual cells at ``grid.outside_prior``."""
    n = grid.shape[1]
    res = grid.resolution_m
    entry = np.arange(n + extra) * res
    keep = entry < sensor.z_max_m
    prior = np.concatenate([grid.prob[0], np.full(extra, grid.outside_prior)])
    return prior[keep], entry[keep]


@pytest.mark.parametrize("method", ["exact", "sequential"])
@pytest.mark.parametrize("reading", [np.inf, 1.23])
def test_blind_cells_block_the_ray_but_stay_unchanged(method, reading):
    sensor = ism.BeamModel(z_min_m=0.45, z_max_m=2.0, sigma_a_m=0.05, n_rays=1)
    grid = OccupancyGrid((1, 20), 0.1, prior=0.2, outside_prior=0.0)
    prior, entry = full_ray(grid, (0.0, 0.05, 0.0), 0.0, sensor)
    expected = ray_posterior(prior, sensor.likelihood(entry, reading))
    update_scan(grid, (0.0, 0.05, 0.0), [0.0], [reading], sensor, method=method)
    blind = entry < sensor.z_min_m
    assert blind.sum() == 5
    np.testing.assert_array_equal(grid.prob[0][blind], 0.2)
    np.testing.assert_allclose(grid.prob[0][~blind], expected[~blind], rtol=0, atol=1e-12)
    if not np.isfinite(reading):
        # A blind obstacle explains a max reading: the visible cells are freed less than they
        # would be without a blind zone.
        without = ray_posterior(
            prior[~blind], ism.BeamModel(z_min_m=0.45, z_max_m=2.0, sigma_a_m=0.05).likelihood(entry[~blind], reading)
        )
        assert np.all(grid.prob[0][~blind] > without)


@pytest.mark.parametrize("outside_prior", [0.0, 0.1, 0.6])
def test_ray_past_the_grid_runs_through_outside_cells(outside_prior):
    sensor = ism.lidar(n_rays=1, max_range_m=10.0, z_min_m=0.0)
    grid = OccupancyGrid((1, 20), 0.1, prior=0.1, outside_prior=outside_prior)
    prior, entry = full_ray(grid, (0.0, 0.05, 0.0), 0.0, sensor, extra=80)
    expected = ray_posterior(prior, sensor.likelihood(entry, 5.0))
    update_scan(grid, (0.0, 0.05, 0.0), [0.0], [5.0], sensor)
    np.testing.assert_allclose(grid.prob[0], expected[:20], rtol=0, atol=1e-12)
    if outside_prior == 0.1:
        assert np.all(grid.prob[0] < 0.1)  # the beam passed them on its way to an obstacle outside


def test_synergistic_clamps_only_at_the_end():
    """Two sharp, conflicting rays through one cell: the product of eqs. 11-15 over unclamped
    per-ray odds, clamped once, not the product of clamped per-ray posteriors."""
    sensor = ism.BeamModel(z_min_m=0.0, z_max_m=3.0, sigma_a_m=0.01, w_hit=0.99999, n_rays=2)
    grid = OccupancyGrid((1, 30), 0.1, prior=0.3, outside_prior=0.0)
    prior, entry = full_ray(grid, (0.0, 0.05, 0.0), 0.0, sensor)
    readings = [1.0, 1.5]  # the first says cell 10 holds the obstacle, the second that it is free
    ratio = np.ones(30)
    per_ray = []
    for z in readings:
        lik = sensor.likelihood(entry, z)
        a, b, c = table_one(prior, lik)
        ratio *= (a + b * lik[:-1]) / (a + c)
        per_ray.append(ray_posterior(prior, lik, 1e-300, 1 - 1e-16))
    assert per_ray[0][10] > P_MAX and per_ray[1][10] < P_MIN, "the test needs per-ray posteriors past the clamps"
    odds = prior / (1 - prior) * ratio
    expected = np.clip(odds / (1 + odds), P_MIN, P_MAX)
    update_scan(grid, (0.0, 0.05, 0.0), [0.0, 0.0], readings, sensor)
    np.testing.assert_allclose(grid.prob[0], expected, rtol=0, atol=1e-12)
    assert P_MIN < grid.prob[0, 10] < P_MAX


def test_tiny_clamps_and_many_rays_through_one_cell():
    """With p_min = 1e-200 the odds product leaves 2^+-256 and is rescaled; the result is exact."""
    sensor = ism.BeamModel(z_min_m=0.0, z_max_m=3.0, sigma_a_m=0.01, w_hit=1 - 1e-9, n_rays=20)
    grid = OccupancyGrid((1, 30), 0.1, prior=0.3, p_min=1e-200, p_max=1 - 1e-12, outside_prior=0.0)
    prior, entry = full_ray(grid, (0.0, 0.05, 0.0), 0.0, sensor)
    readings = [2.5] * 20
    log_ratio = np.zeros(30)
    for z in readings:
        post = ray_posterior(prior, sensor.likelihood(entry, z), 1e-300, 1 - 1e-16)
        log_ratio += np.log(post / (1 - post)) - np.log(prior / (1 - prior))
    logit = np.clip(np.log(prior / (1 - prior)) + log_ratio, np.log(1e-200), np.log((1 - 1e-12) / 1e-12))
    expected = 1 / (1 + np.exp(-logit))
    assert expected.min() < 1e-100, "the test needs a product beyond 2^-256"
    update = update_scan_cells(grid, (0.0, 0.05, 0.0), np.zeros(20), readings, sensor)
    np.testing.assert_allclose(grid.prob[0], expected, rtol=1e-9, atol=0)  # relative: strict at 1e-130 too
    h = lambda p: -(p * np.log2(p) + (1 - p) * np.log2(1 - p))  # noqa: E731
    assert update.entropy_change_bits == pytest.approx(np.sum(h(expected) - h(prior)), abs=1e-9)


@pytest.mark.parametrize("method", sorted(ism.METHODS))
@pytest.mark.parametrize("bad", [0.0, 1.0, np.nan, 1.5])
def test_map_values_outside_the_clamps_are_rejected(method, bad):
    grid = OccupancyGrid((10, 10), 0.1, prior=0.3)
    grid.prob[3, 4] = bad
    before = grid.prob.copy()
    sensor = ism.lidar(n_rays=8, max_range_m=1.0)
    with pytest.raises(ValueError, match="grid.prob"):
        update_scan(grid, (0.5, 0.5, 0.0), sensor.angles(), np.full(8, 0.7), sensor, method=method)
    np.testing.assert_array_equal(grid.prob, before)
    grid.prob[3, 4] = 0.3  # repaired, the next scan is exact again
    twin = OccupancyGrid((10, 10), 0.1, prior=0.3)
    update_scan(grid, (0.5, 0.5, 0.0), sensor.angles(), np.full(8, 0.7), sensor, method=method)
    update_scan(twin, (0.5, 0.5, 0.0), sensor.angles(), np.full(8, 0.7), sensor, method=method)
    assert grid == twin


def test_read_only_map_is_rejected():
    grid = OccupancyGrid((10, 10), 0.1, prior=0.3)
    grid.prob.setflags(write=False)
    with pytest.raises(ValueError, match="writeable"):
        update_scan(grid, (0.5, 0.5, 0.0), [0.0], [0.7], SENSOR)


def logit(p):
    return np.log(p) - np.log1p(-p)


def test_tiny_prior_cells_keep_their_odds_exactly():
    """A map at p_min = 1e-200: a max reading frees the visible cells by Proposition 1's odds
    ratio, and cells hidden behind a certain obstacle keep exactly their prior."""
    sensor = ism.BeamModel(z_min_m=0.0, z_max_m=3.0, sigma_a_m=0.01, n_rays=1)
    prior = np.full((1, 30), 1e-200)
    prior[0, 12] = 1 - 1e-12  # a wall hides cells 13..29
    grid = OccupancyGrid((1, 30), 0.1, prior=prior, p_min=1e-200, p_max=1 - 1e-12)
    before = grid.prob[0].copy()
    expected = ray_posterior(before, sensor.likelihood(np.arange(30) * 0.1, np.inf), 1e-300, 1 - 1e-16)
    update_scan(grid, (0.0, 0.05, 0.0), [0.0], [np.inf], sensor)
    np.testing.assert_array_equal(grid.prob[0, 13:], 1e-200)
    np.testing.assert_allclose(logit(grid.prob[0]), logit(np.clip(expected, 1e-200, 1 - 1e-12)), rtol=1e-12)
    assert np.all(grid.prob[0, :12] == 1e-200)  # already at the clamp, a max reading cannot raise them


def test_odds_product_rescaling_keeps_conflicting_evidence_exact():
    """Six factors of 2^-250 then six of 2^250 on one cell: without the rescaling the product would
    underflow to 0 and the cell would end at p_min instead of its prior."""
    from ism.scan import finish_odds, multiply_odds

    prob = np.array([0.3])
    ratio, expo, mark = np.ones(1), np.zeros(1, np.int64), np.ones(1, np.uint8)
    for f in [2.0**-250] * 6 + [2.0**250] * 6:
        multiply_odds(0, f, ratio, expo)
    dh = finish_odds(prob, ratio, expo, mark, np.zeros(1, np.int64), 1, 1e-4, 1 - 1e-4)
    assert prob[0] == pytest.approx(0.3, rel=1e-12) and abs(dh) < 1e-12
    assert ratio[0] == 1.0 and expo[0] == 0 and mark[0] == 0


@pytest.mark.parametrize("pose", [(1e19, 5.0, 0.0), (1e300, 5.0, 3.1), (-1e12, -1e12, 0.7)])
@pytest.mark.parametrize("outside_prior", [0.0, 0.2])
def test_sensor_far_outside_the_grid_updates_nothing(pose, outside_prior):
    grid = OccupancyGrid((10, 10), 1.0, prior=0.2, outside_prior=outside_prior)
    before = grid.copy()
    sensor = ism.lidar(n_rays=16, max_range_m=30.0)
    assert update_scan(grid, pose, sensor.angles(), np.full(16, 5.0), sensor) == 0.0
    assert grid == before


def test_huge_ranges_do_not_crash():
    grid = OccupancyGrid((10, 10), 1.0, prior=0.2)
    assert len(traverse_ray(grid, 0.5, 0.5, 0.3, 1e19)) == len(traverse_ray(grid, 0.5, 0.5, 0.3, 100.0))
    far = ism.BeamModel(z_min_m=0.0, z_max_m=1e300, n_rays=1)
    update_scan(grid, (0.5, 0.5, 0.3), [0.0], [5.0], far)  # clipped to the grid: fine
    grid.outside_prior = 0.2
    with pytest.raises(ValueError, match="z_max_m / grid.resolution_m"):
        update_scan(grid, (0.5, 0.5, 0.3), [0.0], [5.0], far)
    grid.outside_prior = float("nan")
    with pytest.raises(ValueError, match="outside_prior"):
        update_scan(grid, (0.5, 0.5, 0.3), [0.0], [5.0], SENSOR)


def test_failing_kernel_drops_the_scratch_arrays(monkeypatch):
    import ism.exact as exact_module

    grid = OccupancyGrid((10, 10), 0.1, prior=0.3)
    sensor = ism.lidar(n_rays=8, max_range_m=1.0)
    args = ((0.5, 0.5, 0.0), sensor.angles(), np.full(8, 0.7), sensor)
    update_scan(grid, *args)
    assert grid._work

    def broken(*a):
        a[-4][:] = 7.0  # dirty the ratio scratch array, then fail
        raise RuntimeError("kernel failed")

    monkeypatch.setattr(exact_module, "exact_scan", broken)
    with pytest.raises(RuntimeError):
        update_scan(grid, *args)
    assert grid._work is None
    monkeypatch.undo()
    fresh = OccupancyGrid((10, 10), 0.1, prior=0.3)
    update_scan(fresh, *args)
    twin = fresh.copy()
    update_scan(grid, *args)
    update_scan(twin, *args)
    assert grid == twin
