"""scripts/soak.py: a short soak on two ids finds nothing, writes the documented report, and fails on a fault."""

from __future__ import annotations

import json

import numba
import numpy as np
import pytest

import envs.core.simulator

REPORT_KEYS = {"steps", "violations", "first_violations", "rss_start_mb", "rss_end_mb", "rss_growth_mb", "runs"}


@pytest.fixture
def keep_numba_threads():
    """--threads sets numba's threads for the whole process: put them back for the other tests."""
    threads = numba.get_num_threads()
    yield
    numba.set_num_threads(threads)


def test_a_short_soak_on_two_ids_is_clean_and_writes_its_report(tmp_path, capsys, command_of, keep_numba_threads):
    path = tmp_path / "soak.json"
    ids = ["exactmap/Explore-v0", "exactmap/ExploreContinuous-v0"]
    code = command_of("soak").main(
        ["--ids", ",".join(ids), "--steps", "1000", "--num-envs", "8", "--threads", "1", "--json", str(path)]
        + ["--no-progress"]
    )
    out = capsys.readouterr().out
    assert code == 0, out
    report = json.loads(path.read_text())
    assert list(report["ids"]) == ids
    for entry in report["ids"].values():
        assert REPORT_KEYS <= set(entry)
        assert entry["violations"] == 0 and entry["first_violations"] == []
        assert set(entry["runs"]) == {"random", "planner", "vector"}
        runs = entry["runs"]
        assert runs["random"]["steps"] == 1000 and runs["planner"]["steps"] == 100
        assert runs["vector"]["steps"] == 1000 and runs["random"]["episodes"] >= 2  # 400-step episodes
        assert runs["planner"]["agent"] == "frontier"
        assert all(np.isfinite(entry[k]) and entry[k] > 0 for k in ("rss_start_mb", "rss_end_mb"))
    assert "| `exactmap/Explore-v0` | random | 1000 |" in out and "0 violations" in out


def test_the_soak_reports_a_broken_step(tmp_path, capsys, command_of, monkeypatch):
    # A step kernel that lets one cell of the belief go NaN: the soak must say so and exit 1.
    real = envs.core.simulator.run_step

    def broken(state, *args, **kwargs):
        real(state, *args, **kwargs)
        state.grids.prob[0, 3, 3] = np.nan

    monkeypatch.setattr("envs.env.run_step", broken)
    path = tmp_path / "soak.json"
    code = command_of("soak").main(
        ["--ids", "exactmap/Explore-v0", "--steps", "50", "--modes", "random", "--json", str(path), "--no-progress"]
    )
    out = capsys.readouterr().out
    assert code == 1
    entry = json.loads(path.read_text())["ids"]["exactmap/Explore-v0"]
    assert entry["violations"] >= 50 and len(entry["first_violations"]) == 5
    assert "non-finite" in entry["first_violations"][0] and "non-finite" in out


def test_the_soak_refuses_bad_arguments(command_of, capsys, tmp_path):
    soak = command_of("soak")
    for argv in (["--ids", "exactmap/Nope-v0"], ["--modes", "fast"], ["--steps", "0"], ["--steps-for", "x=3"]):
        try:
            soak.main(argv)
        except SystemExit as exc:
            assert exc.code == 2, argv
        else:
            raise AssertionError(f"{argv} was accepted")
    (tmp_path / "a_file").write_text("")
    try:  # under a file no folder can be made (a missing folder would be made: tests/scripts/test_cli_paths.py)
        soak.main(["--json", str(tmp_path / "a_file" / "r.json")])
    except SystemExit as exc:
        assert exc.code == 2
    else:
        raise AssertionError("--json under a file was accepted")
    assert "--json" in capsys.readouterr().err
