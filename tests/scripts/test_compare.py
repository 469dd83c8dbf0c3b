"""evaluate.py --compare-with: the rows of another results folder of the same settings join the
tables as if they had been run here; other settings, missing episodes and folders that are not
results are refused by name, and nothing of the run is lost."""

from __future__ import annotations

import json
import shutil

import pytest

from agents.evaluation.runner import read_episodes


def run(evaluate, out, *extra, agents, episodes=3, kwargs='{"max_steps": 40}'):
    args = ["--agents", agents, "--episodes", str(episodes), "--out", str(out), "--env-kwargs", kwargs]
    return evaluate.main([*args, "--no-progress", *extra])


def table(path):
    """The summary's tables, without the note that names the compared folder, without the timing
    column (the one figure that two runs of the same episodes do not share) and without the
    calibration table (made from the per-step traces, which stay with the agents run here, as
    the plots do)."""
    text = path.read_text()
    start = text.find("**Calibration**")
    if start >= 0:
        text = text[:start] + text[text.index("**Paired", start) :]
    lines = [line for line in text.splitlines() if line.startswith("|")]
    timing = lines[0].split("|").index(" ms per step ")
    return [
        "|".join(cells[:timing] + cells[timing + 1 :]) if len(cells := line.split("|")) > timing + 1 else line
        for line in lines
    ]


@pytest.fixture
def published(command_of, tmp_path):
    evaluate = command_of("evaluate")
    both = tmp_path / "both"
    assert run(evaluate, both, agents="frontier,random") == 0
    return evaluate, both


def test_the_tables_equal_those_of_one_run_of_every_agent(published, tmp_path, capsys):
    evaluate, both = published
    alone = tmp_path / "alone"
    assert run(evaluate, alone, "--compare-with", str(both), agents="random") == 0
    assert table(alone / "summary.md") == table(both / "summary.md")  # frontier's rows first, as in both
    calibrated = (alone / "summary.md").read_text().split("**Calibration**")[1].split("**Paired")[0]
    assert "| random |" in calibrated and "| frontier |" not in calibrated  # from the traces run here
    note = (alone / "summary.md").read_text()
    assert f"The rows of frontier are those of `{both}`" in note
    assert [r["agent"] for r in read_episodes(alone / "episodes.csv")] == ["random"] * 3  # its own rows alone
    record = json.loads((alone / "run.json").read_text())
    assert record["compared_with"]["agents"] == ["frontier"] and record["compared_with"]["folder"] == str(both)
    assert (alone / "final_map_frontier.png").is_file()  # the compared agent's picture, in the tiles too


def test_an_agent_run_here_replaces_the_folders_rows_of_it(published, tmp_path):
    evaluate, both = published
    again = tmp_path / "again"
    assert run(evaluate, again, "--compare-with", str(both), agents="frontier") == 0
    assert table(again / "summary.md")[2].startswith("| random")  # the compared agent first, then this run's
    rows = [line for line in table(again / "summary.md") if line.startswith("| frontier | 3 |")]
    assert len(rows) == 1 and rows == [
        line for line in table(both / "summary.md") if line.startswith("| frontier | 3 |")
    ]


@pytest.mark.parametrize(
    ("extra", "kwargs", "message"),
    [
        (["--seed", "5"], '{"max_steps": 40}', "other settings (seed)"),
        ([], '{"max_steps": 50}', "other settings (env_kwargs)"),
        (["--episodes", "4"], '{"max_steps": 40}', "has 3 of this run's 4 episodes of 'frontier'"),
    ],
)
def test_other_settings_and_missing_episodes_are_refused(published, tmp_path, capsys, extra, kwargs, message):
    evaluate, both = published
    out = tmp_path / "other"
    args = ["--agents", "random", "--out", str(out), "--env-kwargs", kwargs, "--no-progress"]
    args += [*(["--episodes", "3"] if "--episodes" not in extra else []), *extra, "--compare-with", str(both)]
    with pytest.raises(SystemExit):
        evaluate.main(args)
    assert message in " ".join(capsys.readouterr().err.split())
    # The run's own episodes are kept: a rerun without --compare-with reports them.
    assert len(read_episodes(out / "episodes.csv")) == (4 if "--episodes" in extra else 3)


def test_a_folder_that_is_not_results_is_refused(published, tmp_path, capsys):
    evaluate, both = published
    bare = tmp_path / "bare"
    bare.mkdir()
    with pytest.raises(SystemExit):
        run(evaluate, tmp_path / "x", "--compare-with", str(bare), agents="random")
    assert "has no run.json" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        run(evaluate, tmp_path / "y", "--compare-with", str(tmp_path / "nowhere"), agents="random")
    assert "no such folder" in capsys.readouterr().err
    shutil.rmtree(bare)
