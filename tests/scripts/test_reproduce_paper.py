"""scripts/reproduce_paper.py --quick runs end to end and writes its report, figures and summary."""

from __future__ import annotations

import json

import pytest


@pytest.mark.slow
def test_quick_run_writes_report_and_summary(tmp_path, capsys, command_of):
    assert command_of("reproduce_paper").main(["--quick", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["speedup_1d"] > 10 and summary["max_abs_diff_1d"] < 1e-12
    assert set(summary["models"]) == {"exact", "sequential", "approx", "logodds"}
    for entry in summary["models"].values():
        assert entry["final_entropy_bits"] < summary["figure_eight"]["prior_entropy_bits"]
        assert 0.0 <= entry["final_brier"] < 0.25
    changes = summary["single_scan_entropy_change"]
    assert set(changes) == set(summary["models"]) and all(v < 0 for v in changes.values())
    # The paper's claim, on the same readings: the exact map ends with less entropy than the approximate one.
    assert summary["models"]["exact"]["final_entropy_bits"] < summary["models"]["approx"]["final_entropy_bits"]
    desk = summary["desk3d"]  # the Kinect experiment in 3-D: the exact model sees the desk's top, the others barely
    assert set(desk["entropy_change_bits"]) == set(summary["models"]) and all(
        v < 0 for v in desk["entropy_change_bits"].values()
    )
    assert desk["desk_top"]["exact"] > 0.5 > max(desk["desk_top"]["approx"], desk["desk_top"]["logodds"])
    assert "## The Kinect experiment in 3-D" in (tmp_path / "report.md").read_text()
    for name in ("report.md", "entropy.png", "maps.png", "error.png", "speedup.png", "desk3d.png", "desk3d_views.png"):
        assert (tmp_path / name).stat().st_size > 1000, name
    out = capsys.readouterr().out
    assert f"{summary['speedup_1d']:.0f}x" in out and "874.77x" in out  # ours beside the paper's
    # A quick run's numbers are not the full run's (the README's): its report says so, at the top.
    report = (tmp_path / "report.md").read_text()
    assert "not comparable to the full run" in report.split("## 1-D example")[0] and summary["quick"] is True
