"""scripts/evaluate.py on the 3-D envs: the same seeded episodes for each 3-D agent, the 2-D
harness's rows, tables and plots, a rerun that skips what is there, and the 2-D options refused."""

from __future__ import annotations

import pytest

from agents.evaluation.explore3d import AGENTS3D, evaluate3d
from agents.evaluation.runner import read_episodes
from agents.registry import AGENTS3D_NAMES
from agents.rollout import COLUMNS

SHORT = {"world_kwargs": {"shape": (32, 32)}, "max_steps": 40}


def test_the_registry_names_the_3d_agents_and_the_command_line_the_3d_ids():
    import envs
    from agents.commands.evaluate import ENV3D_IDS

    assert tuple(AGENTS3D) == AGENTS3D_NAMES
    assert ENV3D_IDS == tuple(envs.ENV3D_IDS)  # spelt in the command for a --help that loads no env


def test_the_3d_evaluation_writes_the_harness_rows_and_a_rerun_skips_them(command_of, tmp_path, capsys):
    out = tmp_path / "e3d"
    argv = ["--env", "exactmap/ExploreDrone-v0", "--episodes", "2", "--out", str(out), "--no-progress",
            "--env-kwargs", '{"world_kwargs": {"shape": [32, 32]}, "max_steps": 40}']  # fmt: skip
    assert command_of("evaluate").main(argv) == 0
    rows = read_episodes(out / "episodes.csv")
    assert (out / "episodes.csv").read_text().splitlines()[0] == ",".join(COLUMNS)
    drone_agents = [a for a in AGENTS3D_NAMES if a != "ppo"]  # the shipped 3-D model is the ground robot's
    assert [(r["agent"], r["episode"], r["seed"]) for r in rows] == [(a, e, e) for a in drone_agents for e in (0, 1)]
    assert all(0.0 < r["coverage"] <= 1.0 and r["steps"] <= 40 for r in rows)
    for name in ("summary.md", "entropy.png", "coverage.png", "final_maps.png", "final_map_frontier3d.html",
                 "final_map_random.ply"):  # fmt: skip
        assert (out / name).is_file(), name
    assert "| frontier3d |" in capsys.readouterr().out
    again = evaluate3d(out, "exactmap/ExploreDrone-v0", episodes=2, env_kwargs=SHORT, progress=False)
    timed = {"wall_time_s", "decision_ms"}
    assert [{k: v for k, v in r.items() if k not in timed} for r in again] == [
        {k: v for k, v in r.items() if k not in timed} for r in rows
    ]


def test_the_same_seed_gives_the_same_rows(tmp_path):
    a = evaluate3d(tmp_path / "a", agents=("frontier3d",), episodes=1, env_kwargs=SHORT, progress=False)
    b = evaluate3d(tmp_path / "b", agents=("frontier3d",), episodes=1, env_kwargs=SHORT, progress=False)
    assert [r["entropy_auc"] for r in a] == [r["entropy_auc"] for r in b]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--agents", "infogain"], "--agents for the 3-D envs"),
        (["--gif"], "--gif"),
        (["--robots", "2"], "--robots"),
        (["--workers", "2"], "--workers"),
    ],
)
def test_two_d_options_are_refused_with_a_3d_env(command_of, tmp_path, capsys, extra, message):
    with pytest.raises(SystemExit):
        command_of("evaluate").main(["--env", "exactmap/Explore3D-v0", "--out", str(tmp_path / "x"), *extra])
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
