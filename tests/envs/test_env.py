"""ActiveMappingEnv: reward accounting, metrics against NumPy, termination, options, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from envs import ActiveMappingEnv, GridMap, rooms_map
from envs.core.episodes import decode_actions
from envs.robot import disk_fits
from ism import lidar


def run(env: ActiveMappingEnv, n: int, seed: int = 0, actions=None):
    env.action_space.seed(seed)
    obs, info = env.reset(seed=seed)
    rewards, infos = [], [info]
    for k in range(n):
        a = env.action_space.sample() if actions is None else actions[k % len(actions)]
        obs, r, terminated, truncated, info = env.step(a)
        rewards.append(r)
        infos.append(info)
        if terminated or truncated:
            break
    return rewards, infos


@pytest.mark.parametrize("method", ["exact", "sequential", "logodds", "approx"])
def test_rewards_sum_to_the_entropy_removed_less_the_penalties(method):
    env = ActiveMappingEnv(ism=method, reward_scale=0.02, collision_penalty=0.3)
    rewards, infos = run(env, 150, seed=1)
    removed = infos[0]["entropy_bits"] - env.grid.entropy()
    assert infos[-1]["collisions"] > 0  # random actions bump into walls
    expect = 0.02 * removed - 0.3 * infos[-1]["collisions"]
    assert sum(rewards) == pytest.approx(expect, rel=1e-9, abs=1e-9)
    assert infos[-1]["entropy_bits"] == pytest.approx(env.grid.entropy(), rel=1e-9)
    step_removed = [i["entropy_removed_bits"] for i in infos[1:]]
    assert sum(step_removed) == pytest.approx(removed, rel=1e-9)


def test_info_metrics_equal_a_numpy_computation():
    env = ActiveMappingEnv()
    _, infos = run(env, 40, seed=2)
    info = infos[-1]
    p, truth, region = env.grid.prob, env.map.occupied, env.region.region
    h = -(p * np.log2(p) + (1 - p) * np.log2(1 - p))
    assert info["region_entropy_bits"] == pytest.approx(h[region].sum(), rel=1e-12)
    assert info["brier"] == pytest.approx(np.mean((p[region] - truth[region]) ** 2), rel=1e-12)
    obs = region & env.observed
    loss = -np.where(truth, np.log2(p), np.log2(1 - p))[obs].mean()
    assert info["log_loss_bits"] == pytest.approx(loss, rel=1e-12)
    free = env.region.free
    assert info["coverage"] == pytest.approx(np.mean(p[free] < env.config.free_threshold), rel=1e-12)


def noise_free(**kw):
    return lidar(n_rays=90, max_range_m=3.0, w_hit=1.0, w_max=0.0, q_max=1.0, sigma_a_m=1e-3, **kw)


def test_coverage_free_entropy_and_path_are_monotone_with_a_noise_free_sensor():
    # A noise-free sensor only gives evidence that a free cell is free unless the cell touches an
    # obstacle (a ray that clips its corner just before the wall cannot tell the two apart). So
    # the probability of every free cell away from walls falls, and so does their entropy
    # (p < 0.5); coverage rises. The whole map's entropy need not fall: a wall cell first hit
    # rises from 0.1 towards 0.5.
    env = ActiveMappingEnv(sensor=noise_free())
    env.reset(seed=3)
    free = env.region.free & ~ndimage.binary_dilation(env.map.occupied, np.ones((3, 3), bool))
    cov, path, coll, free_h = [], [], [], []
    for k in range(200):
        *_, terminated, truncated, info = env.step([0, 0, 1, 0, 0, 0, 2, 0][k % 8])
        p = env.grid.prob[free]
        free_h.append(float(-(p * np.log2(p) + (1 - p) * np.log2(1 - p)).sum()))
        cov.append(info["coverage"])
        path.append(info["path_length_m"])
        coll.append(info["collisions"])
        if terminated or truncated:
            break
    assert np.all(np.diff(cov) >= 0) and cov[-1] > cov[0]
    assert np.all(np.diff(free_h) <= 1e-9) and free_h[-1] < free_h[0]
    assert np.all(np.diff(path) >= 0) and np.all(np.diff(coll) >= 0)


def test_the_robot_never_enters_an_obstacle_during_episodes():
    for continuous in (False, True):
        env = ActiveMappingEnv(continuous=continuous, map_source="maze")
        env.action_space.seed(4)
        env.reset(seed=4)
        for _ in range(300):
            before = env.pose
            *_, info = env.step(env.action_space.sample())
            assert disk_fits(env.map, env.pose[0], env.pose[1], env.config.robot_radius_m)
            if info["collided"]:
                assert env.pose == before


def test_termination_at_the_coverage_goal_and_truncation_at_max_steps():
    env = ActiveMappingEnv(coverage_goal=0.05)
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(1)
    assert terminated and not truncated and info["coverage"] >= 0.05
    env = ActiveMappingEnv(max_steps=7)
    env.reset(seed=0)
    flags = [env.step(1)[2:4] for _ in range(7)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])


def test_the_entropy_goal_terminates():
    env = ActiveMappingEnv(entropy_goal_fraction=0.999, coverage_goal=1.0)
    env.reset(seed=0)
    assert env.step(1)[2]


def test_the_observation_is_a_fresh_copy_and_documented():
    env = ActiveMappingEnv()
    obs, _ = env.reset(seed=0)
    obs["map"][:] = 0.5
    assert not np.shares_memory(obs["map"], env.grid.prob)
    assert env.grid.prob.min() < 0.5
    x, y, c, s = obs["pose"]
    assert (x, y) == pytest.approx(env.pose[:2], abs=1e-6) and math.atan2(s, c) == pytest.approx(env.pose[2], abs=1e-6)


def test_reset_options_fix_the_map_and_the_start():
    env = ActiveMappingEnv()
    m = rooms_map(np.random.default_rng(99))
    _, info = env.reset(seed=0, options={"map": m, "start_pose": (1.0, 1.0, 0.5)})
    assert env.map is m and env.pose == (1.0, 1.0, 0.5)
    with pytest.raises(ValueError, match="into an obstacle"):
        env.reset(options={"map": m, "start_pose": (0.05, 0.05, 0.0)})
    with pytest.raises(ValueError, match="must have shape"):
        env.reset(options={"map": GridMap(np.zeros((10, 10), bool), 0.1)})


def test_a_fixed_map_with_its_own_start_uses_that_start():
    m = rooms_map(np.random.default_rng(1))
    m = GridMap(m.occupied, m.resolution_m, start_pose=(1.05, 1.05, 0.0))
    env = ActiveMappingEnv(map_source=m)
    env.reset(seed=3)
    assert env.pose[:2] == (1.05, 1.05)


def test_a_separate_simulation_sensor_is_used():
    sim = lidar(n_rays=90, max_range_m=3.0, sigma_a_m=0.2)
    a, b = ActiveMappingEnv(), ActiveMappingEnv(sim_sensor=sim)
    a.reset(seed=5)
    b.reset(seed=5)
    assert a.config.sim is a.config.sensor and b.config.sim is sim
    assert not np.array_equal(a.readings_m, b.readings_m)


@pytest.mark.parametrize(
    ("settings", "error", "match"),
    [
        ({"prior": 1.0}, ValueError, "prior"),
        ({"free_threshold": 0.2}, ValueError, "free_threshold must be below prior"),
        ({"ism": "magic"}, ValueError, "ism must be one of"),
        ({"sensor": "sonar"}, ValueError, "sensor must be"),
        ({"map_source": "cave"}, ValueError, "map_source"),
        ({"robot_radius_m": -1.0}, ValueError, "robot_radius_m"),
        ({"max_steps": 0}, ValueError, "max_steps"),
        ({"v_min_mps": 1.0, "v_max_mps": 0.5}, ValueError, "v_max_mps"),
        ({"map_kwargs": [1]}, TypeError, "map_kwargs"),
        ({"map_dir": "/nonexistent/folder"}, ValueError, "map_dir"),
    ],
)
def test_bad_settings_are_rejected_with_the_parameter_named(settings, error, match):
    with pytest.raises(error, match=match):
        ActiveMappingEnv(**settings)


def test_bad_actions_are_rejected_and_leave_the_state_alone():
    env = ActiveMappingEnv()
    obs, _ = env.reset(seed=0)
    for action in (3, -1, 1.0, True, "0"):
        with pytest.raises((ValueError, TypeError), match="action"):
            env.step(action)
    assert env.steps == 0 and np.array_equal(env._obs()["map"], obs["map"])
    cont = ActiveMappingEnv(continuous=True)
    cont.reset(seed=0)
    for action in ([0.0], [np.nan, 0.0], [1.5, 0.0]):
        with pytest.raises(ValueError, match="action"):
            cont.step(action)
    cont.step(np.array([1.0, -1.0], dtype=np.float64))  # the bounds themselves are fine
    with pytest.raises(RuntimeError, match="reset"):
        ActiveMappingEnv().step(0)


def test_continuous_actions_follow_the_documented_velocities():
    env = ActiveMappingEnv(continuous=True, v_min_mps=-0.2, v_max_mps=0.4, omega_max_radps=1.0, dt_s=0.5)

    def motion(action):
        distance, turn = decode_actions(env.config, np.array([action]), 1)
        return float(distance[0]), float(turn[0])

    assert motion([-1.0, 0.0]) == pytest.approx((-0.1, 0.0))
    assert motion([1.0, 1.0]) == pytest.approx((0.2, 0.5))
    assert motion([0.0, -0.5]) == pytest.approx((0.05, -0.25))


def test_reset_options_are_checked_and_a_rejected_reset_changes_nothing():
    env = ActiveMappingEnv()
    env.reset(seed=1)
    env.step(0)
    state = env.np_random.bit_generator.state
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(seed=5, options={"mapp": 1})
    with pytest.raises(ValueError, match="map folder"):
        env.reset(options={"map_index": 0})
    shifted = GridMap(env.map.occupied, env.map.resolution_m, origin_m=(100.0, 100.0))
    with pytest.raises(ValueError, match="origin"):
        env.reset(options={"map": shifted})
    with pytest.raises(ValueError, match="into an obstacle"):
        env.reset(seed=5, options={"start_pose": (0.05, 0.05, 0.0)})
    assert env.np_random.bit_generator.state == state and env.steps == 1
    env.step(0)  # the episode goes on


def test_bad_ism_options_fail_at_construction():
    with pytest.raises(TypeError, match="ism_options"):
        ActiveMappingEnv(ism="logodds", ism_options={"p_hitt": 0.7})
    with pytest.raises(ValueError, match="ism_options"):
        ActiveMappingEnv(ism="logodds", ism_options={"p_hit": 1.5})
    ActiveMappingEnv(ism="logodds", ism_options={"p_hit": 0.8})


def test_a_full_start_pose_keeps_its_heading_and_a_place_gets_a_drawn_one():
    paper = ActiveMappingEnv(map_source="paper", sensor="kinect")
    paper.reset(seed=0)
    assert paper.pose == pytest.approx((2.5, 2.5, math.pi / 4))
    m = rooms_map(np.random.default_rng(1))
    place = GridMap(m.occupied, m.resolution_m, start_pose=(1.05, 1.05))
    env = ActiveMappingEnv(map_source=place)
    headings = {env.reset(seed=s)[0]["pose"][2].item() for s in range(3)}
    assert env.pose[:2] == (1.05, 1.05) and len(headings) == 3


def test_two_human_viewers_can_live_side_by_side(monkeypatch):
    import matplotlib.pyplot as plt

    monkeypatch.setenv("MPLBACKEND", "Agg")
    a, b = ActiveMappingEnv(render_mode="human"), ActiveMappingEnv(render_mode="human")
    a.reset(seed=0)
    b.reset(seed=1)
    a.step(0)
    b.step(0)
    fig_a, fig_b = a._viewer.fig, b._viewer.fig
    assert fig_a is not fig_b and plt.fignum_exists(fig_a.number) and plt.fignum_exists(fig_b.number)
    # Each window shows its own env's belief: the two episodes have different maps.
    shown_a, shown_b = a._viewer.image.get_array(), b._viewer.image.get_array()
    assert shown_a.shape == shown_b.shape and not np.array_equal(shown_a, shown_b)
    a.close()
    assert not plt.fignum_exists(fig_a.number) and plt.fignum_exists(fig_b.number)  # closing one keeps the other
    b.close()
    assert not plt.fignum_exists(fig_b.number)


def test_simulate_with_a_noiseless_sensor_reads_the_true_ranges_and_keeps_the_mapping_sensor():
    from ism import OccupancyGrid
    from ism.raycast import cast_ranges

    env = ActiveMappingEnv()
    env.reset(seed=5)
    mapping = env.config.sensor
    clean = env.config.sim.noiseless()
    env.simulate_with(clean)
    assert env.config.sim is clean and env.config.sensor == mapping
    grid = OccupancyGrid(env.map.shape, env.resolution_m, env.origin_m)
    for k in range(12):
        env.step([0, 0, 1][k % 3])
        truth = cast_ranges(env.map.occupied, grid, env.pose, env.angles_rad, clean.z_max_m)
        inside = np.isfinite(truth) & (truth >= clean.z_min_m)
        assert inside.any() and not inside.all()
        np.testing.assert_allclose(env.readings_m[inside], truth[inside], rtol=0, atol=1e-7)
        assert np.all(env.readings_m[~inside] == clean.z_max_m)  # a max reading, never a dropped one
    env.reset(seed=5)
    assert env.config.sim is clean  # kept over a reset
    # the check above tells the two apart: the default sensor's readings of the same scan are off
    noisy = ActiveMappingEnv()
    noisy.reset(seed=5)
    truth = cast_ranges(noisy.map.occupied, grid, noisy.pose, noisy.angles_rad, clean.z_max_m)
    inside = np.isfinite(truth) & (truth >= clean.z_min_m)
    assert np.abs(noisy.readings_m[inside] - truth[inside]).max() > 1e-3


def test_simulate_with_refuses_a_sensor_of_other_rays():
    env = ActiveMappingEnv()
    env.reset(seed=0)
    before = env.config
    with pytest.raises(ValueError, match="n_rays, fov_rad, z_max_m"):
        env.simulate_with(lidar(n_rays=45, max_range_m=3.0))
    with pytest.raises(TypeError, match="sensor must be an ism.BeamModel"):
        env.simulate_with("lidar")  # type: ignore[arg-type]
    assert env.config is before
