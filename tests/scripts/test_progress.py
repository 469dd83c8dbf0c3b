"""Progress where stderr is not a terminal (a log file, CI): one line when a stage starts and one
when it ends, no carriage-return redraws (issue 28, item 7); a bar on a terminal."""

from __future__ import annotations

import sys

from tqdm import tqdm

from agents.common.progress import StageLines, progress_bar


def test_off_a_terminal_a_stage_is_two_lines(capsys):
    with progress_bar(10, "evaluating", "episode", initial=2) as bar:
        assert isinstance(bar, StageLines)
        for _ in range(8):
            bar.update(1)
        bar.set_postfix_str("1 failed")
    err = capsys.readouterr().err
    assert "\r" not in err
    assert err.splitlines()[0] == "evaluating: episodes of 10, 2 done before ..."
    assert err.splitlines()[1].startswith("evaluating: 10/10 episodes in ") and err.endswith("s; 1 failed\n")


def test_on_a_terminal_it_is_a_bar_and_disabled_it_is_silent(monkeypatch, capsys):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    bar = progress_bar(3, "x", "step")
    assert isinstance(bar, tqdm) and not bar.disable
    bar.close()
    quiet = progress_bar(3, "x", "step", enabled=False)
    quiet.update(3)
    quiet.close()
    assert quiet.disable


def test_an_evaluations_log_holds_no_redraws(command_of, tmp_path, capsys):
    argv = ["--agents", "random", "--episodes", "2", "--env-kwargs", '{"max_steps": 20}', "--out", str(tmp_path / "r")]
    assert command_of("evaluate").main(argv) == 0
    err = capsys.readouterr().err
    assert "\r" not in err and "evaluating: 2/2 episodes in " in err
