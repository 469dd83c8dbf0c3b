"""scripts/evaluate.py --robots: teams of robots on one map, every team planner on the same seeded
episodes, per team; the rows, tables and settings of a team's run, in this process and in workers."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from PIL import Image

from agents.evaluation.config import EvalConfig
from agents.evaluation.runner import evaluate, read_episodes
from agents.registry import TEAM_AGENTS
from agents.rollout import COLUMNS
from agents.team_rollout import TEAM_COLUMNS

SHORT = {"max_steps": 80}
EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"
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


@pytest.mark.parametrize("agent", ["frontier", "ppo"])
def test_one_robots_team_rows_are_the_single_envs(tmp_path, agent):
    # ppo: a single-robot agent made per robot on its seat (the shared policy) acts as in the single env
    team = evaluate(tmp_path / "team", robots=1, agents=(agent,), episodes=2, env_kwargs=SHORT, progress=False,
                    log=None)  # fmt: skip
    alone = evaluate(tmp_path / "alone", agents=(agent,), episodes=2, env_kwargs=SHORT, progress=False, log=None)
    for mine, theirs in zip(team, alone, strict=True):
        assert {k: v for k, v in mine.items() if k in COLUMNS and k not in TIMED} == {
            k: v for k, v in theirs.items() if k not in TIMED
        }


def test_single_robot_agents_run_one_per_robot_and_an_agent_that_cannot_is_refused(tmp_path):
    rows = evaluate(tmp_path / "ok", robots=2, agents=("random", "ppo"), episodes=1, env_kwargs=SHORT, progress=False,
                    log=None)  # fmt: skip
    assert [(r["agent"], r["robots"]) for r in rows] == [("random", 2), ("ppo", 2)]
    mine = f"{EXAMPLES / 'own_agent.py'}:WallBouncer"  # an agent of your own, one per robot
    rows = evaluate(tmp_path / "mine", robots=2, agents=(mine,), episodes=1, env_kwargs=SHORT, progress=False,
                    log=None)  # fmt: skip
    assert rows[0]["agent"] == mine and rows[0]["robots"] == 2 and rows[0]["robot_path_m"].count(";") == 1
    with pytest.raises(TypeError, match="'ppo-views' cannot act for one robot of a team"):
        evaluate(tmp_path / "views", robots=2, agents=("ppo-views",), episodes=1, progress=False, log=None)
    assert not (tmp_path / "views").exists()


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"robots": 2, "agents": ("nope",)}, "team planners"),
        ({"robots": 0}, "robots"),
        ({"robots": 2, "env_id": "exactmap/ExploreViews-v0"}, "single env"),
    ],
)
def test_settings_a_team_cannot_use_are_refused(tmp_path, settings, message):
    with pytest.raises(ValueError, match=message):
        evaluate(tmp_path / "run", episodes=1, progress=False, log=None, **settings)
    assert not (tmp_path / "run").exists()


def test_the_default_agents_of_a_team_are_every_team_planner_and_gif_animates_the_team(command_of, tmp_path):
    assert EvalConfig(robots=2).agents == TEAM_AGENTS
    out = tmp_path / "x"
    argv = ["--robots", "2", "--agents", "frontier-coord", "--episodes", "1", "--gif", "--no-progress"]
    assert command_of("evaluate").main([*argv, "--env-kwargs", '{"max_steps": 30}', "--out", str(out)]) == 0
    with Image.open(out / "episode0_frontier-coord.gif") as gif:
        assert gif.n_frames == 31  # the reset and every one of the 30 team steps (30 <= MAX_FRAMES)
    with pytest.raises(SystemExit):
        command_of("evaluate").main(["--agents", "frontier-coord", "--out", str(tmp_path / "y")])


def test_the_team_size_table_follows_from_the_rows():
    from agents.evaluation.teams import team_rows, team_table

    def row(agent, episode, t90, overlap=0.5):
        return {"agent": agent, "episode": episode, "t90_steps": t90, "overlap": overlap}

    runs = {
        1: [row("infogain", 0, 100, 0.0), row("infogain", 1, 200, 0.0), row("infogain", 2, None, 0.0)],
        2: [row("infogain", 0, 50), row("infogain", 1, 150), row("infogain", 2, 90),
            row("infogain-coord", 0, 40), row("infogain-coord", 1, 160), row("infogain-coord", 2, 80)],
    }  # fmt: skip
    records = {(r["agent"], r["robots"]): r for r in team_rows(runs, ["infogain", "infogain-coord"])}
    two = records[("infogain", 2)]
    assert two["paired"] == 2 and two["reached_90"] == 3
    assert two["t90_over_one"] == pytest.approx((50 / 100 + 150 / 200) / 2)
    assert two["speed_up"] == pytest.approx(150 / 100)  # the paired means: 150 one robot's, 100 the team's
    assert two["t90_steps"] == pytest.approx((50 + 150 + 90) / 3)
    coord = records[("infogain-coord", 2)]
    assert (coord["beats_uncoordinated"], coord["beats_of"]) == (2, 3)  # 40 < 50, 80 < 90; not 160 > 150
    assert math.isnan(coord["t90_over_one"])  # no one-robot run of infogain-coord here
    assert records[("infogain", 1)]["t90_over_one"] == 1.0
    table = team_table(list(records.values()))
    assert "| infogain | 2 | 3/3 | 96.7 | 0.625 | 1.5 | - | 0.5 |" in table
    assert "| infogain-coord | 2 | 3/3 | 93.3 | - | - | 2/3 (p" in table


def test_several_team_sizes_each_get_a_folder_and_one_table(command_of, tmp_path, capsys):
    out = tmp_path / "sizes"
    argv = ["--robots", "1,2", "--agents", "frontier", "--episodes", "2", "--out", str(out), "--no-progress"]
    assert command_of("evaluate").main([*argv, "--env-kwargs", '{"max_steps": 80}']) == 0
    assert (out / "k1" / "episodes.csv").is_file() and (out / "k2" / "episodes.csv").is_file()
    text = (out / "teams.md").read_text()
    assert "teams of 1, 2 robots" in text and "| frontier | 2 | " in text
    for bad in (["--robots", "0"], ["--robots", "2,2"], ["--robots", "a"]):
        with pytest.raises(SystemExit):
            command_of("evaluate").main([*bad, "--out", str(tmp_path / "bad")])
    assert "--robots takes distinct team sizes" in capsys.readouterr().err
