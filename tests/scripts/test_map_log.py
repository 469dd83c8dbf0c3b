"""scripts/map_log.py maps a log written in CARMEN format and reports the held-out figures."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from agents.maplog.mapping import save_side_by_side
from tests.ism.test_io import flaser
from tests.ism.test_logmap import simulated_log

# The required figures per model.
REQUIRED_KEYS = {"heldout_loglik_per_ray", "entropy_bits", "n_scans_mapped", "n_scans_heldout", "seconds"}


def test_map_log_writes_maps_and_json(tmp_path, capsys, command_of):
    log, _, _ = simulated_log(24)
    lines = ["# a simulated log\n"]
    for pose, ranges in zip(log.poses, log.ranges_m):
        lines.append(flaser(np.where(np.isinf(ranges), 81.83, ranges), pose=tuple(pose)))
    path = tmp_path / "sim.log"
    path.write_text("".join(lines))
    out = tmp_path / "out"
    code = command_of("map_log").main(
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


def test_map_log_rejects_unknown_methods(tmp_path, capsys, command_of):
    path = tmp_path / "one.log"
    path.write_text(flaser([1.0, 2.0, 3.0]))
    with pytest.raises(SystemExit):
        command_of("map_log").main([str(path), "--ism", "exact,magic"])
    assert "--ism takes a comma-separated list" in capsys.readouterr().err


def test_the_picture_of_a_narrow_map_keeps_its_whole_colour_key(tmp_path):
    out = tmp_path / "maps.png"
    prob = np.full((20, 12), 0.5)
    prob[:, :4] = 0.01
    save_side_by_side({"exact": prob}, 0.5, out)
    picture = np.asarray(Image.open(out).convert("RGB"))
    assert picture.shape[1] > 2 * prob.shape[1]  # widened for the key, not the map's own width
    band = picture[-26:]  # the key's band, under the map
    assert (band[:, -8:] == 255).all()  # its right edge is background: no label runs off the picture
    assert (band != 255).any(axis=(0, 2)).nonzero()[0].max() < picture.shape[1] - 8
