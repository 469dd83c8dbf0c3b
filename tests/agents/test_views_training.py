"""Training the view agent: a short maskable-ppo run, its checkpoint and resume, the agent loading it,
and the RL Zoo-format hyperparameter files of scripts/train.py --hyperparams."""

from __future__ import annotations

import json
import shutil
import textwrap
import zipfile

import gymnasium as gym
import pytest
import torch
import yaml
from sb3_contrib import MaskablePPO

import envs  # noqa: F401
from agents.commands.train import main
from agents.registry import make_agent
from agents.rl.sb3 import ALGORITHMS, DEFAULT_HYPERPARAMS, POLICIES
from agents.rl.training import latest_checkpoint, train
from agents.rl.views_agent import SHIPPED_VIEWS, ViewAgent, ViewPolicy, make_views_model, make_views_vec_env
from agents.rl.zoo import PACKAGED_DIR, load_zoo_hyperparams
from agents.rollout import run_episode
from envs.navigation.candidates import FEATURES


def train_main(argv: list[str]) -> int:
    """scripts/train.py's main() (:func:`agents.commands.train.main`), in this process."""
    return main(argv)


TINY = {"map_kwargs": {"shape": (32, 32)}, "max_steps": 60}
FAST = {"n_steps": 8, "batch_size": 16, "n_epochs": 1}


def short_run(env_kwargs, **extra):
    """train()'s settings of a short maskable-ppo run on a tiny view env."""
    return dict(
        env_id="exactmap/ExploreViews-v0",
        algo="maskable-ppo",
        n_envs=2,
        env_kwargs=env_kwargs,
        hyperparams=FAST,
        checkpoint_every=16,
        eval_every=16,
        eval_episodes=1,
        progress=False,
        log=None,
        **extra,
    )


def test_a_short_run_checkpoints_resumes_and_loads_as_an_agent(tmp_path):
    run = tmp_path / "run"
    common = short_run(TINY)
    train(run, total_steps=32, **common)
    config = json.loads((run / "config.json").read_text())
    assert config["algo"] == "maskable-ppo" and config["vec"] == "dummy"
    assert config["hyperparams"] == {**DEFAULT_HYPERPARAMS["maskable-ppo"], **FAST}
    assert latest_checkpoint(run)[1] == 32
    assert (run / "learning_curve.csv").read_text().count("\n") >= 2
    train(run, total_steps=48, resume=True, **common)
    assert latest_checkpoint(run)[1] == 48
    model = MaskablePPO.load(run / "model.zip", device="cpu")
    assert model.num_timesteps == 48 and isinstance(model.policy, ViewPolicy)

    env = gym.make("exactmap/Explore-v0", **TINY)
    agent = ViewAgent.load(run, env)
    row = run_episode(env, agent, seed=3).row
    assert row["steps"] >= 1 and agent.driver.decisions >= 1


def test_the_agent_refuses_a_model_of_other_views():
    venv = make_views_vec_env("exactmap/ExploreViews-v0", 1, 0, {**TINY, "n_candidates": 8})
    model = make_views_model(venv, seed=0, **FAST)
    with pytest.raises(ValueError, match="view settings it was trained with"):
        ViewAgent(gym.make("exactmap/Explore-v0", **TINY), model, {"n_candidates": 16})
    ViewAgent(gym.make("exactmap/Explore-v0", **TINY), model, {"n_candidates": 8})  # as trained


def test_the_packaged_files_are_valid_for_their_algorithms():
    files = sorted(PACKAGED_DIR.glob("*.yml"))
    assert {f.stem for f in files} >= {"ppo", "maskable-ppo"}
    for file in files:
        for env_id in yaml.safe_load(file.read_text()):
            entry = load_zoo_hyperparams(file, env_id, ALGORITHMS[file.stem], POLICIES[file.stem])
            assert entry.n_timesteps and entry.n_envs and entry.hyperparams
    ppo = load_zoo_hyperparams(PACKAGED_DIR / "ppo.yml", "exactmap/Explore-v0", ALGORITHMS["ppo"], "CnnPolicy")
    assert ppo.hyperparams == DEFAULT_HYPERPARAMS["ppo"]  # the file says what the shipped PPO used


def test_train_py_hyperparams_override_the_defaults(tmp_path):
    path = tmp_path / "hp.yml"
    path.write_text(
        textwrap.dedent(
            """
        exactmap/ExploreViews-v0:
          n_timesteps: 16
          n_envs: 2
          policy: ViewPolicy
          n_steps: 8
          batch_size: 16
          n_epochs: 1
          learning_rate: 0.001
        """
        )
    )
    out = tmp_path / "run"
    argv = ["--env", "exactmap/ExploreViews-v0", "--algo", "maskable-ppo", "--hyperparams", str(path)]
    argv += ["--env-kwargs", json.dumps(TINY), "--eval-every", "1000", "--out", str(out), "--no-progress"]
    assert train_main(argv) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["hyperparams"]["learning_rate"] == 0.001 and config["hyperparams"]["n_steps"] == 8
    assert config["hyperparams"]["gamma"] == DEFAULT_HYPERPARAMS["maskable-ppo"]["gamma"]  # not in the file
    assert config["total_steps"] == 16 and config["n_envs"] == 2


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("exactmap/ExploreViews-v0:\n  n_stepz: 8\n", "unknown key 'n_stepz'"),
        ("exactmap/ExploreViews-v0:\n  policy: MlpPolicy\n", "'policy' must be 'ViewPolicy'"),
        ("exactmap/ExploreViews-v0:\n  learning_rate: lin_3e-4\n", "'learning_rate' must be a number"),
        ("exactmap/ExploreViews-v0:\n  policy_kwargs: dict(net_arch=[64])\n", "'policy_kwargs' must be a mapping"),
        ("exactmap/ExploreViews-v0:\n  n_timesteps: -5\n", "'n_timesteps' must be a positive whole number"),
        ("exactmap/ExploreViews-v0:\n  normalize: true\n", "unknown key 'normalize'"),
        ("exactmap/Explore-v0:\n  n_steps: 8\n", "no entry for 'exactmap/ExploreViews-v0'"),
        ("- just a list\n", "must map env ids"),
        ("exactmap/ExploreViews-v0: [1, 2\n", "is not a YAML file"),
    ],
)
def test_a_bad_hyperparameter_file_is_refused_naming_what_is_wrong(tmp_path, capsys, text, message):
    path = tmp_path / "hp.yml"
    path.write_text(text)
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_info:
        train_main(
            [
                "--env",
                "exactmap/ExploreViews-v0",
                "--algo",
                "maskable-ppo",
                "--hyperparams",
                str(path),
                "--out",
                str(out),
            ]
        )
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()  # refused before anything is written


def test_the_shipped_view_model_loads_and_is_checked_against_its_hash(tmp_path, monkeypatch):
    import agents.rl.modelfiles as mf

    assert mf.file_sha256(SHIPPED_VIEWS / "model.zip") == mf.SHIPPED_VIEWS_SHA256
    assert (SHIPPED_VIEWS / "model.zip").stat().st_size < 5_000_000  # a few MB
    env = gym.make("exactmap/Explore-v0")
    assert isinstance(make_agent("ppo-views", env), ViewAgent)
    copy = tmp_path / "ppo-views"
    shutil.copytree(SHIPPED_VIEWS, copy)
    with zipfile.ZipFile(copy / "model.zip", "a") as archive:  # still an SB3 archive, no longer the shipped one
        archive.writestr("extra.txt", "changed after release")
    monkeypatch.setattr(mf, "SHIPPED_VIEWS_DIR", copy.resolve())
    with pytest.raises(ValueError, match="SHA-256"):
        ViewAgent.load(copy, env)


def test_relative_rows_compare_each_valid_slot_with_the_others():
    venv = make_views_vec_env("exactmap/ExploreViews-v0", 1, 0, TINY)
    model = make_views_model(venv, seed=0, **FAST)  # new models read relative rows
    extractor = model.policy.features_extractor
    assert extractor.relative
    k, f = extractor.k, len(FEATURES)
    rows = torch.zeros(1, k, f)
    rows[0, :3, 0] = torch.tensor([1.0, 3.0, 2.0])  # "ahead" of three valid slots
    rows[0, :3, -1] = 1.0
    rows[0, 3, 0] = 9.0  # an invalid slot's value takes no part
    inputs = extractor.row_inputs(rows.flatten(1))
    assert inputs.shape == (1, k, 3 * f)
    assert torch.equal(inputs[0, :, :f], rows[0])
    assert inputs[0, :3, f].tolist() == [-2.0, 0.0, -1.0]  # against the largest valid
    assert inputs[0, :3, 2 * f].tolist() == [0.0, 2.0, 1.0]  # against the smallest valid
    assert inputs[0, 3:, f : 2 * f].abs().sum() == 0 and inputs[0, 3:, 2 * f : 3 * f - 1].abs().sum() == 0
    assert torch.allclose(inputs[0, :, -1], torch.arange(k) / k)  # the rank in place of a second flag
