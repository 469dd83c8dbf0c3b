"""Shared-policy PPO for teams (agents.rl.team_vec_env, train.py --robots): every robot of every
team one env of one policy on its own crop, SB3's autoreset per team, and a short training run
that checkpoints and resumes as train.py does for one robot."""

from __future__ import annotations

import json

import numpy as np
import pytest
from stable_baselines3.common.utils import check_for_correct_spaces

from agents.rl.sb3 import make_training_vec_env
from agents.rl.team_vec_env import TeamVecEnv, make_team_vec_env
from agents.rl.training import latest_checkpoint, train
from envs.multi import TeamEgocentricCrop, parallel_env

SHORT = {"max_steps": 25}


def test_every_robot_of_every_team_is_an_env_and_a_done_team_resets_with_its_final_crops():
    venv = TeamVecEnv("exactmap/Explore-v0", 2, 3, SHORT)
    assert venv.num_envs == 6
    venv.seed(4)
    obs = venv.reset()
    # Robot r of team t is env t * 3 + r; team 1 first reset with SB3's seed of its robot 0, 4 + 3.
    team = TeamEgocentricCrop(parallel_env(3, **SHORT), size=48)  # agents.rl.crop.CROP_KWARGS
    crops, _ = team.reset(seed=7)
    for r in range(3):
        np.testing.assert_array_equal(obs[3 + r], crops[f"robot_{r}"])
    rng = np.random.default_rng(0)
    for step in range(25):
        actions = rng.integers(3, size=6)
        obs, rewards, dones, infos = venv.step(actions)
        mine, rew, *_ = team.step({f"robot_{r}": int(actions[3 + r]) for r in range(3)})
        assert rewards[3:].tolist() == pytest.approx([rew[f"robot_{r}"] for r in range(3)])
        if step < 24:
            assert not dones.any()
            np.testing.assert_array_equal(obs[3], mine["robot_0"])
    assert dones.all()  # the budget ends every team, every robot at once
    for i in range(6):
        assert "terminal_observation" in infos[i] and infos[i]["TimeLimit.truncated"]
    np.testing.assert_array_equal(infos[3]["terminal_observation"], mine["robot_0"])


def test_the_team_vec_env_has_the_single_robots_spaces():
    single = make_training_vec_env("exactmap/Explore-v0", 1, 0, SHORT)
    team = make_team_vec_env("exactmap/Explore-v0", 1, 2, 0, SHORT)
    check_for_correct_spaces(team, single.observation_space, single.action_space)
    assert team.num_envs == 2


@pytest.mark.slow
def test_train_py_robots_trains_a_shared_policy_and_resumes(tmp_path):
    run = tmp_path / "team"
    common = {
        "env_id": "exactmap/Explore-v0",
        "env_kwargs": SHORT,
        "n_envs": 1,
        "robots": 2,
        "checkpoint_every": 32,
        "eval_every": 64,
        "eval_episodes": 1,
        "hyperparams": {"n_steps": 16, "batch_size": 16, "n_epochs": 1},
        "progress": False,
        "log": None,
    }
    train(run, total_steps=64, **common)
    config = json.loads((run / "config.json").read_text())
    assert config["robots"] == 2 and (run / "model.zip").is_file()
    assert latest_checkpoint(run)[1] == 64
    train(run, total_steps=96, resume=True, **common)
    assert latest_checkpoint(run)[1] == 96
    with pytest.raises(ValueError, match="config differs"):
        train(run, total_steps=128, resume=True, **{**common, "robots": 3})


@pytest.mark.parametrize(("settings", "message"), [({"algo": "dqn"}, "algo 'ppo'"), ({"robots": 0}, "robots")])
def test_settings_a_team_cannot_train_with_are_refused(tmp_path, settings, message):
    with pytest.raises(ValueError, match=message):
        train(tmp_path / "run", total_steps=16, env_id="exactmap/Explore-v0", progress=False, log=None,
              **{"robots": 2, **settings})  # fmt: skip
    assert not (tmp_path / "run").exists()
