"""Expected information gain: closed-form outcome masses, exact gain against brute force, banded within its bound."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

import ism
from ism.gain import ray_gain, scan_gain, scan_gains
from ism.oracles.bruteforce import ray_gain_bruteforce
from ism.raycast import traverse_ray

SENSORS = {
    "lidar": ism.lidar(max_range_m=1.0),
    "no_floor": ism.lidar(max_range_m=1.0, w_hit=1.0),  # every return from a hit is Gaussian
    "kinect": ism.kinect(max_range_m=1.3),
    "short": ism.lidar(max_range_m=1.0, w_short=0.1, lambda_short_per_m=2.0),
    # sigma(d) = 1 cm + 5 cm per m + 2 cm per m^2: all three terms matter within the metre
    "range_noise": ism.lidar(max_range_m=1.0, sigma_a_m=0.01, sigma_linear=0.05, sigma_b_per_m=0.02),
}


def random_ray(rng: np.random.Generator, sensor: ism.BeamModel, n: int, mixed: bool):
    """Cell boundaries drawn in [0, z_max], the first cell starting within the blind zone or just after;
    with ``mixed`` some cells end before the next one starts (a ray that skips a sliver)."""
    bounds = np.sort(np.concatenate([[rng.uniform(0.0, 0.15)], rng.uniform(0.15, sensor.z_max_m, n)]))
    entry, exit_ = bounds[:-1], bounds[1:].copy()
    prior = rng.uniform(0.01, 0.99, n) if mixed else np.full(n, 0.1)
    if mixed:
        exit_[:-1] -= rng.choice([0.0, 0.3], n - 1) * (exit_[:-1] - entry[:-1])
    return prior, entry, exit_


@pytest.mark.parametrize("name", sorted(SENSORS))
def test_return_probability_is_the_integrated_density(name):
    sensor = SENSORS[name]
    for d in (0.05, sensor.z_min_m, 0.35, 0.6, 0.99 * sensor.z_max_m, math.inf):
        for lo, hi in ((0.0, 0.3), (0.3, 0.36), (0.55, 0.65), (0.2, 5.0)):
            a, b = max(lo, sensor.z_min_m), min(hi, sensor.z_max_m)
            inner = [d] if a < d < b else None
            density = lambda z, d=d: float(sensor.pdf(z, d))
            want = quad(density, a, b, points=inner, limit=200, epsabs=1e-15)[0] if b > a else 0.0
            assert sensor.return_probability(lo, hi, d) == pytest.approx(want, rel=1e-9, abs=1e-15)


@pytest.mark.parametrize("name", sorted(SENSORS))
def test_outcomes_of_every_hit_sum_to_one(name):
    sensor = SENSORS[name]
    edges = np.linspace(sensor.z_min_m, sensor.z_max_m, 23)
    for d in (0.0, 0.2, 0.5, 0.77, math.inf):
        total = sum(sensor.return_probability(lo, hi, d) for lo, hi in zip(edges[:-1], edges[1:]))
        total += float(sensor.pdf(math.inf, d))
        assert total == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("name", sorted(SENSORS))
@pytest.mark.parametrize("mixed", [False, True])
def test_exact_gain_equals_brute_force(name, mixed):
    sensor = SENSORS[name]
    rng = np.random.default_rng(7 + mixed)
    for n in (1, 3, 6, 9):
        prior, entry, exit_ = random_ray(rng, sensor, n, mixed)
        want = ray_gain_bruteforce(prior, entry, exit_, sensor)
        got = ray_gain(prior, entry, exit_, sensor, "exact")
        assert got.bound_bits == 0.0
        assert got.bits == pytest.approx(want, rel=1e-10, abs=1e-13)
        assert got.bits >= -1e-12


@pytest.mark.parametrize("name", ["lidar", "kinect", "no_floor", "range_noise"])
@pytest.mark.parametrize("mixed", [False, True])
def test_banded_gain_stays_within_its_bound(name, mixed):
    sensor = SENSORS[name]
    rng = np.random.default_rng(11 + mixed)
    tight = 0
    for n in (2, 8, 20, 40):
        for _ in range(5):
            prior, entry, exit_ = random_ray(rng, sensor, n, mixed)
            exact = ray_gain(prior, entry, exit_, sensor, "exact").bits
            banded = ray_gain(prior, entry, exit_, sensor, "banded")
            assert abs(banded.bits - exact) <= banded.bound_bits + 1e-12 * max(exact, 1.0)
            tight += banded.bound_bits <= 0.01 * max(exact, 1e-3)
    assert tight >= 10  # the bound is not vacuous: most rays are within 1 %


def test_banded_matches_exact_on_a_mapped_room():
    import gymnasium as gym

    import envs  # noqa: F401

    env = gym.make("exactmap/Explore-v0")
    env.reset(seed=3)
    for action in [0] * 6 + [1] * 3 + [0] * 6:
        env.step(action)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    free = np.argwhere(u.grid.prob < 0.05)
    cells = free[rng.choice(len(free), 12, replace=False)]
    x, y = u.grid.cell_to_world(cells[:, 0], cells[:, 1])
    poses = np.stack([x, y, rng.uniform(-np.pi, np.pi, len(cells))], axis=1)
    exact, zero = scan_gains(u.grid, poses, u.angles_rad, u.config.sensor, "exact")
    banded, bound = scan_gains(u.grid, poses, u.angles_rad, u.config.sensor, "banded")
    assert np.all(zero == 0.0) and np.all(exact > 0.0)
    assert np.all(np.abs(banded - exact) <= bound + 1e-9 * exact)
    assert np.all(bound <= 0.01 * exact)


def test_scan_gain_is_the_sum_of_its_rays():
    grid = ism.OccupancyGrid((20, 20), 0.1, prior=0.1)
    grid.prob[5:8, 12] = 0.9
    sensor = ism.lidar(n_rays=8, max_range_m=1.0)
    pose = (0.95, 0.75, 0.3)
    total = 0.0
    for a in sensor.angles():
        rc = traverse_ray(grid, pose[0], pose[1], pose[2] + a, sensor.z_max_m)
        prior = grid.prob[rc.rows, rc.cols]
        total += ray_gain(prior, rc.entry_m, rc.exit_m, sensor, "exact").bits
    assert scan_gain(grid, pose, sensor.angles(), sensor, "exact").bits == pytest.approx(total, rel=1e-12)


def test_a_known_map_has_almost_nothing_to_gain():
    grid = ism.OccupancyGrid((20, 20), 0.1, prior=0.1)
    sensor = ism.lidar(n_rays=16, max_range_m=1.0)
    fresh = scan_gain(grid, (1.0, 1.0, 0.0), sensor.angles(), sensor, "exact").bits
    grid.prob[:] = grid.p_min
    known = scan_gain(grid, (1.0, 1.0, 0.0), sensor.angles(), sensor, "exact").bits
    assert 0.0 <= known < 0.01 * fresh  # the gain cannot exceed the entropy that is left (0.0015 bits a cell)


def test_bad_input_is_rejected():
    sensor = SENSORS["lidar"]
    with pytest.raises(ValueError, match="method must be one of"):
        ray_gain([0.1], [0.2], [0.3], sensor, "fast")
    with pytest.raises(ValueError, match="w_short == 0"):
        ray_gain([0.1], [0.2], [0.3], SENSORS["short"], "banded")
    with pytest.raises(ValueError, match="cells must follow each other"):
        ray_gain([0.1, 0.1], [0.5, 0.2], [0.6, 0.3], sensor)
    with pytest.raises(ValueError, match="cells must follow each other"):
        ray_gain([0.1, 0.1], [0.2, 0.3], [0.4, 0.5], sensor)  # overlapping cells
    with pytest.raises(ValueError, match="prior must hold probabilities"):
        ray_gain([1.5], [0.2], [0.3], sensor)
    grid = ism.OccupancyGrid((4, 4), 0.1, prior=0.1)
    with pytest.raises(ValueError, match=r"poses must be a finite \(N, 3\)"):
        scan_gains(grid, [[0.1, 0.2]], [0.0], sensor)
    with pytest.raises(TypeError, match="grid must be an ism.OccupancyGrid"):
        scan_gains(np.zeros((4, 4)), [[0.1, 0.2, 0.0]], [0.0], sensor)
    with pytest.raises(ValueError, match="first_hit_m must be"):
        sensor.return_probability(0.2, 0.3, -1.0)
