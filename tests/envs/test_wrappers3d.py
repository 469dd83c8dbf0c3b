"""The 2.5-D crop of the 3-D envs: its centre pixel is the robot's column in each projection, the
trail and the pitch channels say what they say, both checkers pass, and SB3's PPO trains on it."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401
from envs.render3d import top_down
from envs.wrappers3d import Projection25D

SMALL = {"world_kwargs": {"shape": (32, 32)}, "max_steps": 40}


@pytest.mark.parametrize("env_id", ["exactmap/Explore3D-v0", "exactmap/ExploreDrone-v0"])
def test_the_centre_pixel_is_the_robots_column_and_the_channels_say_what_they_say(env_id):
    env = Projection25D(gym.make(env_id, **SMALL))
    obs, _ = env.reset(seed=1)
    for action in (0, 0, 1, 4):
        obs, *_ = env.step(action)
    base = env.unwrapped
    raw = base._obs()
    prior = float(np.float32(base.prior))
    x, y, z = base.pose[:3]
    row, col = (int(math.floor((v - o) / base.grid.resolution_m)) for v, o in zip((y, x), base.grid.origin_m[1::-1]))
    centre = env.size // 2
    whole = top_down(raw["map"], prior)
    assert obs[1, centre, centre] == round(float(np.float32(whole[row, col]) * np.float32(255.0)))
    assert obs[2, centre, centre] == 255  # the robot's cell is on its trail
    assert np.all(obs[3] == round(255.0 * (base.pose[4] + math.pi / 2) / math.pi))
    assert env.observation_space.contains(obs)


def test_both_checkers_pass_and_ppo_trains_on_the_crop():
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = Projection25D(gym.make("exactmap/Explore3D-v0", **SMALL))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium's note that a wrapped env is checked
        check_env(env, skip_render_check=True)
    sb3_check(env)
    model = PPO("CnnPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    action, _ = model.predict(env.reset(seed=0)[0])
    assert env.action_space.contains(int(action))


def test_bad_input_is_refused():
    with pytest.raises(TypeError, match="Explore3DEnv"):
        Projection25D(gym.make("exactmap/Explore-v0"))
    with pytest.raises(ValueError, match="at least 36"):
        Projection25D(gym.make("exactmap/Explore3D-v0", **SMALL), size=20)
