"""envs.invariants: each check passes on a sound env and names what is wrong in a broken one."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

import envs  # noqa: F401
from envs.invariants import (
    EpisodeLedger,
    batch_violations,
    belief_violations,
    info_violations,
    pose_violations,
    running_sum_violations,
    slot_violations,
)


def stepped_env(steps: int = 30):
    env = gym.make("exactmap/Explore-v0").unwrapped
    obs, info = env.reset(seed=0)
    env.action_space.seed(0)
    ledger = EpisodeLedger(env.config.reward_scale, env.config.collision_penalty)
    ledger.start(info["entropy_bits"])
    for _ in range(steps):
        obs, reward, _, _, info = env.step(env.action_space.sample())
        ledger.add(reward, info)
    return env, info, ledger


def test_a_sound_env_passes_every_check():
    env, info, ledger = stepped_env()
    st = env.state
    assert slot_violations(st, 0, env.config.robot_radius_m) == []
    assert info_violations(info) == []
    assert running_sum_violations(st, 0, env.config.free_threshold) == []
    assert ledger.finish(info) == []


def test_a_broken_belief_is_named():
    env, _, _ = stepped_env(3)
    st = env.state
    st.grids.prob[0, 5, 6] = np.nan
    msg = belief_violations(st, 0)[0]
    assert "non-finite" in msg and "[5, 6]" in msg
    st.grids.prob[0, 5, 6] = 0.5 * float(st.grids.p_min[0])
    assert any("leaves [p_min, p_max]" in m for m in belief_violations(st, 0))
    st.grids.prob[0, 5, 6] = 0.3  # inside the clamps, but the observation no longer matches
    assert belief_violations(st, 0) == ["the observation map is not the belief in float32"]


def test_a_robot_inside_an_obstacle_is_named():
    env, _, _ = stepped_env(1)
    st = env.state
    rows, cols = np.nonzero(env.map.occupied)
    st.pose[0, :2] = (cols[0] + 0.5) * env.resolution_m, (rows[0] + 0.5) * env.resolution_m
    (msg,) = pose_violations(st, 0, env.config.robot_radius_m)
    assert "overlaps an obstacle" in msg
    st.pose[0, 2] = math.nan
    assert "not finite" in pose_violations(st, 0, env.config.robot_radius_m)[0]


def test_bad_info_values_are_named_and_a_nan_log_loss_before_observing_is_allowed():
    _, info, _ = stepped_env(1)
    assert info_violations({**info, "log_loss_bits": math.nan}) == []
    assert "not finite" in info_violations({**info, "entropy_bits": math.inf})[0]
    assert "outside [0, 1]" in info_violations({**info, "coverage": 1.5})[0]
    assert "negative" in info_violations({**info, "collisions": -1})[0]
    assert "lacks ['brier']" in info_violations({k: v for k, v in info.items() if k != "brier"})[0]
    assert "map_name" in info_violations({**info, "map_name": 3})[0]


def test_running_sums_that_drift_are_named():
    env, _, _ = stepped_env(20)
    st = env.state
    st.entropy_bits[0] *= 1.0 + 1e-12  # rounding: allowed
    assert running_sum_violations(st, 0, env.config.free_threshold) == []
    st.entropy_bits[0] *= 1.0 + 1e-7
    st.metrics[0, 4] += 1  # one covered cell too many
    found = running_sum_violations(st, 0, env.config.free_threshold)
    assert len(found) == 2 and "running entropy" in found[0] and "covered_cells" in found[1]


def test_a_ledger_that_does_not_add_up_is_named():
    _, info, ledger = stepped_env(10)
    ledger.rewards += 1e-3
    assert "rewards sum to" in ledger.finish(info)[0]
    _, info, ledger = stepped_env(10)
    ledger.entropy0 += 1.0
    assert "entropy removed sums to" in ledger.finish(info)[0]


def test_batch_violations_name_the_slot():
    venv = gym.make_vec("exactmap/Explore-v0", num_envs=3)
    venv.reset(seed=0)
    venv.step(np.zeros(3, dtype=np.int64))
    st = venv.state
    assert batch_violations(st, venv.config.robot_radius_m) == []
    st.grids.prob[2, 1, 1] = np.inf
    found = batch_violations(st, venv.config.robot_radius_m)
    assert found and all(m.startswith("slot 2:") for m in found) and "non-finite" in found[0]
