"""The native batch of the 3-D envs: every slot is a single env bit for bit across autoresets,
bad actions change nothing, attributes and frames, a batch of one stays off numba's threads."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import envs
from envs.vector3d import Explore3DVectorEnv

SMALL = {"world_kwargs": {"shape": (32, 32)}, "max_steps": 12}
N = 3


@pytest.mark.parametrize("env_id", envs.ENV3D_IDS)
def test_make_vec_returns_the_native_batch_with_batched_spaces(env_id):
    venv = gym.make_vec(env_id, num_envs=N, **SMALL)
    assert isinstance(venv.unwrapped, Explore3DVectorEnv)
    single = gym.make(env_id, **SMALL)
    assert venv.single_observation_space == single.observation_space
    obs, _ = venv.reset(seed=0)
    assert obs["map"].shape == (N, *single.observation_space["map"].shape) and obs["map"].dtype == np.float32
    assert venv.observation_space.contains(obs)


def assert_info_equal(batch: dict, i: int, single: dict) -> None:
    for key, value in single.items():
        assert batch[key][i] == value, key
        assert batch[f"_{key}"][i]


@pytest.mark.parametrize(("env_id", "continuous"), [(envs.ENV3D_IDS[0], False), (envs.ENV3D_IDS[1], True)])
def test_every_slot_equals_a_single_env_across_autoresets(env_id, continuous):
    settings = dict(SMALL, continuous=continuous)
    venv = gym.make_vec(env_id, num_envs=N, **settings)
    singles = [gym.make(env_id, **settings) for _ in range(N)]
    obs, info = venv.reset(seed=11)
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=11 + i)
        assert np.array_equal(obs["map"][i], o["map"]) and np.array_equal(obs["pose"][i], o["pose"])
        assert_info_equal(info, i, inf)
    venv.action_space.seed(3)
    ends = 0
    for _ in range(30):
        actions = venv.action_space.sample()
        obs, rewards, terminated, truncated, info = venv.step(actions)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(actions[i])
            assert (rewards[i], terminated[i], truncated[i]) == (r, te, tr)
            if te or tr:
                ends += 1
                assert info["_final_obs"][i] and np.array_equal(info["final_obs"][i]["map"], o["map"])
                assert_info_equal(info["final_info"], i, inf)
                o, inf = env.reset()
            assert np.array_equal(obs["map"][i], o["map"]) and np.array_equal(obs["pose"][i], o["pose"])
            assert_info_equal(info, i, inf)
            assert np.array_equal(venv.unwrapped.envs[i].grid.prob, env.unwrapped.grid.prob)
    assert ends >= N  # every slot went through an autoreset
    streams = venv.get_attr("np_random")  # where the batch left each slot's stream
    assert [s.bit_generator.state for s in streams] == [e.unwrapped.np_random.bit_generator.state for e in singles]


def test_the_region_metrics_stay_the_sums_over_each_slots_map():
    venv = Explore3DVectorEnv(2, world_kwargs={"shape": (32, 32)}, max_steps=200)
    venv.reset(seed=4)
    venv.action_space.seed(4)
    for _ in range(40):
        _, _, _, _, info = venv.step(venv.action_space.sample())
    for i, env in enumerate(venv.envs):
        p, truth, region = env.grid.prob.reshape(-1), env.world.occupied.reshape(-1), env.region.reshape(-1)
        entropy = -(p * np.log2(p) + (1 - p) * np.log2(1 - p))
        assert info["region_entropy_bits"][i] == pytest.approx(entropy[region].sum(), rel=1e-9)
        assert info["brier"][i] == pytest.approx(((p - truth) ** 2)[region].mean(), rel=1e-9)
        seen = region & env.observed
        assert info["coverage"][i] == seen.sum() / region.sum()


def test_bad_actions_are_refused_and_change_nothing():
    venv = Explore3DVectorEnv(N, **SMALL)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros(N, dtype=np.int64))
    venv.reset(seed=0)
    poses = [env.pose.copy() for env in venv.envs]
    prob = venv._prob.copy()
    for bad in (np.array([0, 1, 5]), np.array([0, 1]), np.array([0.0, 1.0, 2.0]), [[0], [1], [2]]):
        with pytest.raises(ValueError, match="actions must be"):
            venv.step(bad)
    assert all(np.array_equal(env.pose, p) for env, p in zip(venv.envs, poses, strict=True))
    assert np.array_equal(venv._prob, prob)
    cont = Explore3DVectorEnv(2, continuous=True, **SMALL)
    cont.reset(seed=0)
    with pytest.raises(ValueError, match="three finite numbers"):
        cont.step(np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]]))
    with pytest.raises(ValueError, match="options"):
        venv.reset(options={"map_index": 1})
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=[1, 2])


def test_frames_attributes_and_calls():
    venv = Explore3DVectorEnv(2, render_mode="rgb_array", **SMALL)
    with pytest.raises(RuntimeError, match="reset"):
        venv.get_attr("grid")
    venv.reset(seed=1)
    venv.step(np.array([0, 1]))
    frame = venv.render()
    assert frame.dtype == np.uint8 and np.array_equal(frame, venv.envs[0].render())
    assert len(venv.get_attr("pose")) == 2 and venv.get_attr("prior")[0] == venv.envs[0].prior
    layers = venv.call("body_layers", venv.envs[0].pose)
    assert len(layers) == 2 and isinstance(layers[0], slice)
    with pytest.raises(AttributeError, match="private"):
        venv.get_attr("_prob")
    with pytest.raises(ValueError, match="cannot be set"):
        venv.set_attr("max_steps", 5)


def test_a_batch_of_one_never_starts_numbas_thread_pool():
    script = (
        "import numba, gymnasium as gym, envs\n"
        "def started():\n"
        "    try:\n"
        "        numba.threading_layer()\n"
        "    except ValueError:\n"
        "        return False\n"
        "    return True\n"
        "for n in (1, 2):\n"
        "    venv = gym.make_vec('exactmap/Explore3D-v0', num_envs=n, world_kwargs={'shape': (32, 32)})\n"
        "    venv.reset(seed=0)\n"
        "    for _ in range(4):\n"
        "        venv.step(venv.action_space.sample())\n"
        "    print(n, started())\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, check=True)
    assert out.stdout.split() == ["1", "False", "2", "True"], out.stderr
