"""Files cut short or edited: a damaged checkpoint is reported and the one before it used; a damaged
episodes.csv is refused with its line number and left as it was (never repaired, never overwritten)."""

from __future__ import annotations

import pytest

from agents.evaluation.runner import read_episodes
from agents.rl.training import checkpoint_problem, latest_checkpoint
from tests.scripts.test_interrupt import temporaries

TRAIN = ["--n-envs", "2", "--checkpoint-every", "128", "--env-kwargs", '{"max_steps": 30}', "--no-progress"]
NO_EVAL = ["--eval-every", "100000"]
EVALS = ["--eval-every", "256", "--eval-episodes", "1"]
EVAL = ["--agents", "random", "--episodes", "3", "--env-kwargs", '{"max_steps": 30}', "--no-progress"]


def test_a_checkpoint_cut_short_is_reported_set_aside_and_the_one_before_used(command_of, tmp_path, capsys):
    train = command_of("train")
    out = tmp_path / "run"
    assert train.main(["--steps", "512", "--out", str(out), *TRAIN, *NO_EVAL]) == 0
    newest = out / "checkpoints" / "model_512_steps.zip"
    data = newest.read_bytes()
    newest.write_bytes(data[: len(data) // 2])  # as a power loss in the middle of a save leaves it
    middle = out / "checkpoints" / "model_384_steps.zip"
    damaged = bytearray(middle.read_bytes())
    damaged[len(damaged) // 3] ^= 0xFF  # one byte inside a member: only its checksum tells
    middle.write_bytes(bytes(damaged))
    assert checkpoint_problem(newest) and checkpoint_problem(middle) and checkpoint_problem(out / "model.zip") is None
    assert latest_checkpoint(out)[1] == 256
    capsys.readouterr()

    assert train.main(["--steps", "512", "--out", str(out), "--resume", *TRAIN, *NO_EVAL]) == 0
    err = capsys.readouterr().err
    assert "model_512_steps.zip is not a zip archive" in err and "renamed it model_512_steps.zip.damaged" in err
    assert "fails its checksum" in err and "renamed it model_384_steps.zip.damaged" in err
    assert "from " + str(out / "checkpoints" / "model_256_steps.zip") + " (256 steps trained)" in err
    assert (out / "checkpoints" / "model_512_steps.zip.damaged").read_bytes() == data[: len(data) // 2]
    assert latest_checkpoint(out)[1] == 512 and checkpoint_problem(out / "checkpoints" / "model_512_steps.zip") is None


def test_damaged_evaluations_are_set_aside_and_the_curve_restarts(command_of, tmp_path, capsys):
    train = command_of("train")
    out = tmp_path / "run"
    assert train.main(["--steps", "256", "--out", str(out), *TRAIN, *EVALS]) == 0
    npz = out / "eval" / "evaluations.npz"
    npz.write_bytes(npz.read_bytes()[:40])
    assert train.main(["--steps", "512", "--out", str(out), "--resume", *TRAIN, *EVALS]) == 0
    assert "renamed it evaluations.npz.damaged, the learning curve restarts" in capsys.readouterr().err
    assert (out / "eval" / "evaluations.npz.damaged").is_file()
    assert latest_checkpoint(out)[1] == 512


def cut_in_last_field(text: str) -> str:
    return text[:-3]  # the line end and a digit of the last field gone: the fields all there


def cut_fields(text: str) -> str:
    return text[: text.rindex(",")]  # the last row's last field gone


def drop_field(text: str) -> str:
    lines = text.splitlines(keepends=True)
    lines[2] = lines[2].replace(",", "", 1)  # two fields merged: one field fewer
    return "".join(lines)


def rename_column(text: str) -> str:
    return text.replace("coverage", "cover", 1)


def bad_number(text: str) -> str:
    lines = text.splitlines(keepends=True)
    fields = lines[3].split(",")
    fields[3] = "three"  # the episode column
    lines[3] = ",".join(fields)
    return "".join(lines)


def duplicate_row(text: str) -> str:
    lines = text.splitlines(keepends=True)
    return "".join([*lines, lines[1]])


@pytest.mark.parametrize(
    "damage, line, what",
    [
        (cut_in_last_field, 4, "the last line has no line end"),
        (cut_fields, 4, "17 fields, 18 expected"),
        (drop_field, 3, "17 fields, 18 expected"),
        (rename_column, 1, "the columns are not evaluate's (missing ['coverage'], unknown ['cover'])"),
        (bad_number, 4, "column episode holds 'three'"),
        (duplicate_row, 5, "agent random episode 0 again (first on line 2)"),
    ],
    ids=[
        "truncated-last-field",
        "truncated-last-line",
        "a-field-lost",
        "renamed-column",
        "not-a-number",
        "a-row-twice",
    ],
)
def test_a_damaged_episodes_csv_is_refused_with_its_line_and_left_as_it_was(
    damage, line, what, command_of, tmp_path, capsys
):
    evaluate = command_of("evaluate")
    out = tmp_path / "eval"
    assert evaluate.main([*EVAL, "--out", str(out)]) == 0
    path = out / "episodes.csv"
    path.write_text(damage(path.read_text()))
    before = path.read_bytes()
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:
        evaluate.main([*EVAL, "--out", str(out)])
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]  # after the line that says which maps are read
    assert stop.value.code == 2 and "Traceback" not in err
    assert f"{path} is damaged, line {line}: {what}" in last and "fix or delete that line" in last
    assert path.read_bytes() == before and temporaries(tmp_path) == []
    with pytest.raises(ValueError, match=f"line {line}: "):
        read_episodes(path)


def test_a_deleted_row_runs_its_episode_again_and_the_others_are_kept(command_of, tmp_path):
    evaluate = command_of("evaluate")
    out = tmp_path / "eval"
    assert evaluate.main([*EVAL, "--out", str(out)]) == 0
    path = out / "episodes.csv"
    rows = read_episodes(path)
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:2] + lines[3:]))  # the fix the refusal suggests: delete the line
    assert evaluate.main([*EVAL, "--out", str(out)]) == 0
    again = read_episodes(path)
    timing = ("wall_time_s", "decision_ms")
    assert [{k: v for k, v in r.items() if k not in timing} for r in sorted(again, key=lambda r: r["episode"])] == [
        {k: v for k, v in r.items() if k not in timing} for r in rows
    ]
    assert [r for r in again if r["episode"] != 1] == [r for r in rows if r["episode"] != 1]
