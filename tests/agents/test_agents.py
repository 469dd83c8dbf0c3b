"""The agent interface: the random baseline, the information-gain planner, the SB3 adapter."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

import envs  # noqa: F401
from agents import RandomAgent, SB3Agent, TinyCNN, make_model, make_training_vec_env
from agents.planning.infogain import InfoGainAgent
from agents.registry import SHIPPED_PPO, make_agent
from agents.rl.sb3 import believed_blocked
from envs import ActiveMappingEnv, GridMap


def open_room(**kw) -> ActiveMappingEnv:
    occ = np.zeros((40, 40), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[20, 1:25] = True  # a wall splitting the room's south half from its north half, open in the east
    return ActiveMappingEnv(map_source=GridMap(occ, 0.1, start_pose=(1.05, 1.05, 0.0)), **kw)


def test_random_agent_is_seeded_and_leaves_the_env_rng_alone():
    env = gym.make("exactmap/Explore-v0")
    env.reset(seed=0)
    env_state = env.unwrapped.np_random.bit_generator.state
    agent = RandomAgent(env)
    agent.reset(seed=3)
    first = [agent.act({}) for _ in range(20)]
    assert env.unwrapped.np_random.bit_generator.state == env_state
    agent.reset(seed=3)
    assert [agent.act({}) for _ in range(20)] == first
    assert set(first) <= {0, 1, 2} and len(set(first)) == 3
    cont = RandomAgent(gym.make("exactmap/ExploreContinuous-v0"))
    cont.reset(seed=0)
    a = cont.act({})
    assert a.shape == (2,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1)


def test_infogain_goes_where_the_gain_is_and_keeps_its_plan():
    env = open_room()
    agent = InfoGainAgent(env, n_candidates=40)
    agent.reset(seed=0)
    obs, info = env.reset(seed=0)
    agent.act(obs, info)
    goal = agent.goal
    assert goal is not None and goal.value >= agent.min_gain_bits
    # The chosen view's gain is the best of the candidates, up to the path discount.
    assert goal.value >= agent.last_gains.max() * math.exp(-agent.cost_per_m * 10.0)
    obs, *_, info = env.step(agent.act(obs, info))
    assert agent.goal is goal  # kept between steps
    for _ in range(200):
        obs, _, terminated, truncated, info = env.step(agent.act(obs, info))
        if terminated or truncated:
            break
    assert info["coverage"] >= 0.9 and info["collisions"] == 0


def test_infogain_is_done_on_a_known_map():
    env = open_room()
    agent = InfoGainAgent(env, n_candidates=20)
    agent.reset(seed=0)
    obs, info = env.reset(seed=0)
    known = {"map": np.where(env.map.occupied, 0.9999, 1e-4).astype(np.float32)[None], "pose": obs["pose"]}
    action = agent.act(known, info)
    assert agent.done and action == 1  # turns in place


def test_infogain_rejects_bad_settings():
    env = open_room()
    with pytest.raises(ValueError, match="method must be one of"):
        InfoGainAgent(env, method="fast")
    with pytest.raises(ValueError, match="n_candidates must be"):
        InfoGainAgent(env, n_candidates=0)
    short = open_room(sensor={"preset": "lidar", "n_rays": 30, "max_range_m": 3.0, "w_short": 0.1})
    with pytest.raises(ValueError, match="w_short == 0"):
        InfoGainAgent(short)
    assert InfoGainAgent(short, method="exact").method == "exact"


def test_narrow_sensors_get_headings():
    env = gym.make("exactmap/ExploreKinect-v0")
    agent = InfoGainAgent(env, n_candidates=10)
    assert agent.n_headings == math.ceil(2 * math.pi / env.unwrapped.config.sensor.fov_rad)
    agent.reset(seed=0)
    obs, info = env.reset(seed=0)
    agent.act(obs, info)
    assert agent.goal is not None and agent.goal.heading_rad is not None


def test_tiny_cnn_and_the_factories():
    box = spaces.Box(0, 255, (2, 48, 48), np.uint8)
    assert TinyCNN(box)(torch.zeros(3, 2, 48, 48)).shape == (3, 128)
    venv = make_training_vec_env("exactmap/ExploreContinuous-v0", n_envs=2, seed=0)
    with pytest.raises(ValueError, match="dqn' needs a Discrete action space"):
        make_model("dqn", venv)
    with pytest.raises(ValueError, match="algo must be one of"):
        make_model("a2c", venv)
    with pytest.raises(ValueError, match="n_envs must be a positive integer"):
        make_training_vec_env("exactmap/Explore-v0", n_envs=0)
    venv.close()


@pytest.mark.parametrize("env_id", ["exactmap/Explore-v0", "exactmap/ExploreContinuous-v0"])
def test_the_native_training_stack_equals_the_dummy_one(env_id):
    # The batch behind the adapter and the batched crop against single cropped envs in
    # DummyVecEnv: the same observations, rewards, dones and terminal observations, across
    # autoresets (max_steps 15).
    kwargs = {"max_steps": 15}
    native = make_training_vec_env(env_id, n_envs=3, seed=4, env_kwargs=kwargs, vec="native")
    dummy = make_training_vec_env(env_id, n_envs=3, seed=4, env_kwargs=kwargs, vec="dummy")
    assert native.observation_space == dummy.observation_space and native.action_space == dummy.action_space
    assert np.array_equal(native.reset(), dummy.reset())
    native.action_space.seed(0)
    ends = 0
    for _ in range(40):
        actions = np.stack([native.action_space.sample() for _ in range(3)])
        o1, r1, d1, i1 = native.step(actions)
        o2, r2, d2, i2 = dummy.step(actions)
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)
        for a, b in zip(i1, i2):
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            if "terminal_observation" in b:
                ends += 1
                assert np.array_equal(a["terminal_observation"], b["terminal_observation"])
                assert a["episode"]["r"] == pytest.approx(b["episode"]["r"], rel=1e-6)
    assert ends >= 3
    with pytest.raises(ValueError, match="vec must be one of"):
        make_training_vec_env(env_id, n_envs=1, vec="threads")


@pytest.mark.parametrize("algo", ["ppo", "dqn"])
def test_an_sb3_model_acts_through_the_agent_interface(algo):
    venv = make_training_vec_env("exactmap/Explore-v0", n_envs=2, seed=0)
    model = make_model(algo, venv, seed=0, **({"n_steps": 16, "batch_size": 32} if algo == "ppo" else {}))
    env = gym.make("exactmap/Explore-v0")
    agent = SB3Agent(env, model, name=algo)
    obs, info = env.reset(seed=1)
    agent.reset(seed=5)
    first = [agent.act(obs, info) for _ in range(10)]
    agent.reset(seed=5)
    assert [agent.act(obs, info) for _ in range(10)] == first  # seeded sampling
    assert all(a in (0, 1, 2) for a in first)
    venv.close()


def test_the_shipped_ppo_model_loads_and_acts():
    env = gym.make("exactmap/Explore-v0")
    agent = make_agent("ppo", env)
    assert isinstance(agent, SB3Agent) and (SHIPPED_PPO / "model.zip").stat().st_size < 4_000_000
    agent.reset(seed=0)
    obs, info = env.reset(seed=0)
    for _ in range(5):
        obs, *_, info = env.step(agent.act(obs, info))
    crop = json.loads((SHIPPED_PPO / "config.json").read_text())["crop_kwargs"]
    with pytest.raises(ValueError, match="acts in"):
        SB3Agent(gym.make("exactmap/ExploreContinuous-v0"), agent.model, crop)
    with pytest.raises(ValueError, match="pass the crop_kwargs it was trained with"):
        SB3Agent(env, agent.model, {"size": 48, "rotate": True, "trail": True})
    with pytest.raises(ValueError, match="unknown agent"):
        make_agent("greedy", env)


def test_infogain_skips_views_far_below_the_best_however_close():
    env = open_room()
    agent = InfoGainAgent(env, n_candidates=10, relative_gain=0.1)
    agent.reset(seed=0)
    obs, info = env.reset(seed=0)
    belief = agent.read_belief(obs)
    reach = np.where(belief.passable & np.isfinite(belief.dist_m), belief.dist_m, np.inf)
    near = np.unravel_index(np.argmin(np.where(reach > 0.5, reach, np.inf)), reach.shape)
    far = np.unravel_index(np.argmax(np.where(np.isfinite(reach), reach, -1)), reach.shape)
    cells = np.array([near, far], dtype=np.int64)
    agent.candidates = lambda belief, allowed: cells
    # The near view would win on utility (9 * exp(-0.25 * 0.5) > 100 * exp(-0.25 * d_far) for a far
    # enough view), but 9 bits is under a tenth of 100.
    agent.view_gains = lambda belief, c: (np.array([9.0, 100.0]), np.zeros(2))
    goal = agent.choose_goal(belief, belief.passable)
    assert goal.cell == tuple(int(v) for v in far)
    agent.relative_gain = 0.0
    d_near, d_far = reach[tuple(near)], reach[tuple(far)]
    expect_near = 9.0 * math.exp(-0.25 * d_near) > 100.0 * math.exp(-0.25 * d_far)
    assert (agent.choose_goal(belief, belief.passable).cell == tuple(int(v) for v in near)) == expect_near
    with pytest.raises(ValueError, match="relative_gain"):
        InfoGainAgent(env, relative_gain=1.5)


def known(env: ActiveMappingEnv, pose) -> dict[str, np.ndarray]:
    """The observation of a robot at ``pose`` that knows the map."""
    x, y, th = pose
    belief = np.where(env.map.occupied, 0.9999, 1e-4).astype(np.float32)[None]
    return {"map": belief, "pose": np.array([x, y, math.cos(th), math.sin(th)], dtype=np.float32)}


def test_believed_blocked_on_a_known_map_is_the_env_s_own_collision():
    env = open_room()
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    said = []
    for _ in range(400):
        forward = rng.random() < 0.6
        obs = known(env, env.pose)
        before = env.collisions
        env.step(0 if forward else int(rng.integers(1, 3)))
        if forward:
            said.append((believed_blocked(env, obs), env.collisions > before))
    assert all(blocked == hit for blocked, hit in said)
    assert sum(hit for _, hit in said) > 10 and sum(not hit for _, hit in said) > 10


def test_a_robot_touching_a_wall_is_not_blocked_by_its_float32_pose():
    # Seen on Explore-v0 (seed 20042): a start one radius below the north wall. In float64 the disk
    # touches the wall; the observation's float32 y (6.1500001) makes it overlap, and before the
    # guard allowed for that, it took every forward step away and the robot turned for 400 steps.
    occ = np.zeros((64, 64), dtype=bool)
    occ[63, :] = True
    start = (0.85, 6.15, 0.0)
    env = ActiveMappingEnv(map_source=GridMap(occ, 0.1, start_pose=start))
    env.reset(seed=0)
    assert float(np.float32(6.15)) > 6.15  # the rounding this test is about
    east, north = known(env, start), known(env, (0.85, 6.15, math.pi / 2))
    assert not believed_blocked(env, east) and believed_blocked(env, north)
    env.step(0)  # the env, in float64, agrees: east is free
    assert env.collisions == 0 and env.pose[0] > start[0]


@pytest.mark.parametrize("algo", ["ppo", "dqn"])
def test_the_guard_takes_forward_away_only_at_a_believed_wall(algo):
    venv = make_training_vec_env("exactmap/Explore-v0", n_envs=1, seed=0)
    model = make_model(algo, venv, seed=0, **({"n_steps": 16, "batch_size": 16} if algo == "ppo" else {}))
    venv.close()
    env = open_room()
    env.reset(seed=0)
    guarded, plain = SB3Agent(env, model, guard=True), SB3Agent(env, model)
    facing_wall = known(env, (0.3, 1.05, math.pi))  # 0.05 m of room before the west wall
    open_floor = known(env, (1.05, 1.05, 0.0))
    assert believed_blocked(env, facing_wall) and not believed_blocked(env, open_floor)
    guarded.reset(seed=1)
    plain.reset(seed=1)
    at_wall = [guarded.act(facing_wall) for _ in range(300)]
    assert set(at_wall) <= {1, 2} and guarded.guarded == 300
    if algo == "ppo":  # an untrained policy drives forward a third of the time, into the wall too
        assert 0 in {plain.act(facing_wall) for _ in range(300)}
        assert len(set(at_wall)) == 2  # both turns, by the policy's odds
    guarded.reset(seed=2)
    plain.reset(seed=2)
    assert [guarded.act(open_floor) for _ in range(100)] == [plain.act(open_floor) for _ in range(100)]
    assert guarded.guarded == 0
    deterministic = SB3Agent(env, model, guard=True, deterministic=True)
    assert deterministic.act(facing_wall) in (1, 2)
    with pytest.raises(TypeError, match="guard must be a bool"):
        SB3Agent(env, model, guard="yes")
    if algo == "ppo":
        cont = make_training_vec_env("exactmap/ExploreContinuous-v0", n_envs=1, seed=0)
        steering = make_model("ppo", cont, seed=0, n_steps=16, batch_size=16)
        cont.close()
        with pytest.raises(ValueError, match="guard needs discrete actions"):
            SB3Agent(gym.make("exactmap/ExploreContinuous-v0"), steering, guard=True)
