"""The run configs the scripts parse into (TrainConfig, EvalConfig and the others): frozen, misspelt
keys refused with the closest field, bad values refused by name, the scripts' defaults read from
them, and a JSON record that reads back into the same config."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from agents.benchmark.config import BenchmarkConfig
from agents.commands import evaluate as evaluate_command
from agents.commands import map_log as map_log_command
from agents.commands import train as train_command
from agents.commands.reproduce_paper import PaperConfig
from agents.commands.soak import SoakConfig
from agents.evaluation.config import EvalConfig
from agents.evaluation.runner import evaluate
from agents.maplog.config import MapLogConfig
from agents.registry import AGENTS
from agents.rl.config import ALGORITHM_NAMES, TrainConfig
from agents.rl.training import train

CONFIGS = [TrainConfig, EvalConfig, BenchmarkConfig, PaperConfig, SoakConfig]


@pytest.mark.parametrize("cls", CONFIGS)
def test_a_config_is_frozen_and_reads_back_from_its_json(cls):
    config = cls()
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.seed = 1  # type: ignore[misc]
    assert cls.from_dict(json.loads(config.to_json())) == config


def test_the_map_log_config_reads_back_from_its_json(tmp_path):
    config = MapLogConfig(log=tmp_path / "x.log", methods=["exact"], json_path=str(tmp_path / "r.json"))
    assert config.methods == ("exact",) and config.json_path == tmp_path / "r.json"
    assert MapLogConfig.from_dict(json.loads(config.to_json())) == config


@pytest.mark.parametrize(
    ("cls", "key", "closest"),
    [
        (TrainConfig, "total_step", "total_steps"),
        (TrainConfig, "n_env", "n_envs"),
        (EvalConfig, "episode", "episodes"),
        (EvalConfig, "agent", "agents"),
        (BenchmarkConfig, "quik", "quick"),
    ],
)
def test_a_misspelt_key_is_refused_with_the_closest_field(cls, key, closest):
    with pytest.raises(TypeError, match=f"did you mean '{closest}'"):
        cls.from_dict({key: 1})


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"algo": "ppoo"}, f"algo must be one of {sorted(ALGORITHM_NAMES)}, got 'ppoo'"),
        ({"vec": "threads"}, "vec must be one of"),
        ({"n_envs": 0}, "n_envs must be a positive integer, got 0"),
        ({"total_steps": 0}, "total_steps must be a positive integer"),
        ({"eval_every": 1.5}, "eval_every must be a positive integer"),
        ({"torch_threads": 0}, "torch_threads must be a positive integer or None"),
        ({"teacher_noise": "loud"}, "teacher_noise must be one of ['sampled', 'none']"),
        ({"teacher_workers": 0}, "teacher_workers must be an integer of at least 1"),
    ],
)
def test_a_bad_train_value_is_refused_by_name(settings, message):
    with pytest.raises(ValueError) as caught:
        TrainConfig(**settings)
    assert message in str(caught.value)


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"agents": ("frontier", "magic")}, f"agents must be distinct names from {sorted(AGENTS)}"),
        ({"agents": ("frontier", "frontier")}, "agents must be distinct names"),
        ({"episodes": 0}, "episodes must be a positive integer, got 0"),
        ({"backend": "slurm"}, "backend must be one of ['local', 'ray'], got 'slurm'"),
        ({"workers": 0}, "workers must be a positive integer or None"),
        ({"ray_address": "auto"}, "ray_address applies to backend='ray' only"),
    ],
)
def test_a_bad_evaluation_value_is_refused_by_name(settings, message):
    with pytest.raises(ValueError) as caught:
        EvalConfig(**settings)
    assert message in str(caught.value)


def test_train_and_evaluate_refuse_a_misspelt_keyword_before_any_file(tmp_path):
    with pytest.raises(TypeError, match="did you mean 'total_steps'"):
        train(tmp_path / "run", total_step=128, log=None)
    with pytest.raises(TypeError, match="did you mean 'episodes'"):
        evaluate(tmp_path / "eval", episode=1, log=None)
    assert not list(tmp_path.iterdir())


def test_keywords_beside_a_config_replace_its_fields():
    config = TrainConfig(out="a", n_envs=2)
    assert config.replace(seed=3) == TrainConfig(out=Path("a"), n_envs=2, seed=3)
    with pytest.raises(TypeError, match="did you mean 'seed'"):
        config.replace(sed=3)


def test_the_scripts_defaults_are_the_configs():
    def defaults(parser):
        return {a.dest: a.default for a in parser._actions}

    train_defaults = defaults(train_command.build_parser())
    for dest, name in (("env", "env_id"), ("algo", "algo"), ("seed", "seed"), ("out", "out"),
                       ("checkpoint_every", "checkpoint_every"), ("eval_every", "eval_every"),
                       ("eval_episodes", "eval_episodes"), ("vec", "vec"), ("teacher_epochs", "teacher_epochs"),
                       ("teacher_noise", "teacher_noise"), ("teacher_workers", "teacher_workers")):  # fmt: skip
        assert train_defaults[dest] == TrainConfig.default(name), dest
    eval_defaults = defaults(evaluate_command.build_parser())
    assert eval_defaults["agents"] == ",".join(EvalConfig.default("agents"))
    for dest, name in (("env", "env_id"), ("episodes", "episodes"), ("out", "out"), ("ppo_model", "ppo_model"),
                       ("backend", "backend")):  # fmt: skip
        assert eval_defaults[dest] == EvalConfig.default(name), dest
    map_defaults = defaults(map_log_command.build_parser())
    assert map_defaults["ism"] == ",".join(MapLogConfig.default("methods"))
    assert (map_defaults["resolution_m"], map_defaults["prior"]) == (0.05, MapLogConfig.default("prior"))


def test_a_train_command_line_becomes_its_config(tmp_path):
    parser = train_command.build_parser()
    args = parser.parse_args(["--out", str(tmp_path / "r"), "--n-envs", "2", "--env-kwargs", '{"max_steps": 9}'])
    config = train_command.config_from_args(parser, args, "python scripts/train.py ...")
    assert config == TrainConfig(out=tmp_path / "r", n_envs=2, env_kwargs={"max_steps": 9}, command=config.command)
    assert config.total_steps == TrainConfig.default("total_steps")  # no --steps: the config's default


def test_train_takes_a_config_and_its_folder_reads_back_into_it(tmp_path):
    config = TrainConfig(out=tmp_path / "run", total_steps=128, n_envs=2, env_kwargs={"max_steps": 20},
                         checkpoint_every=128, eval_every=128, eval_episodes=1)  # fmt: skip
    assert train(config, progress=False, log=None) == tmp_path / "run" / "model.zip"
    assert TrainConfig.from_run(tmp_path / "run") == config
    record = json.loads((tmp_path / "run" / "config.json").read_text())
    assert "out" not in record["config"]  # the folder is where the record lies (a moved folder still reads)
    with pytest.raises(FileExistsError):
        train(config, progress=False, log=None)  # the folder holds a run: resume=True continues it
    # PPO trains whole rollouts (128 steps x 2 envs): the first session reached 256 steps.
    assert train(config.replace(total_steps=512, resume=True), progress=False, log=None).is_file()
