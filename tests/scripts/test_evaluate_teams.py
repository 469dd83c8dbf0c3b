"""scripts/evaluate.py --robots: teams of robots on one map, every team planner on the same seeded
episodes, per team; the rows, tables and settings of a team's run, in this process and in workers."""

from __future__ import annotations

import pytest

from agents.evaluation.config import EvalConfig
from agents.evaluation.runner import evaluate, read_episodes
from agents.registry import TEAM_AGENTS
from agents.rollout import COLUMNS
from agents.team_rollout import TEAM_COLUMNS

SHORT = {"max_steps": 80}
TIMED = {"wall_time_s", "decision_ms"}


def test_the_team_agents_are_the_team_planners():
    from agents.planning.team import TEAM_PLANNERS

    assert set(TEAM_AGENTS) == set(TEAM_PLANNERS)


def test_a_teams_evaluation_writes_team_rows_and_the_overlap_in_its_tables(command_of, tmp_path, capsys):
    evaluate_cmd = command_of("evaluate")
    out = tmp_path / "team"
    argv = ["--robots", "2", "--agents", "frontier,frontier-coord", "--episodes", "2", "--out", str(out)]
    assert evaluate_cmd.main([*argv, "--env-kwargs", '{"max_steps": 80}', "--no-progress"]) == 0
    rows = read_episodes(out / "episodes.csv")
    assert (out / "episodes.csv").read_text().splitlines()[0] == ",".join(COLUMNS + TEAM_COLUMNS)
    assert [(r["agent"], r["episode"]) for r in rows] == [
        (a, e) for a in ("frontier", "frontier-coord") for e in (0, 1)
    ]
    assert all(r["robots"] == 2 and 0.0 <= r["overlap"] <= 1.0 and r["robot_path_m"].count(";") == 1 for r in rows)
    summary = (out / "summary.md").read_text()
    assert "teams of 2 robots on one map" in summary and "| overlap |" in summary
    assert (out / "final_map_frontier-coord.png").is_file()
    assert "teams of 2 robots" in capsys.readouterr().out


def test_a_teams_rows_do_not_depend_on_the_workers_and_another_team_size_is_refused(tmp_path):
    settings = {"robots": 2, "agents": ("infogain-coord",), "episodes": 2, "env_kwargs": SHORT}
    here = evaluate(tmp_path / "here", progress=False, log=None, **settings)
    there = evaluate(tmp_path / "there", progress=False, log=None, workers=2, **settings)
    assert [{k: v for k, v in r.items() if k not in TIMED} for r in here] == [
        {k: v for k, v in r.items() if k not in TIMED} for r in there
    ]
    with pytest.raises(ValueError, match="robots"):
        evaluate(tmp_path / "here", progress=False, log=None, **{**settings, "robots": 3})


def test_one_robots_team_rows_are_the_single_envs(tmp_path):
    team = evaluate(tmp_path / "team", robots=1, agents=("frontier",), episodes=2, env_kwargs=SHORT, progress=False,
                    log=None)  # fmt: skip
    alone = evaluate(tmp_path / "alone", agents=("frontier",), episodes=2, env_kwargs=SHORT, progress=False, log=None)
    for mine, theirs in zip(team, alone, strict=True):
        assert {k: v for k, v in mine.items() if k in COLUMNS and k not in TIMED} == {
            k: v for k, v in theirs.items() if k not in TIMED
        }


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"robots": 2, "agents": ("ppo",)}, "team planners"),
        ({"robots": 0}, "robots"),
        ({"robots": 2, "env_id": "exactmap/ExploreViews-v0"}, "single env"),
    ],
)
def test_settings_a_team_cannot_use_are_refused(tmp_path, settings, message):
    with pytest.raises(ValueError, match=message):
        evaluate(tmp_path / "run", episodes=1, progress=False, log=None, **settings)
    assert not (tmp_path / "run").exists()


def test_the_default_agents_of_a_team_are_every_team_planner_and_gif_is_refused(command_of, tmp_path, capsys):
    assert EvalConfig(robots=2).agents == TEAM_AGENTS
    with pytest.raises(SystemExit):
        command_of("evaluate").main(["--robots", "2", "--gif", "--out", str(tmp_path / "x")])
    assert "--gif" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        command_of("evaluate").main(["--agents", "frontier-coord", "--out", str(tmp_path / "y")])
