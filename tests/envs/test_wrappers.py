"""EgocentricCrop: geometry of the crop, the trail, and SB3 training on each documented pairing."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import envs  # noqa: F401  (registers the ids)
from envs import ActiveMappingEnv, EgocentricCrop, GridMap


def corridor_env() -> ActiveMappingEnv:
    occ = np.zeros((40, 40), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 30] = True  # a wall 1.0 m east of the start
    return ActiveMappingEnv(map_source=GridMap(occ, 0.1, start_pose=(2.05, 2.05, 0.0)))


def test_the_crop_turns_with_the_heading():
    env = EgocentricCrop(corridor_env(), size=40, rotate=True, trail=False)
    obs, _ = env.reset(seed=0, options={"start_pose": (2.05, 2.05, 0.0)})
    assert obs.shape == (1, 40, 40) and obs.dtype == np.uint8
    belief = env.unwrapped.grid.prob
    wall = round(255 * belief[20, 30])  # the wall cell 10 cells east of the robot's cell (20, 20)
    # Heading east: the wall is ahead, 10 rows above the robot's pixel (20, 20).
    assert obs[0, 20, 20] == round(255 * belief[20, 20])
    assert obs[0, 10, 20] == wall and wall > 128
    obs, _ = env.reset(seed=0, options={"start_pose": (2.05, 2.05, math.pi / 2)})
    # Heading north: the same wall is 10 columns to the right.
    assert obs[0, 20, 30] == round(255 * env.unwrapped.grid.prob[20, 30])


def test_without_rotation_north_is_up_and_outside_is_a_wall():
    env = EgocentricCrop(corridor_env(), size=100, rotate=False, trail=True, outside=1.0)
    obs, _ = env.reset(seed=0, options={"start_pose": (2.05, 2.05, 1.0)})
    belief = np.rint(env.unwrapped.grid.prob * 255).astype(np.uint8)
    # Map row r, column c lands at crop row 70 - r, column c + 30.
    np.testing.assert_array_equal(obs[0, 31:71, 30:70], belief[::-1])
    assert (obs[0, :31] == 255).all() and (obs[0, 71:] == 255).all() and (obs[0, :, :30] == 255).all()
    assert obs[1].sum() == 255 and obs[1, 50, 50] == 255  # the trail holds the start cell


def test_the_trail_grows_and_resets():
    env = EgocentricCrop(corridor_env(), size=48)
    env.reset(seed=0)
    for _ in range(4):
        obs, *_ = env.step(0)
    assert (obs[1] == 255).sum() >= 3
    obs, _ = env.reset(seed=0)
    assert (obs[1] == 255).sum() == 1


def test_bad_wrapper_arguments():
    with pytest.raises(ValueError, match="size must be >= 36"):
        EgocentricCrop(ActiveMappingEnv(), size=20)
    with pytest.raises(TypeError, match="Dict observation"):
        EgocentricCrop(gym.make("CartPole-v1"))


@pytest.mark.parametrize(("keep_pose", "overview"), [(False, 0), (True, 0), (False, 4)])
def test_sb3_checker_is_silent_on_the_wrapped_env(keep_pose, overview):
    import warnings

    env = EgocentricCrop(ActiveMappingEnv(), keep_pose=keep_pose, overview=overview)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(env, warn=True)
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize(
    ("wrap", "policy", "kwargs"),
    [
        (lambda e: EgocentricCrop(e), "CnnPolicy", {}),
        (lambda e: EgocentricCrop(e, overview=4), "CnnPolicy", {}),
        (lambda e: EgocentricCrop(e, keep_pose=True), "MultiInputPolicy", {}),
        (lambda e: e, "MultiInputPolicy", {"normalize_images": False}),
    ],
)
def test_each_documented_pairing_trains_with_ppo(wrap, policy, kwargs):
    env = wrap(gym.make("exactmap/Explore-v0"))
    model = PPO(policy, env, n_steps=32, batch_size=32, n_epochs=1, seed=0, policy_kwargs=kwargs, device="cpu")
    model.learn(64)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(int(action))
