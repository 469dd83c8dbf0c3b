"""scripts/evaluate.py: every documented file and column, and a rerun after an interruption keeps what was done."""

from __future__ import annotations

import csv
import json
import shutil

import pytest

import agents.rollout as rollout
from agents.evaluation.config import EvalConfig
from agents.evaluation.runner import evaluate as evaluate_rows
from agents.evaluation.runner import read_episodes
from agents.registry import SHIPPED_PPO, SHIPPED_VIEWS
from agents.rollout import COLUMNS

REQUIRED = [
    "agent",
    "env_id",
    "seed",
    "steps",
    "final_entropy_bits",
    "entropy_auc",
    "coverage",
    "t90_steps",
    "path_length_m",
    "brier",
    "collisions",
]


def run(evaluate, out, *extra, agents="random,frontier", episodes=2):
    args = ["--agents", agents, "--episodes", str(episodes), "--out", str(out)]
    return evaluate.main([*args, "--env-kwargs", '{"max_steps": 60}', "--no-progress", *extra])


def test_evaluate_writes_every_file_with_the_documented_columns(command_of, tmp_path, capsys):
    evaluate = command_of("evaluate")
    out = tmp_path / "eval"
    assert run(evaluate, out) == 0
    for name in (
        "episodes.csv",
        "summary.csv",
        "summary.md",
        "entropy.png",
        "coverage.png",
        "final_maps.png",
        "run.json",
        "final_map_random.png",
        "final_map_frontier.png",
    ):
        assert (out / name).is_file(), name
    with open(out / "episodes.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
    assert set(REQUIRED) <= set(reader.fieldnames) and reader.fieldnames == COLUMNS
    for agent in ("random", "frontier"):
        for episode in (0, 1):
            assert (out / "traces" / agent / f"{episode}.npz").is_file()
    assert sorted((r["agent"], r["seed"]) for r in rows) == [
        ("frontier", "0"),
        ("frontier", "1"),
        ("random", "0"),
        ("random", "1"),
    ]
    assert all(r["env_id"] == "exactmap/Explore-v0" for r in rows)
    with open(out / "summary.csv", newline="") as fh:
        summary = list(csv.DictReader(fh))
    assert {"agent", "metric", "mean", "ci95_low", "ci95_high", "n"} == set(summary[0])
    cov = {r["agent"]: r for r in summary if r["metric"] == "coverage"}
    assert float(cov["random"]["ci95_low"]) <= float(cov["random"]["mean"]) <= float(cov["random"]["ci95_high"])
    md = (out / "summary.md").read_text()
    assert "| random | 2 |" in md and "| frontier | 2 |" in md and "| frontier | 2/2 (p" in md
    assert "summary.md" in capsys.readouterr().out
    # Same episodes for every agent: the same seeds give the same maps.
    names = {(r["seed"], r["map_name"]) for r in rows}
    assert len(names) == 2
    # run.json holds the config the command line became, and the folder reads back into it.
    config = EvalConfig.from_run(out)
    assert (config.agents, config.episodes, config.env_kwargs) == (("random", "frontier"), 2, {"max_steps": 60})
    assert config.out == out and "evaluate.py" in config.command
    assert evaluate_rows(config, progress=False, log=None) == read_episodes(out / "episodes.csv")  # nothing to redo


def test_a_rerun_after_an_interruption_keeps_finished_episodes(command_of, tmp_path, monkeypatch):
    evaluate = command_of("evaluate")
    out = tmp_path / "eval"
    real = rollout.run_episode
    calls = []

    def interrupted(*args, **kwargs):
        if len(calls) == 3:
            raise KeyboardInterrupt
        calls.append(args[2])
        return real(*args, **kwargs)

    monkeypatch.setattr(rollout, "run_episode", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run(evaluate, out)
    done = read_episodes(out / "episodes.csv")
    assert [(r["agent"], r["episode"]) for r in done] == [("random", 0), ("random", 1), ("frontier", 0)]
    before = {(r["agent"], r["episode"]): r for r in done}

    monkeypatch.setattr(rollout, "run_episode", lambda *a, **k: (calls.append(a[2]), real(*a, **k))[1])
    calls.clear()
    assert run(evaluate, out) == 0
    assert calls == [1]  # only frontier's second episode was left
    after = read_episodes(out / "episodes.csv")
    assert len(after) == 4
    for key, row in before.items():
        assert next(r for r in after if (r["agent"], r["episode"]) == key) == row
    # Another seed, or another PPO model, into the same folder is refused: the results would mix.
    other = tmp_path / "other-model"
    shutil.copytree(SHIPPED_PPO, other)
    with open(other / "model.zip", "ab") as fh:
        fh.write(b"\0")  # another model file: the fingerprint differs
    with pytest.raises(SystemExit):
        run(evaluate, out, "--seed", "5")
    assert run(evaluate, out, agents="ppo", episodes=1) == 0  # the shipped model joins the folder
    with pytest.raises(SystemExit):
        run(evaluate, out, "--ppo-model", str(other), agents="ppo", episodes=1)
    assert json.loads((out / "run.json").read_text())["settings"]["seed"] == 0


@pytest.mark.slow
def test_views_model_runs_another_view_model_and_a_folder_keeps_to_one(command_of, tmp_path):
    evaluate = command_of("evaluate")
    copy, other = tmp_path / "copy", tmp_path / "other"
    shutil.copytree(SHIPPED_VIEWS, copy)  # the same model, elsewhere
    shutil.copytree(SHIPPED_VIEWS, other)
    with open(other / "model.zip", "ab") as fh:
        fh.write(b"\0")
    shipped_out, copy_out = tmp_path / "shipped", tmp_path / "copied"
    assert run(evaluate, shipped_out, agents="ppo-views", episodes=1) == 0
    assert run(evaluate, copy_out, "--views-model", str(copy), agents="ppo-views", episodes=1) == 0
    [a], [b] = read_episodes(shipped_out / "episodes.csv"), read_episodes(copy_out / "episodes.csv")
    assert {k: v for k, v in a.items() if k not in ("wall_time_s", "decision_ms")} == {
        k: v for k, v in b.items() if k not in ("wall_time_s", "decision_ms")
    }
    recorded = json.loads((copy_out / "run.json").read_text())["settings"]
    assert recorded["views_model"].startswith("sha256:") and "ppo_model" not in recorded
    with pytest.raises(SystemExit):  # another view model into the folder: its rows would mix
        run(evaluate, copy_out, "--views-model", str(other), agents="ppo-views", episodes=2)
    assert len(read_episodes(copy_out / "episodes.csv")) == 1
    assert run(evaluate, copy_out, agents="random,ppo-views", episodes=1) == 0  # the same model, shipped


def test_bad_arguments_are_refused(command_of, tmp_path):
    evaluate = command_of("evaluate")
    with pytest.raises(SystemExit):
        run(evaluate, tmp_path / "typo", "--env", "exactmap/Explor-v0")
    assert not (tmp_path / "typo").exists()  # nothing recorded, so the corrected command can use the folder
    with pytest.raises(SystemExit):
        evaluate.main(["--agents", "random,nobody", "--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        evaluate.main(["--episodes", "0", "--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        evaluate.main(["--map-dir", str(tmp_path / "missing"), "--out", str(tmp_path)])
