"""SB3VecEnvAdapter: SB3's VecEnv contract over Gymnasium vector envs, checked against SB3's DummyVecEnv.

SB3 2.9 has no checker for a VecEnv (its ``check_env`` takes one ``gymnasium.Env``), so besides
``VecCheckNan`` and ``check_for_correct_spaces`` the contract is tested directly: the same seeds give
the same observations, rewards, dones and infos as ``DummyVecEnv`` over the same single envs.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv, VectorEnv
from gymnasium.vector.utils import batch_space
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.utils import check_for_correct_spaces
from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan, VecEnv, VecMonitor

import envs  # noqa: F401  (registers the ids)
from agents import SB3VecEnvAdapter, make_model
from agents.rl.sb3 import make_env
from envs import EgocentricCrop, GridMap

N_ENVS = 2
MAX_STEPS = 30  # short episodes, so that autoresets happen within a few dozen steps
SAME_STEP = AutoresetMode.SAME_STEP


def crop_env() -> gym.Env:
    return EgocentricCrop(gym.make("exactmap/Explore-v0", max_steps=MAX_STEPS))


def dict_env() -> gym.Env:
    return gym.make("exactmap/Explore-v0", max_steps=MAX_STEPS)


MAKERS = {"crop": crop_env, "dict": dict_env}


def adapter_over(make: Any, n: int = N_ENVS) -> SB3VecEnvAdapter:
    return SB3VecEnvAdapter(SyncVectorEnv([make] * n, autoreset_mode=SAME_STEP))


def assert_obs_equal(a: Any, b: Any) -> None:
    if isinstance(b, dict):
        assert isinstance(a, dict) and list(a) == list(b)
        for key in b:
            assert_obs_equal(a[key], b[key])
        return
    assert isinstance(a, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape
    np.testing.assert_array_equal(a, b)


def assert_infos_equal(ours: list[dict], theirs: list[dict]) -> None:
    assert len(ours) == len(theirs)
    for mine, ref in zip(ours, theirs):
        assert list(mine) == list(ref)  # the same keys in the same order
        for key, value in ref.items():
            if key == "terminal_observation":
                assert_obs_equal(mine[key], value)
            else:
                assert mine[key] == value, key
                assert not isinstance(mine[key], np.generic), f"{key} should be a Python scalar"


@pytest.mark.parametrize("kind", sorted(MAKERS))
def test_steps_match_dummy_vec_env(kind: str) -> None:
    """Observations, rewards, dones, infos and reset infos equal DummyVecEnv's over the same envs."""
    ours, ref = adapter_over(MAKERS[kind]), DummyVecEnv([MAKERS[kind]] * N_ENVS)
    single = MAKERS[kind]()
    assert ours.observation_space == ref.observation_space == single.observation_space
    assert ours.action_space == ref.action_space == single.action_space
    for venv in (ours, ref):
        venv.seed(3)
    assert_obs_equal(ours.reset(), ref.reset())
    assert ours.reset_infos == ref.reset_infos
    rng = np.random.default_rng(0)
    n_done = 0
    for _ in range(2 * MAX_STEPS + 5):
        actions = rng.integers(0, 3, size=N_ENVS)
        obs, rewards, dones, infos = ours.step(actions)
        ref_obs, ref_rewards, ref_dones, ref_infos = ref.step(actions)
        assert_obs_equal(obs, ref_obs)
        assert rewards.dtype == np.float32 and rewards.shape == (N_ENVS,)
        np.testing.assert_array_equal(rewards, ref_rewards)
        assert dones.dtype == np.bool_ and dones.shape == (N_ENVS,)
        np.testing.assert_array_equal(dones, ref_dones)
        assert_infos_equal(infos, ref_infos)
        assert ours.reset_infos == ref.reset_infos
        n_done += int(dones.sum())
    assert n_done >= 2 * N_ENVS  # the comparison went through autoresets


@pytest.mark.parametrize("kind", sorted(MAKERS))
def test_contract_shapes_terminal_observation_and_seeding(kind: str) -> None:
    venv = adapter_over(MAKERS[kind])
    single = MAKERS[kind]()
    check_for_correct_spaces(venv, single.observation_space, single.action_space)
    _, single_info = single.reset(seed=0)
    checked = VecCheckNan(venv, raise_exception=True)  # SB3's own runtime check: no NaN / inf anywhere
    checked.seed(11)
    first = checked.reset()
    assert venv._seeds == [None] * N_ENVS  # seeds are used once, as in SB3's VecEnv
    batch = first if kind == "crop" else first["map"]
    space = venv.observation_space if kind == "crop" else venv.observation_space["map"]
    assert batch.shape == (N_ENVS, *space.shape) and batch.dtype == space.dtype
    assert all(batch[i] in space for i in range(N_ENVS))
    trajectory = []
    n_done = 0
    for t in range(MAX_STEPS + 2):
        obs, rewards, dones, infos = checked.step(np.full(N_ENVS, t % 3))
        trajectory.append((obs, rewards))
        n_done += int(dones.sum())
        for i, info in enumerate(infos):
            assert set(info) - {"TimeLimit.truncated", "terminal_observation"} == set(single_info)
            assert ("terminal_observation" in info) == bool(dones[i])
            if dones[i]:
                assert info["terminal_observation"] in single.observation_space
                assert info["TimeLimit.truncated"] == (info["steps"] >= MAX_STEPS)
                assert venv.reset_infos[i]["steps"] == 0  # the reset that followed
            else:
                assert info["TimeLimit.truncated"] is False
    assert n_done >= N_ENVS
    # The same seed gives the same trajectory, another seed another one.
    again = adapter_over(MAKERS[kind])
    again.seed(11)
    assert_obs_equal(again.reset(), first)
    for t, (obs, rewards) in enumerate(trajectory):
        step_obs, step_rewards, _, _ = again.step(np.full(N_ENVS, t % 3))
        assert_obs_equal(step_obs, obs)
        np.testing.assert_array_equal(step_rewards, rewards)
    other = adapter_over(MAKERS[kind])
    other.seed(12)
    other_obs = other.reset()
    pick = (lambda o: o) if kind == "crop" else (lambda o: o["map"])
    assert not np.array_equal(pick(other_obs), pick(first))


def test_ppo_rollout_equals_dummy_vec_env_and_vec_monitor_works() -> None:
    """One PPO rollout (and its update) through the adapter equals the one through DummyVecEnv."""
    models = []
    for venv in (VecMonitor(adapter_over(crop_env)), VecMonitor(DummyVecEnv([crop_env] * N_ENVS))):
        model = make_model("ppo", venv, seed=0, n_steps=64, batch_size=64, n_epochs=1)
        model.learn(total_timesteps=64 * N_ENVS)
        models.append(model)
    ours, ref = (m.rollout_buffer for m in models)
    assert ours.full and ref.full
    for name in ("observations", "actions", "rewards", "episode_starts", "values", "log_probs", "returns"):
        np.testing.assert_array_equal(getattr(ours, name), getattr(ref, name), err_msg=name)
    assert ours.episode_starts[1:].sum() >= N_ENVS  # the rollout crossed episode ends
    # VecMonitor's episode statistics arrive through the adapter as through DummyVecEnv.
    episodes = [[(e["r"], e["l"]) for e in m.ep_info_buffer] for m in models]
    assert episodes[0] == episodes[1] and len(episodes[0]) >= N_ENVS
    assert all(length <= MAX_STEPS for _, length in episodes[0])
    for p, q in zip(models[0].policy.parameters(), models[1].policy.parameters()):
        assert p.data.equal(q.data)  # the update saw the same data


def test_vec_monitor_reports_episodes() -> None:
    venv = VecMonitor(adapter_over(crop_env))
    venv.seed(0)
    venv.reset()
    returns = np.zeros(N_ENVS)
    seen = 0
    for _ in range(MAX_STEPS):
        _, rewards, dones, infos = venv.step(np.zeros(N_ENVS, dtype=np.int64))
        returns += rewards
        for i in np.flatnonzero(dones):
            episode = infos[i]["episode"]
            assert episode["l"] == infos[i]["steps"]
            assert episode["r"] == pytest.approx(returns[i], rel=1e-5)
            returns[i] = 0.0
            seen += 1
    assert seen >= 1
    # Sub-envs in SB3's Monitor deliver their own "episode" through Gymnasium's final_info.
    monitored = adapter_over(lambda: make_env("exactmap/Explore-v0", {"max_steps": MAX_STEPS}))
    assert monitored.env_is_wrapped(Monitor) == [True] * N_ENVS
    monitored.reset()
    for _ in range(MAX_STEPS):
        _, _, dones, infos = monitored.step(np.zeros(N_ENVS, dtype=np.int64))
    assert dones.all() and [info["episode"]["l"] for info in infos] == [MAX_STEPS] * N_ENVS


@pytest.mark.parametrize(
    "make_venv",
    [
        lambda: SyncVectorEnv([crop_env] * N_ENVS),  # Gymnasium's default, NEXT_STEP
        lambda: SyncVectorEnv([crop_env] * N_ENVS, autoreset_mode=AutoresetMode.DISABLED),
        lambda: CartPoleVectorEnv(num_envs=N_ENVS),
    ],
    ids=["next-step", "disabled", "cartpole-vector"],
)
def test_other_autoreset_modes_are_refused(make_venv: Any) -> None:
    venv = make_venv()
    mode = venv.metadata["autoreset_mode"]
    with pytest.raises(ValueError, match=rf"{mode}.*SAME_STEP"):
        SB3VecEnvAdapter(venv)


def test_rejects_what_is_not_a_vector_env() -> None:
    with pytest.raises(TypeError, match="VectorEnv"):
        SB3VecEnvAdapter(DummyVecEnv([crop_env]))  # type: ignore[arg-type]


def test_bad_actions_are_rejected_and_change_nothing() -> None:
    venv = adapter_over(crop_env)
    venv.reset()
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        venv.step_async(np.zeros(3, dtype=np.int64))
    with pytest.raises(ValueError, match="integers"):
        venv.step_async(np.array([0.5, 1.0]))
    with pytest.raises(RuntimeError, match="step_async"):
        venv.step_wait()  # nothing was stored
    obs, *_ = venv.step(np.array([[1.0], [2.0]]))  # integral floats of shape (n, 1) are fine
    assert obs.shape == (N_ENVS, *venv.observation_space.shape)


def test_attributes_methods_and_wrappers_as_dummy_vec_env() -> None:
    ours, ref = adapter_over(crop_env), DummyVecEnv([crop_env] * N_ENVS)
    for venv in (ours, ref):
        venv.reset()
        assert venv.get_attr("size") == [48, 48]  # through the wrappers, as get_wrapper_attr
        assert [c.max_steps for c in venv.get_attr("config", indices=[1])] == [MAX_STEPS]
        assert venv.render_mode is None
        venv.set_attr("tag", "a", indices=[0])
        assert venv.get_attr("tag", indices=0) == ["a"]
        with pytest.raises(AttributeError):
            venv.get_attr("tag", indices=[1])  # only env 0 was changed
        assert venv.env_method("get_wrapper_attr", "size", indices=[1]) == [48]
        assert venv.env_method("clear_trail") == [None, None]
        assert venv.env_is_wrapped(EgocentricCrop) == [True, True]
        assert venv.env_is_wrapped(Monitor, indices=[0]) == [False]
        assert venv.has_attr("map_shape") and not venv.has_attr("no_such_attribute")
    with pytest.raises(ValueError, match="indices"):
        ours.get_attr("size", indices=[N_ENVS])


def test_rgb_frames_and_per_env_reset_options() -> None:
    def rgb_env() -> gym.Env:
        return gym.make("exactmap/Explore-v0", max_steps=MAX_STEPS, render_mode="rgb_array")

    occupied = np.zeros((64, 64), dtype=bool)
    occupied[[0, -1], :] = occupied[:, [0, -1]] = True
    room = GridMap(occupied, 0.1, start_pose=(3.2, 3.2, 0.0), name="room")
    ours, ref = adapter_over(rgb_env), DummyVecEnv([rgb_env] * N_ENVS)
    for venv in (ours, ref):
        venv.seed(1)
        venv.set_options([{"map": room}, {}])  # env 0 in the room, env 1 on a drawn map
    assert_obs_equal(ours.reset(), ref.reset())
    assert ours.reset_infos == ref.reset_infos
    assert [info["map_name"] for info in ours.reset_infos] == ["room", "rooms"]
    frames, ref_frames = ours.get_images(), ref.get_images()
    assert len(frames) == N_ENVS and all(np.array_equal(f, g) for f, g in zip(frames, ref_frames))
    np.testing.assert_array_equal(ours.render(), ref.render())  # tiled into one image
    # One options dict for all envs goes to the vector env in one call.
    ours.set_options({"map": room})
    ours.reset()
    assert [info["map_name"] for info in ours.reset_infos] == ["room", "room"]


# ------------------------------------------------------------------ other vector envs
class CounterVectorEnv(VectorEnv):
    """A batched env (no sub-envs, no get_attr / call): counters that add the action; each
    episode is truncated after ``length`` steps; ``final_obs`` is a stacked array with a mask."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 3, length: int = 2) -> None:
        self.num_envs, self.length = num_envs, length
        self.single_observation_space = spaces.Box(0.0, 100.0, (1,), np.float32)
        self.single_action_space = spaces.Discrete(2)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.seeds_seen: list[Any] = []

    def reset(self, *, seed: Any = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        self.seeds_seen.append(seed)
        self.count = np.zeros(self.num_envs, dtype=np.float32)
        self.t = np.zeros(self.num_envs, dtype=np.int64)
        return self.count[:, None].copy(), {}

    def step(self, actions: np.ndarray) -> tuple:
        self.count += actions
        self.t += 1
        done = self.t >= self.length
        infos: dict[str, Any] = {"t": self.t.copy()}  # no mask: present for every env
        if done.any():
            infos.update(final_obs=self.count[:, None].copy(), _final_obs=done.copy())
            self.count[done], self.t[done] = 0.0, 0
        return self.count[:, None].copy(), actions.astype(np.float64), np.zeros_like(done), done, infos

    def scale(self, k: float) -> float:
        return k * self.num_envs


def test_batched_vector_env() -> None:
    base = CounterVectorEnv()
    venv = SB3VecEnvAdapter(base)
    venv.seed(7)
    venv.reset()
    venv._seeds = [1, None, 2]
    venv.reset()
    assert base.seeds_seen == [7, [1, None, 2]]  # seed + i passes as Gymnasium's int seed
    venv.step(np.array([1, 0, 1]))
    obs, rewards, dones, infos = venv.step(np.array([1, 1, 0]))
    assert dones.tolist() == [True] * 3 and obs.tolist() == [[0.0]] * 3
    assert [info["terminal_observation"].tolist() for info in infos] == [[2.0], [1.0], [1.0]]
    assert [info["t"] for info in infos] == [2, 2, 2] and all(info["TimeLimit.truncated"] for info in infos)
    assert venv.get_attr("length", indices=[0, 2]) == [2, 2]
    venv.set_attr("length", 3)
    assert base.length == 3
    assert venv.env_method("scale", 2.0) == [6.0] * 3
    assert venv.env_is_wrapped(Monitor) == [False] * 3
    for call in (lambda: venv.set_attr("length", 1, indices=[0]), lambda: venv.env_method("scale", 1, indices=1)):
        with pytest.raises(ValueError, match="all of its 3 envs"):
            call()


def test_async_vector_env() -> None:
    base = AsyncVectorEnv([lambda: gym.make("CartPole-v1")] * N_ENVS, autoreset_mode=SAME_STEP, context="fork")
    venv = SB3VecEnvAdapter(base)
    try:
        assert isinstance(venv, VecEnv) and venv.render_mode is None
        venv.seed(0)
        obs = venv.reset()
        assert obs.shape == (N_ENVS, 4)
        ref = DummyVecEnv([lambda: gym.make("CartPole-v1")] * N_ENVS)
        ref.seed(0)
        np.testing.assert_array_equal(obs, ref.reset())
        n_done = 0
        for _ in range(40):  # a constant push ends CartPole episodes within ~10 steps
            step, ref_step = venv.step(np.ones(N_ENVS, dtype=np.int64)), ref.step(np.ones(N_ENVS, dtype=np.int64))
            for mine, theirs in zip(step[:3], ref_step[:3]):
                np.testing.assert_array_equal(mine, theirs)
            assert_infos_equal(step[3], ref_step[3])
            n_done += int(step[2].sum())
        assert n_done >= N_ENVS
        assert venv.get_attr("spec", indices=[1])[0].id == "CartPole-v1"
        venv.set_attr("tag", 5)
        assert venv.get_attr("tag") == [5, 5]
        with pytest.raises(ValueError, match="all of its 2 envs"):
            venv.set_attr("tag", 6, indices=[0])
    finally:
        venv.close()
