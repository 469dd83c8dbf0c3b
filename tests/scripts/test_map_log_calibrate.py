"""scripts/map_log.py --calibrate: the fitted model and prior, the maps of every method with the
default and the fitted model, the held-out scores of both, and the no-return code found."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ism.logs.calibrate import BOUNDS, FITTED_FIELDS
from tests.ism.test_io import flaser
from tests.ism.test_logmap import simulated_log


def write_log(tmp_path, n_scans: int = 40):
    log, _, _ = simulated_log(n_scans)
    lines = [flaser(np.where(np.isinf(r), 81.83, r), pose=tuple(p)) for p, r in zip(log.poses, log.ranges_m)]
    path = tmp_path / "sim.log"
    path.write_text("".join(lines))
    return path


def test_calibrate_reports_both_models_and_the_fit(tmp_path, capsys, command_of):
    path, out = write_log(tmp_path), tmp_path / "out"
    args = [str(path), "--ism", "exact,logodds", "--heldout-every", "5", "--max-range-m", "8", "--calibrate"]
    code = command_of("map_log").main([*args, "--out", str(out), "--json", str(out / "r.json")])
    assert code == 0
    data = json.loads((out / "r.json").read_text())
    assert data["no_return_m"] == 81.83 and data["no_return_found"] is True
    for method in ("exact", "logodds"):
        entry = data["models"][method]
        cal = entry["calibrated"]["calibration"]
        assert cal["method"] == method
        for name in FITTED_FIELDS:
            lo, hi = BOUNDS[name]
            assert lo <= cal["sensor"][name] <= hi, name
        assert cal["n_fit_scans"] + cal["n_validation_scans"] == 32  # the 8 held-out scans are not among them
        assert cal["mapping_scans_loglik_per_ray_after"] >= cal["mapping_scans_loglik_per_ray_before"]
        assert {"heldout_loglik_per_ray", "entropy_bits"} <= set(entry["calibrated"])
        assert entry["calibrated"]["n_scans_mapped"] == entry["n_scans_mapped"] == 32
        assert (out / f"sim_{method}_calibrated.npz").exists() and (out / f"sim_{method}.npz").exists()
    printed = capsys.readouterr().out
    assert "sigma(d) =" in printed and "exact (calibrated)" in printed and "code 81.83 m, found" in printed


def test_no_return_is_auto_or_a_positive_number(tmp_path, capsys, command_of):
    path = write_log(tmp_path, 8)
    for bad in ("-3", "zero", "inf"):
        with pytest.raises(SystemExit):
            command_of("map_log").main([str(path), "--no-return", bad, "--out", str(tmp_path / "o")])
        assert "--no-return takes 'auto' or a positive number" in capsys.readouterr().err
    out = tmp_path / "given"
    code = command_of("map_log").main(
        [str(path), "--no-return-m", "50", "--ism", "exact", "--out", str(out), "--json", str(out / "r.json")]
    )
    assert code == 0 and json.loads((out / "r.json").read_text())["no_return_m"] == 50.0
