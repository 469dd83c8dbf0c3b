"""scripts/train.py on the 3-D ids: a tiny run in the 2.5-D crop, its record, the model acting in
the 3-D harness, and the settings the 3-D ids do not take refused by name."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from agents.evaluation.explore3d import evaluate3d
from agents.rl.crop import crop_settings
from agents.rl.sb3 import SB3Agent3D, make_training_vec_env

TINY = ["--n-envs", "2", "--eval-every", "128", "--eval-episodes", "1", "--checkpoint-every", "128", "--no-progress"]
SMALL = {"world_kwargs": {"shape": [32, 32]}, "max_steps": 30}


@pytest.fixture(scope="module")
def run3d(tmp_path_factory):
    from agents.commands import train

    out = tmp_path_factory.mktemp("train3d") / "run"
    argv = ["--env", "exactmap/ExploreDrone-v0", "--steps", "256", "--out", str(out), "--env-kwargs",
            json.dumps(SMALL), *TINY]  # fmt: skip
    assert train.main(argv) == 0
    return out


def test_a_3d_run_records_its_crop_its_batch_and_its_worlds(run3d):
    config = json.loads((run3d / "config.json").read_text())
    assert config["env_id"] == "exactmap/ExploreDrone-v0" and config["crop_kwargs"] == {"size": 48}
    assert config["vec"] == "dummy"  # the 3-D ids train on single envs in their crop
    (geometry,) = config["map_geometry"]
    assert geometry["source"] == "generator" and geometry["world_kwargs"] == {"shape": [32, 32]}
    assert geometry["shape"][1:] == [32, 32] and geometry["resolution_m"] == 0.1
    for name in ("model.zip", "learning_curve.csv"):
        assert (run3d / name).is_file(), name


def test_the_model_acts_in_the_3d_env_and_in_its_harness(run3d, tmp_path):
    env = gym.make("exactmap/ExploreDrone-v0", **SMALL)
    agent = SB3Agent3D.load(run3d, env)
    obs, _ = env.reset(seed=0)
    agent.reset(seed=0)
    actions = [agent.act(obs)]
    for _ in range(5):
        obs, *_ = env.step(actions[-1])
        actions.append(agent.act(obs))
    assert all(env.action_space.contains(a) for a in actions)
    rows = evaluate3d(tmp_path / "e", "exactmap/ExploreDrone-v0", ("ppo",), 2, env_kwargs=SMALL, progress=False,
                      ppo_model=run3d)  # fmt: skip
    assert [r["agent"] for r in rows] == ["ppo", "ppo"] and (tmp_path / "e" / "final_map_ppo.ply").is_file()
    again = evaluate3d(tmp_path / "f", "exactmap/ExploreDrone-v0", ("ppo",), 2, env_kwargs=SMALL, progress=False,
                       ppo_model=run3d)  # fmt: skip
    assert [r["entropy_auc"] for r in again] == [r["entropy_auc"] for r in rows]  # seeded: the same episodes


def test_a_2d_model_or_another_3d_ids_is_refused_by_the_3d_agent(run3d):
    from agents.registry import SHIPPED_PPO

    with pytest.raises(ValueError, match="not of a 3-D id"):
        SB3Agent3D.load(SHIPPED_PPO, gym.make("exactmap/Explore3D-v0", **SMALL))
    with pytest.raises(ValueError, match="not of exactmap/Explore3D-v0"):  # the drone's model, on the ground
        SB3Agent3D.load(run3d, gym.make("exactmap/Explore3D-v0", **SMALL))


def test_what_the_3d_ids_do_not_take_is_refused_by_name():
    with pytest.raises(TypeError, match="unknown crop setting"):
        crop_settings({"rotate": False}, "exactmap/Explore3D-v0")
    with pytest.raises(ValueError, match="size must be at least 36"):
        crop_settings({"size": 20}, "exactmap/Explore3D-v0")
    with pytest.raises(ValueError, match="vec='ray'"):
        make_training_vec_env("exactmap/Explore3D-v0", 2, vec="ray")
    venv = make_training_vec_env("exactmap/Explore3D-v0", 2, env_kwargs=SMALL)
    obs = venv.reset()
    assert obs.shape == (2, 4, 48, 48) and obs.dtype == np.uint8
    venv.close()
