"""scripts/train.py: a tiny run end to end, resume from its checkpoint, and the saved model acts."""

from __future__ import annotations

import json
import os

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from agents import SB3Agent
from agents.rl.config import TrainConfig
from agents.rl.training import default_torch_threads, latest_checkpoint, read_learning_curve

TINY = ["--n-envs", "2", "--eval-every", "128", "--eval-episodes", "1", "--checkpoint-every", "128", "--no-progress"]


def test_train_saves_resumes_and_the_model_acts(command_of, tmp_path, monkeypatch):
    train = command_of("train")
    out = tmp_path / "run"
    env_kwargs = json.dumps({"max_steps": 40})
    args = ["--steps", "256", "--out", str(out), "--env-kwargs", env_kwargs, *TINY]
    assert train.main(args) == 0
    for name in ("config.json", "model.zip", "learning_curve.csv", "learning_curve.png"):
        assert (out / name).is_file(), name
    config = json.loads((out / "config.json").read_text())
    assert config["algo"] == "ppo" and config["env_kwargs"] == {"max_steps": 40} and "train.py" in config["command"]
    threads = (config["torch_threads"], config["torch_threads_update"])
    assert threads == (default_torch_threads("native"), os.cpu_count())
    assert latest_checkpoint(out)[1] == 256
    assert read_learning_curve(out)["timesteps"].tolist() == [128.0, 256.0]
    # config.json holds the config the command line became, and the folder reads back into it.
    recorded = TrainConfig.from_run(out)
    assert recorded == TrainConfig(out=out, total_steps=256, n_envs=2, env_kwargs={"max_steps": 40}, eval_every=128,
                                   eval_episodes=1, checkpoint_every=128, command=config["command"])  # fmt: skip

    # Pretend the run stopped after its first checkpoint, then resume it to a larger budget.
    (out / "checkpoints" / "model_256_steps.zip").unlink()
    assert train.main(["--steps", "384", "--out", str(out), "--env-kwargs", env_kwargs, "--resume", *TINY]) == 0
    assert latest_checkpoint(out)[1] == 384
    curve = read_learning_curve(out)["timesteps"].tolist()
    assert curve == [128.0, 256.0, 384.0]  # the evaluation before the checkpoint is kept, not repeated

    env = gym.make("exactmap/Explore-v0", max_steps=40)
    agent = SB3Agent.load(out, env)
    assert agent.model.num_timesteps == 384
    agent.reset(seed=0)
    obs, info = env.reset(seed=0)
    assert agent.act(obs, info) in (0, 1, 2)


def test_train_refuses_to_overwrite_or_to_resume_other_settings(command_of, tmp_path):
    train = command_of("train")
    out = tmp_path / "run"
    args = ["--steps", "128", "--out", str(out), "--env-kwargs", '{"max_steps": 20}', *TINY]
    assert train.main(args) == 0
    with pytest.raises(SystemExit):
        train.main(args)  # the folder holds a run already
    with pytest.raises(SystemExit):
        train.main(["--steps", "256", "--out", str(out), "--seed", "9", "--resume", *TINY])
    with pytest.raises(SystemExit):
        train.main(["--steps", "0", "--out", str(tmp_path / "other")])
    assert np.isfinite(read_learning_curve(out)["mean_return"]).all()


@pytest.mark.slow
def test_dqn_resumes_with_its_replay_buffer(command_of, tmp_path):
    train = command_of("train")
    out = tmp_path / "dqn"
    args = ["--algo", "dqn", "--out", str(out), "--env-kwargs", '{"max_steps": 30}', *TINY]
    assert train.main(["--steps", "256", *args]) == 0
    assert (out / "checkpoints" / "model_replay_buffer_256_steps.pkl").is_file()
    assert train.main(["--steps", "384", "--resume", *args]) == 0
    from stable_baselines3 import DQN

    model = DQN.load(out / "model.zip")
    model.load_replay_buffer(out / "replay_buffer.pkl")
    # 2 envs: about 384 / 2 entries; without the checkpoint's buffer only the last 128 steps (64).
    assert 180 < model.replay_buffer.size() <= 384 // 2
    agent = SB3Agent.load(out, gym.make("exactmap/Explore-v0", max_steps=30))
    assert agent.model.num_timesteps == 384


def test_crop_kwargs_reach_the_model_its_config_and_the_agent(command_of, tmp_path, capsys):
    train = command_of("train")
    out = tmp_path / "run"
    crop = ["--crop-kwargs", '{"overview": 3}']
    args = ["--steps", "128", "--out", str(out), "--env-kwargs", '{"max_steps": 20}', *crop, *TINY]
    assert train.main(args) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["crop_kwargs"] == {"size": 48, "rotate": True, "trail": True, "overview": 3}
    env = gym.make("exactmap/Explore-v0", max_steps=20)
    agent = SB3Agent.load(out, env)
    assert agent.model.observation_space.shape == (4, 48, 48)  # the crop's two layers, then the overview's
    agent.reset(seed=1)
    obs, info = env.reset(seed=1)
    assert agent.act(obs, info) in (0, 1, 2)
    # A resume must see the same crop: without the flag it is another run's setting.
    resume = ["--steps", "512", "--out", str(out), "--env-kwargs", '{"max_steps": 20}', "--resume", *TINY]
    with pytest.raises(SystemExit):
        train.main(resume)
    assert "crop_kwargs" in capsys.readouterr().err
    assert train.main([*resume, *crop]) == 0


@pytest.mark.parametrize(
    ("crop", "message"),
    [
        ('{"overveiw": 4}', "did you mean 'overview'"),
        ('{"overview": 0.5}', "overview must be 0"),
        ('{"size": 12}', "size must be >= 36"),
    ],
)
def test_bad_crop_kwargs_are_refused_by_name_before_any_file(command_of, tmp_path, capsys, crop, message):
    train = command_of("train")
    out = tmp_path / "run"
    with pytest.raises(SystemExit):
        train.main(["--steps", "128", "--out", str(out), "--crop-kwargs", crop, *TINY])
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_the_view_algorithm_refuses_crop_kwargs(command_of, tmp_path, capsys):
    train = command_of("train")
    args = ["--env", "exactmap/ExploreViews-v0", "--algo", "maskable-ppo", "--steps", "16"]
    with pytest.raises(SystemExit):
        train.main([*args, "--out", str(tmp_path / "run"), "--crop-kwargs", '{"overview": 4}', *TINY])
    assert "view-level observation" in capsys.readouterr().err


def test_an_evaluation_interval_past_the_run_evaluates_once_at_the_end_and_says_so(command_of, tmp_path, capsys):
    out = tmp_path / "short"
    argv = ["--steps", "128", "--n-envs", "2", "--eval-episodes", "1", "--no-progress", "--out", str(out)]
    assert command_of("train").main([*argv, "--env-kwargs", '{"max_steps": 40}']) == 0  # --eval-every 20000
    assert "evaluating once, at the end" in capsys.readouterr().err
    import numpy as np

    with np.load(out / "eval" / "evaluations.npz") as curve:
        assert curve["timesteps"][0] == 128  # (PPO's last rollout may run past the steps asked for)
    assert json.loads((out / "config.json").read_text())["eval_every"] == 128
