"""scripts/map_log.py maps a log written in CARMEN format and reports the held-out figures."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.ism.test_io import flaser
from tests.ism.test_logmap import simulated_log

# The required figures per model.
REQUIRED_KEYS = {"heldout_loglik_per_ray", "entropy_bits", "n_scans_mapped", "n_scans_heldout", "seconds"}


def test_map_log_writes_maps_and_json(tmp_path, capsys, load_script):
    log, _, _ = simulated_log(24)
    lines = ["# a simulated log\n"]
    for pose, ranges in zip(log.poses, log.ranges_m):
        lines.append(flaser(np.where(np.isinf(ranges), 81.83, ranges), pose=tuple(pose)))
    path = tmp_path / "sim.log"
    path.write_text("".join(lines))
    out = tmp_path / "out"
    code = load_script("map_log").main(
        [
            str(path),
            "--ism",
            "exact,logodds",
            "--heldout-every",
            "4",
            "--out",
            str(out),
            "--json",
            str(out / "r.json"),
            "--max-range-m",
            "8",
        ]
    )
    assert code == 0
    data = json.loads((out / "r.json").read_text())
    for method in ("exact", "logodds"):
        entry = data["models"][method]
        assert entry["n_scans_mapped"] == 18 and entry["n_scans_heldout"] == 6
        assert entry["heldout_loglik_per_ray"] > data["prior_heldout_loglik_per_ray"]
        assert entry["entropy_bits"] > 0 and REQUIRED_KEYS <= set(entry)
        assert (out / f"sim_{method}.npz").exists() and (out / f"sim_{method}.png").exists()
    assert (out / "sim_side_by_side.png").exists()
    assert "held-out log-likelihood" in capsys.readouterr().out


def test_map_log_rejects_unknown_methods(tmp_path, capsys, load_script):
    path = tmp_path / "one.log"
    path.write_text(flaser([1.0, 2.0, 3.0]))
    with pytest.raises(SystemExit):
        load_script("map_log").main([str(path), "--ism", "exact,magic"])
    assert "--ism takes a comma-separated list" in capsys.readouterr().err
