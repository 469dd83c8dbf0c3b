"""The 3-D envs: Gymnasium's checker, seeding, the reward as the entropy removed, the body's
collisions against brute force, coverage of the region, both platforms' actions, bad settings."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs
import ism
from envs.explore3d import body_hits

SMALL = {"world_kwargs": {"shape": (32, 32)}, "max_steps": 30}


@pytest.mark.parametrize("env_id", envs.ENV3D_IDS)
@pytest.mark.parametrize("continuous", [False, True])
def test_gymnasiums_checker_passes(env_id, continuous):
    env = gym.make(env_id, continuous=continuous, **SMALL)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space["map"].dtype == np.float32 and env.observation_space["map"].shape[1:] == (32, 32)


def test_seeded_episodes_repeat_and_the_reward_is_the_entropy_removed():
    def run(seed):
        env = gym.make("exactmap/Explore3D-v0", **SMALL).unwrapped
        obs, _ = env.reset(seed=seed)
        out = [obs["map"].copy()]
        rng = np.random.default_rng(0)
        for _ in range(15):
            before = env.grid.entropy()
            obs, reward, _, _, info = env.step(int(rng.integers(5)))
            removed = before - env.grid.entropy()
            assert info["entropy_removed_bits"] == pytest.approx(removed, abs=1e-6)
            penalty = env.config.collision_penalty if info["collided"] else 0.0
            assert reward == pytest.approx(env.config.reward_scale * removed - penalty, abs=1e-8)
            np.testing.assert_array_equal(obs["map"], env.grid.prob.astype(np.float32))
            out.append(obs["map"].copy())
        return out

    a, b = run(3), run(3)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[-1], run(4)[-1])


def brute_hits(occ, res, x, y, z_lo, z_hi, radius, sphere):
    layers, rows, cols = occ.shape
    top, bottom = (z_lo + radius, z_lo - radius) if sphere else (z_hi, z_lo)
    if x - radius < 0 or y - radius < 0 or bottom < 0 or x + radius > cols * res or y + radius > rows * res:
        return True
    if top > layers * res:
        return True
    for k, r, c in np.argwhere(occ):
        dx = max(c * res - x, 0.0, x - (c + 1) * res)
        dy = max(r * res - y, 0.0, y - (r + 1) * res)
        if sphere:
            dz = max(k * res - z_lo, 0.0, z_lo - (k + 1) * res)
            if dx * dx + dy * dy + dz * dz < radius * radius:
                return True
        elif k * res < z_hi and (k + 1) * res > z_lo and dx * dx + dy * dy < radius * radius:
            return True
    return False


@pytest.mark.parametrize("sphere", [False, True])
def test_the_body_collides_as_brute_force_says(sphere):
    rng = np.random.default_rng(1)
    occ = rng.random((8, 10, 12)) < 0.03
    for _ in range(400):
        x, y, z = rng.uniform(0.0, 1.2), rng.uniform(0.0, 1.0), rng.uniform(0.0, 0.8)
        radius = rng.uniform(0.05, 0.3)
        z_hi = z + rng.uniform(0.1, 0.4)
        got = body_hits(occ, np.zeros(3), 0.1, x, y, z, z_hi, radius, sphere)
        assert got == brute_hits(occ, 0.1, x, y, z, z_hi, radius, sphere)


def corridor_world(tmp_path):
    occ = np.zeros((12, 10, 30), dtype=bool)
    occ[0] = occ[-1] = True
    occ[:, [0, -1], :] = True
    occ[:, :, [0, -1]] = True
    occ[:, :, 20] = True  # a wall across the corridor at x in [2.0, 2.1)
    path = tmp_path / "corridor.npz"
    np.savez(path, occupied=occ, resolution_m=0.1)
    return path


def test_a_wall_ahead_stops_the_robot_and_each_blocked_move_is_a_collision(tmp_path):
    env = gym.make("exactmap/Explore3D-v0", world_path=str(corridor_world(tmp_path)), max_steps=60).unwrapped
    env.reset(seed=0)
    env.pose[:] = (0.5, 0.5, env.pose[2], 0.0, 0.0)  # facing +x, the wall 1.5 m ahead
    collisions = 0
    for _ in range(12):
        before = env.pose.copy()
        _, reward, _, _, info = env.step(0)
        if info["collided"]:
            collisions += 1
            np.testing.assert_array_equal(env.pose, before)
            assert (
                reward <= env.config.reward_scale * info["entropy_removed_bits"] - env.config.collision_penalty + 1e-12
            )
    assert collisions > 0 and env.collisions == collisions
    assert env.pose[0] + env.config.robot_radius_m <= 2.0 + 1e-9  # never into the wall


def test_the_platforms_actions_tilt_the_camera_and_lift_the_drone(tmp_path):
    ground = gym.make("exactmap/Explore3D-v0", **SMALL).unwrapped
    ground.reset(seed=1)
    for _ in range(10):
        ground.step(3)  # tilt up, to its limit
    assert ground.pose[4] == pytest.approx(-ground.config.max_tilt_rad)
    drone = gym.make("exactmap/ExploreDrone-v0", world_path=str(corridor_world(tmp_path)), drone_start_height_m=0.4)
    drone = drone.unwrapped
    drone.reset(seed=1)
    z = drone.pose[2]
    drone.step(3)
    assert drone.pose[2] == pytest.approx(z + drone.config.climb_m)
    drone.step(4)
    assert drone.pose[2] == pytest.approx(z)
    for _ in range(20):
        drone.step(3)
    assert drone.pose[2] + drone.config.robot_radius_m <= 1.1 + 1e-9  # under the ceiling (layer 11)


def test_coverage_grows_over_the_region_and_ends_the_episode_at_its_goal():
    env = gym.make("exactmap/Explore3D-v0", **{**SMALL, "coverage_goal": 0.2}).unwrapped
    _, info = env.reset(seed=2)
    region = env.region
    assert info["region_voxels"] == int(region.sum()) and 0.0 < info["coverage"] < 0.2
    coverage, terminated, steps = info["coverage"], False, 0
    while not terminated and steps < 200:
        _, _, terminated, truncated, info = env.step(1)  # turn on the spot
        assert info["coverage"] >= coverage
        coverage = info["coverage"]
        steps += 1
        if truncated:
            env.reset(seed=2)
            coverage = 0.0
    covered = env.observed.reshape(region.shape) & region
    assert coverage == pytest.approx(covered.sum() / region.sum())


@pytest.mark.parametrize("method", sorted(ism.METHODS3D))
def test_each_image_is_the_public_cast_sample_and_update_bit_for_bit(method):
    """The env's one-call image kernel (envs.step3d) against the public functions, step by step:
    the same readings from the same stream and the same belief, to the last bit."""
    env = gym.make("exactmap/Explore3D-v0", method=method, **SMALL).unwrapped
    env.reset(seed=7)
    twin, rng = env.grid.copy(), np.random.default_rng(0)
    stream = np.random.Generator(np.random.PCG64())
    for _ in range(12):
        stream.bit_generator.state = env.np_random.bit_generator.state
        info = env.step(int(rng.integers(5)))[-1]
        x, y, z, yaw, pitch = env.pose
        directions = env.camera.directions((x, y, z, 0.0, pitch, yaw))
        first = ism.cast_ranges3d(env.world.occupied, twin, (x, y, z), directions, env.camera.beam.z_max_m)
        readings = env.camera.beam.sample(first, stream)
        change = ism.update_scan3d(twin, (x, y, z), directions, readings, env.camera.beam, method)
        assert np.array_equal(twin.prob, env.grid.prob)
        assert env.np_random.bit_generator.state == stream.bit_generator.state
        assert info["entropy_removed_bits"] == -change


def test_make_vec_batches_the_3d_envs():
    vec = gym.make_vec("exactmap/ExploreDrone-v0", num_envs=2, **SMALL)
    obs, _ = vec.reset(seed=0)
    assert obs["map"].shape[0] == 2
    obs, reward, *_ = vec.step(np.array([0, 1]))
    assert reward.shape == (2,) and np.all(np.isfinite(reward))
    vec.close()


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"platform": "boat"}, "platform must be one of"),
        ({"camera_height_m": 0.7}, "camera_height_m must be below"),
        ({"method": "nope"}, "method must be one of"),
        ({"max_steps": 0}, "max_steps"),
        ({"step_m": math.nan}, "step_m"),
    ],
)
def test_bad_settings_are_refused_by_name(settings, message):
    with pytest.raises(ValueError, match=message):
        gym.make("exactmap/Explore3D-v0", **settings)


def test_bad_actions_and_options_are_refused():
    env = gym.make("exactmap/Explore3D-v0", **SMALL).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be an integer"):
        env.step(7)
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"map_index": 1})
    cont = gym.make("exactmap/Explore3D-v0", continuous=True, **SMALL).unwrapped
    cont.reset(seed=0)
    with pytest.raises(ValueError, match="three finite numbers"):
        cont.step(np.array([0.0, math.nan, 0.0]))


def test_a_frame_is_the_maps_views_with_the_path():
    env = gym.make("exactmap/Explore3D-v0", render_mode="rgb_array", **SMALL)
    env.reset(seed=0)
    for action in (0, 1, 0):
        env.step(action)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and (frame == (225, 0, 170)).all(axis=-1).any()


def test_the_region_metrics_kept_step_by_step_are_the_sums_over_the_whole_map():
    env = gym.make("exactmap/Explore3D-v0", **SMALL).unwrapped
    _, info = env.reset(seed=5)
    rng = np.random.default_rng(5)
    for _ in range(25):
        _, _, _, _, info = env.step(int(rng.integers(5)))
    p, truth, region = env.grid.prob.reshape(-1), env.world.occupied.reshape(-1), env.region.reshape(-1)
    entropy = -(p * np.log2(p) + (1 - p) * np.log2(1 - p))
    assert info["region_entropy_bits"] == pytest.approx(entropy[region].sum(), rel=1e-9)
    assert info["brier"] == pytest.approx(((p - truth) ** 2)[region].mean(), rel=1e-9)
    seen = region & env.observed
    assert info["log_loss_bits"] == pytest.approx((-np.log2(np.where(truth, p, 1 - p)))[seen].mean(), rel=1e-9)
