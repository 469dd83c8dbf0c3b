"""The native vector env: make_vec returns it, every slot equals a single env bit for bit across
autoresets, incremental metrics equal a full recomputation, bad input changes nothing."""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

import envs
from envs import ActiveMappingVectorEnv, save_image_map
from envs.generators import rooms_map

N = 3
SHORT = {"max_steps": 12}  # episodes end often, so autoresets happen within a short test

SINGLE_IDS = [i for i in envs.ENV_IDS if not i.endswith("ExploreFolder-v0")]


@pytest.fixture(scope="module")
def map_folder(tmp_path_factory) -> str:
    """Three generated floor plans as images (the DungeonMaps' settings read them)."""
    folder = tmp_path_factory.mktemp("maps")
    for k in range(3):
        m = rooms_map(np.random.default_rng(k), shape=(48, 64), resolution_m=0.05)
        save_image_map(m, folder / f"plan{k}.png")
    return str(folder)


def settings_of(env_id: str, folder: str) -> dict:
    s = dict(SHORT)
    if env_id.endswith("ExploreFolder-v0"):
        s["map_dir"] = folder
        s["map_dir_kwargs"] = {"pixel_m": 0.05, "resolution_m": 0.1}
    return s


def assert_obs_equal(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        assert np.array_equal(a[key], b[key]), key


def assert_info_equal(vec_info: dict, i: int, single: dict) -> None:
    for key, value in single.items():
        assert vec_info[f"_{key}"][i], key
        got = vec_info[key][i]
        if isinstance(value, float) and np.isnan(value):
            assert np.isnan(got), key
        else:
            assert got == value, (key, got, value)


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_make_vec_returns_the_native_batch_with_batched_spaces(env_id, map_folder):
    venv = gym.make_vec(env_id, num_envs=N, **settings_of(env_id, map_folder))
    assert isinstance(venv, ActiveMappingVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    single = gym.make(env_id, **settings_of(env_id, map_folder))
    assert venv.single_observation_space == single.observation_space
    assert venv.single_action_space == single.action_space
    assert venv.observation_space == batch_space(single.observation_space, N)
    assert venv.action_space == batch_space(single.action_space, N)
    obs, info = venv.reset(seed=0)
    assert venv.observation_space.contains(obs)
    assert set(single.reset(seed=0)[1]) <= set(info)


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_every_slot_equals_a_single_env_across_autoresets(env_id, map_folder):
    settings = settings_of(env_id, map_folder)
    venv = gym.make_vec(env_id, num_envs=N, **settings)
    singles = [gym.make(env_id, **settings) for _ in range(N)]
    seed = 11
    obs, info = venv.reset(seed=seed)
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=seed + i)
        assert_obs_equal({k: v[i] for k, v in obs.items()}, o)
        assert_info_equal(info, i, inf)
    venv.action_space.seed(3)
    ends = 0
    for _ in range(40):
        actions = venv.action_space.sample()
        obs, rewards, terminated, truncated, info = venv.step(actions)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(actions[i])
            assert (rewards[i], terminated[i], truncated[i]) == (r, te, tr)
            if te or tr:
                ends += 1
                assert info["_final_obs"][i] and info["_final_info"][i]
                assert_obs_equal(info["final_obs"][i], o)
                assert_info_equal(info["final_info"], i, inf)
                o, inf = env.reset()
            else:  # as in SyncVectorEnv, the final_obs keys appear only in steps where an episode ended
                assert "_final_obs" not in info or not info["_final_obs"][i]
            assert_obs_equal({k: v[i] for k, v in obs.items()}, o)
            assert_info_equal(info, i, inf)
    assert ends >= N  # every slot went through at least one autoreset


def test_incremental_metrics_equal_a_full_recomputation_after_many_steps():
    venv = gym.make_vec("exactmap/Explore-v0", num_envs=4, max_steps=1000)
    venv.reset(seed=5)
    venv.action_space.seed(5)
    for _ in range(300):
        venv.step(venv.action_space.sample())
    st = venv.unwrapped.state
    for i in range(4):
        full = st.full_metrics(i, venv.unwrapped.config.free_threshold)
        np.testing.assert_allclose(st.metrics[i, :3], full[:3], rtol=1e-9)
        assert np.array_equal(st.metrics[i, 3:], full[3:])  # counts are exact
        assert st.entropy_bits[i] == pytest.approx(st.grids.grid(i).entropy(), rel=1e-9)
        assert np.array_equal(st.obs_map[i], st.grids.prob[i].ravel().astype(np.float32))


def test_bad_actions_are_refused_and_change_nothing():
    venv = ActiveMappingVectorEnv(N)
    venv.reset(seed=0)
    before = copy.deepcopy(venv.state)
    for bad in (np.array([0, 1, 3]), np.array([0, 1]), np.array([0.0, 1.0, 2.0]), [[0], [1], [2]]):
        with pytest.raises((TypeError, ValueError), match="action"):
            venv.step(bad)
    assert np.array_equal(venv.state.pose, before.pose) and np.array_equal(venv.state.rng, before.rng)
    assert np.array_equal(venv.state.grids.prob, before.grids.prob)
    cont = ActiveMappingVectorEnv(2, continuous=True)
    cont.reset(seed=0)
    with pytest.raises(ValueError, match=r"\[-1, 1\]"):
        cont.step(np.array([[0.0, 0.0], [1.5, 0.0]]))
    with pytest.raises(RuntimeError, match="reset"):
        ActiveMappingVectorEnv(2).step(np.zeros(2, dtype=np.int64))


def test_reset_mask_resets_only_its_slots():
    venv = ActiveMappingVectorEnv(N)
    venv.reset(seed=0)
    for _ in range(5):
        venv.step(np.zeros(N, dtype=np.int64))
    pose = venv.state.pose.copy()
    mask = np.array([False, True, False])
    _, info = venv.reset(seed=[None, 7, None], options={"reset_mask": mask})
    assert np.array_equal(venv.state.pose[~mask], pose[~mask])
    assert venv.state.steps.tolist() == [5, 0, 5]
    assert info["_steps"].tolist() == mask.tolist()
    single = gym.make("exactmap/Explore-v0")
    single.reset(seed=7)
    assert tuple(venv.state.pose[1]) == single.unwrapped.pose
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.zeros(N, dtype=bool)})
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=[1, 2])


def test_render_get_attr_call_and_copies():
    venv = ActiveMappingVectorEnv(2, render_mode="rgb_array")
    single = envs.ActiveMappingEnv(render_mode="rgb_array")
    venv.reset(seed=4)
    single.reset(seed=4)
    assert np.array_equal(venv.render(), single.render())
    assert venv.get_attr("pose")[0] == single.pose
    assert venv.get_attr("map_shape") == (single.map_shape,) * 2
    assert venv.call("render")[0].shape == single.render().shape
    with pytest.raises(AttributeError, match="no attribute"):
        venv.get_attr("nonsense")
    with pytest.raises(ValueError, match="cannot be set"):
        venv.set_attr("pose", [(0, 0, 0), (1, 1, 0)])
    twin = pickle.loads(pickle.dumps(venv))
    other = copy.deepcopy(venv)
    actions = np.array([0, 1])
    a, b, c = venv.step(actions), twin.step(actions), other.step(actions)
    assert_obs_equal(a[0], b[0])
    assert_obs_equal(a[0], c[0])


def test_draws_from_np_random_between_steps_are_part_of_the_stream():
    # The readings come from the PCG64 state in the episode state; np_random shares it, so a
    # draw made from it moves the readings as it would with a NumPy sampler, and after a step it
    # stands where the step's draws (two uniforms per ray) left it.
    def readings(draw: bool) -> np.ndarray:
        env = envs.ActiveMappingEnv()
        env.reset(seed=3)
        if draw:
            env.np_random.random(5)
        env.step(0)
        return env.readings_m.copy()

    assert np.array_equal(readings(True), readings(True))
    assert not np.array_equal(readings(True), readings(False))
    env = envs.ActiveMappingEnv()
    env.reset(seed=3)
    expected = copy.deepcopy(env.np_random)
    expected.random(2 * env.angles_rad.size)
    env.step(1)
    assert env.np_random.bit_generator.state == expected.bit_generator.state
    with pytest.raises(TypeError, match="generator"):
        env.np_random = np.random.Generator(np.random.MT19937(0))


def test_a_batch_of_one_never_starts_numbas_thread_pool() -> None:
    """A one-slot batch steps on the serial kernel, so a process that only has one (an evaluation
    env beside Ray actors) gets no numba pool spinning beside torch; a batch of two starts it."""
    script = (
        "import numba, gymnasium as gym, envs\n"
        "def started():\n"
        "    try:\n"
        "        numba.threading_layer()\n"
        "    except ValueError:\n"
        "        return False\n"
        "    return True\n"
        "for n in (1, 2):\n"
        "    venv = gym.make_vec('exactmap/Explore-v0', num_envs=n, max_steps=5)\n"
        "    venv.reset(seed=0)\n"
        "    for _ in range(8):\n"
        "        venv.step(venv.action_space.sample())\n"
        "    print(n, started())\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, check=True)
    assert out.stdout.split() == ["1", "False", "2", "True"], out.stderr
