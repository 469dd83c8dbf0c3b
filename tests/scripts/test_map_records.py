"""Scale as data (issue 28, item 3): a run's run.json (evaluation) and config.json (training) hold
the maps' source, shape, resolution and origin as fields, not only a sentence."""

from __future__ import annotations

import json

from agents.evaluation.runner import evaluate


def test_an_evaluations_record_holds_the_maps_geometry(tmp_path):
    settings = {"max_steps": 10, "map_kwargs": {"shape": (40, 48)}}
    evaluate(tmp_path / "run", agents=("random",), episodes=1, env_kwargs=settings, progress=False, log=None)
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    assert record["map_geometry"] == [
        {"source": "generator", "generator": "rooms", "map_kwargs": {"shape": [40, 48]}, "shape": [40, 48],
         "resolution_m": 0.1, "origin_m": [0.0, 0.0]}
    ]  # fmt: skip


def test_a_trainings_config_holds_the_maps_geometry(command_of, tmp_path):
    out = tmp_path / "train"
    argv = ["--steps", "64", "--n-envs", "2", "--eval-every", "64", "--eval-episodes", "1", "--no-progress"]
    assert command_of("train").main([*argv, "--env-kwargs", '{"max_steps": 20}', "--out", str(out)]) == 0
    geometry = json.loads((out / "config.json").read_text())["map_geometry"]
    assert geometry[0]["source"] == "generator" and geometry[0]["shape"] == [64, 64]
    assert geometry[0]["resolution_m"] == 0.1 and geometry[0]["origin_m"] == [0.0, 0.0]
