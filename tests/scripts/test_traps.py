"""Script behaviours that trapped a new user, each as a test that failed on the former behaviour."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from agents.evaluation.runner import evaluate
from agents.rl.training import latest_checkpoint
from envs.data import DATA_ENV, data_dir

README = Path(__file__).resolve().parents[2] / "README.md"
TINY = ["--n-envs", "2", "--eval-every", "100000", "--checkpoint-every", "100000", "--env-kwargs", '{"max_steps": 20}']


def test_a_session_shorter_than_a_rollout_leaves_a_checkpoint_and_resume_says_which(command_of, tmp_path, capsys):
    train = command_of("train")
    out = tmp_path / "run"
    # 100 steps, far below the checkpoint interval and one rollout (128 x 2): still a checkpoint.
    assert train.main(["--steps", "100", "--out", str(out), "--no-progress", *TINY]) == 0
    found = latest_checkpoint(out)
    assert found is not None and found[1] == 256  # the rollout it finished
    err = capsys.readouterr().err
    # Without a bar the progress comes as plain lines, with the mean return and the speed.
    assert re.search(r"trained to 256 steps: (return -?\d+\.\d+|no episode finished yet).*\d+ steps/s", err)
    assert train.main(["--steps", "512", "--out", str(out), "--resume", "--no-progress", *TINY]) == 0
    assert f"from {found[0]} (256 steps trained)" in capsys.readouterr().err
    assert latest_checkpoint(out)[1] == 512


def test_resume_to_a_total_already_trained_is_refused_and_changes_nothing(command_of, tmp_path, capsys):
    train = command_of("train")
    out = tmp_path / "run"
    assert train.main(["--steps", "256", "--out", str(out), "--no-progress", *TINY]) == 0
    config = (out / "config.json").read_bytes()
    for steps in ("256", "128"):
        with pytest.raises(SystemExit):
            train.main(["--steps", steps, "--out", str(out), "--resume", "--no-progress", *TINY])
        assert "has trained 256 steps already" in capsys.readouterr().err
        assert (out / "config.json").read_bytes() == config  # never rewritten to a smaller total
    assert json.loads(config)["total_steps"] == 256


def test_bad_env_settings_in_train_leave_no_run_behind(command_of, tmp_path, capsys):
    train = command_of("train")
    out = tmp_path / "run"
    with pytest.raises(SystemExit):
        train.main(
            ["--steps", "64", "--out", str(out), "--env-kwargs", '{"sensor": {"preset": "lidar", "range_m": 5}}']
        )
    assert "did you mean 'max_range_m'" in capsys.readouterr().err
    assert not out.exists()  # so the corrected command is not refused as "already holds a run"


def test_a_refused_evaluation_leaves_the_folder_as_it_was(command_of, tmp_path, capsys):
    evaluate_script = command_of("evaluate")
    out = tmp_path / "eval"
    # The shipped PPO model acts in Discrete(3), this env in a Box: refused when the agent is built.
    with pytest.raises(SystemExit):
        evaluate_script.main(["--env", "exactmap/ExploreContinuous-v0", "--agents", "ppo", "--out", str(out)])
    assert "the model acts in" in capsys.readouterr().err
    assert not out.exists()
    # The corrected command (another env) into the same folder is not refused as "other settings".
    args = [
        "--agents",
        "ppo",
        "--episodes",
        "1",
        "--out",
        str(out),
        "--no-progress",
        "--env-kwargs",
        '{"max_steps": 5}',
    ]
    assert evaluate_script.main(args) == 0
    assert json.loads((out / "run.json").read_text())["settings"]["env_id"] == "exactmap/Explore-v0"


def test_run_json_is_written_with_the_first_episode(tmp_path, monkeypatch):
    import agents.rollout as rollout

    def fails(*args, **kwargs):
        raise RuntimeError("the first episode fails")

    monkeypatch.setattr(rollout, "run_episode", fails)
    with pytest.raises(RuntimeError):
        evaluate(tmp_path / "eval", agents=["random"], episodes=1, progress=False, log=None)
    assert not (tmp_path / "eval").exists()


@pytest.mark.parametrize(
    "script, defaults",
    [
        ("evaluate", ["(default: 20)", "(default: results/default)", "(default: exactmap/Explore-v0)"]),
        (
            "train",
            [
                "the fit to the teacher alone) (default: None)",
                "(default: runs/ppo)",
                "(default: 50000)",
                "(default: native)",
            ],
        ),
        ("map_log", ["(default: 0.05)", "(default: exact,logodds)", "(default: results/logs)"]),
        ("reproduce_paper", ["(default: results/paper)", "(default: 0)"]),
        ("benchmark", ["(default: False)"]),
        ("regenerate_docs", ["(default: False)"]),
    ],
)
def test_every_option_of_every_script_shows_its_default(script, defaults, command_of, capsys):
    with pytest.raises(SystemExit):
        command_of(script).main(["--help"])
    text = capsys.readouterr().out
    flat = " ".join(text.split())  # argparse wraps long entries
    for default in defaults:
        assert default in flat, default
    # Every option's entry (an indented line starting with --, and its continuation lines) names its default.
    entries = re.split(r"\n  (?=-)", text.split("options:", 1)[1])[1:]
    for entry in entries:
        if not entry.startswith("-h"):
            assert "(default:" in entry, entry


def readme_commands() -> list[str]:
    """Every ``python scripts/...`` command of the README and of the site's pages (``docs/*.md``,
    where the README's commands moved), in bash blocks or inline."""
    text = "\n".join(page.read_text() for page in [README, *sorted((README.parent / "docs").glob("*.md"))])
    blocks = re.findall(r"```bash\n(.*?)```", text, re.S)
    lines = [ln for b in blocks for ln in b.replace("\\\n", " ").splitlines() if "python scripts/" in ln]
    inline = re.findall(r"`(python scripts/[^`]+)`", text)
    return lines + inline


def test_readme_commands_write_into_results_and_read_the_shared_data_from_one_place():
    commands = readme_commands()
    assert len(commands) >= 10
    for command in commands:
        if "regenerate_docs.py" in command:
            continue  # the one documented command that writes into docs/
        # Tracked files are never overwritten; --compare-with only reads the published rows it names.
        written = re.sub(r"--compare-with\s+\S+", "", command.split("#")[0])
        assert "docs/" not in written, command
        # $EXACTMAP_DATA says where the shared data is (../shared only as its documented default).
        assert "../shared" not in command.replace("${EXACTMAP_DATA:-../shared}", ""), command
    assert any("$EXACTMAP_DATA" in c or "${EXACTMAP_DATA" in c for c in commands)
    assert any("regenerate_docs.py" in c for c in commands)


def test_the_shared_data_location_comes_from_its_environment_variable(monkeypatch, tmp_path):
    monkeypatch.setenv(DATA_ENV, str(tmp_path))
    assert data_dir() == tmp_path
    monkeypatch.delenv(DATA_ENV)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    assert data_dir() == tmp_path / "xdg" / "exactmap"  # the user's data folder: a clone and a wheel alike
    monkeypatch.delenv("XDG_DATA_HOME")
    assert data_dir() == Path.home() / ".local" / "share" / "exactmap"
