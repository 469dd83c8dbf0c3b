"""Every registered id: both checkers, random steps, determinism, copying, rendering."""

from __future__ import annotations

import copy
import importlib
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import envs

IDS = sorted(envs.ENV_IDS)

# SB3 assumes a 3-D Box is a uint8 image. The "map" is a calibrated probability map on purpose
# (float32 in [0, 1]); SB3 policies take it with normalize_images=False, or the uint8
# EgocentricCrop wrapper. These two messages say exactly that, and nothing else may appear.
ALLOWED = ("observation map is an image but its `dtype` is (float32)", "map is an image but the upper and lower bounds")


def make(env_id: str, dungeon_dir, **kwargs) -> gym.Env:
    if env_id.endswith("ExploreFolder-v0"):
        kwargs["map_dir"] = str(dungeon_dir)
    return gym.make(env_id, **kwargs)


@pytest.fixture
def maps_for(request):
    """The DungeonMaps folder for the folder id (skipping without it), None for the others."""
    if request.node.callspec.params["env_id"].endswith("ExploreFolder-v0"):
        return request.getfixturevalue("dungeon_dir")
    return None


def test_every_variant_is_registered():
    names = {i.split("/")[1] for i in IDS}
    assert {"Explore-v0", "ExploreKinect-v0", "ExploreContinuous-v0", "PaperScenario-v0", "ExploreFolder-v0"} <= names
    assert all(i.startswith("exactmap/") for i in IDS)


@pytest.mark.parametrize("env_id", IDS)
def test_checkers_pass_with_only_the_allowed_warnings(env_id, maps_for):
    env = make(env_id, maps_for, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
        sb3_check_env(env.unwrapped, warn=True)
    unexpected = [str(w.message) for w in caught if not any(a in str(w.message) for a in ALLOWED)]
    assert unexpected == []
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_random_steps_keep_the_map_a_probability_map(env_id, maps_for):
    env = make(env_id, maps_for)
    env.action_space.seed(3)
    obs, info = env.reset(seed=3)
    lo, hi = env.unwrapped.config.p_min, env.unwrapped.config.p_max
    for _ in range(500):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        m = obs["map"]
        assert m.dtype == np.float32 and np.all(np.isfinite(m))
        assert m.min() >= np.float32(lo) and m.max() <= np.float32(hi)
        assert np.isfinite(reward) and np.all(np.isfinite(obs["pose"]))
        assert env.observation_space.contains(obs)
        assert 0.0 <= info["coverage"] <= 1.0 and 0.0 <= info["brier"] <= 1.0
        if terminated or truncated:
            obs, info = env.reset()


def rollout(env: gym.Env, seed: int, n: int) -> list:
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(n):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        out.append((obs, reward))
        if terminated or truncated:
            break
    return out


def same(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, tuple):
        return all(same(x, y) for x, y in zip(a, b, strict=True))
    return np.array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_and_actions_give_bit_identical_observations(env_id, maps_for):
    a = rollout(make(env_id, maps_for), 11, 60)
    b = rollout(make(env_id, maps_for), 11, 60)
    assert len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    c = rollout(make(env_id, maps_for), 12, 60)
    assert not all(same(x, y) for x, y in zip(a, c))


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_copy_continues_exactly_like_the_original(env_id, how, maps_for):
    env = make(env_id, maps_for)
    env.reset(seed=5)
    for _ in range(5):
        env.step(env.action_space.sample())
    twin = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    env.action_space.seed(9)
    actions = [env.action_space.sample() for _ in range(10)]
    for action in actions:
        assert same(env.step(action)[:4], twin.step(action)[:4])


@pytest.mark.parametrize("env_id", IDS)
def test_both_render_modes(env_id, maps_for, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    env = make(env_id, maps_for, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    rows, cols = env.unwrapped.map_shape
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[0] >= rows and frame.shape[1] >= 2 * cols  # the truth sits beside the belief
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 3  # belief greys, rays, robot
    human = make(env_id, maps_for, render_mode="human")
    human.reset(seed=0)
    assert human.render() is None
    human.step(human.action_space.sample())
    human.close()


def test_gym_make_with_the_module_prefix_and_a_second_import():
    env = gym.make("envs:exactmap/Explore-v0")
    assert isinstance(env.unwrapped, envs.ActiveMappingEnv)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # re-registration would warn
        importlib.reload(importlib.import_module("envs"))
        assert envs.register_envs() == envs.ENV_IDS


def test_the_folder_id_demands_a_folder():
    with pytest.raises(TypeError, match="map_dir"):
        gym.make("exactmap/ExploreFolder-v0")


def test_make_passes_settings_and_rejects_unknown_ones():
    env = gym.make("exactmap/Explore-v0", prior=0.2, ism="logodds")
    assert env.unwrapped.config.prior == 0.2 and env.unwrapped.config.ism == "logodds"
    with pytest.raises(TypeError, match="unknown env setting"):
        gym.make("exactmap/Explore-v0", priorr=0.2)
