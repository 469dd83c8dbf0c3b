"""The report's curves and tiles: the x-axis to the longest episode, bands within physical bounds,
episodes that ended early held at their final value, frames tiled without empty cells."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from agents.evaluation.report import mean_curves, tile_frames


def write_trace(out, agent, episode, entropy, coverage, path_m):
    folder = out / "traces" / agent
    folder.mkdir(parents=True, exist_ok=True)
    np.savez(folder / f"{episode}.npz", region_entropy_bits=np.asarray(entropy, float), coverage=np.asarray(coverage),
             path_length_m=np.asarray(path_m, float), prior_entropy_bits=np.float64(100.0))  # fmt: skip
    return {"agent": agent, "episode": episode}


def test_curves_run_to_the_longest_episode_hold_ended_ones_and_clip_the_bands(tmp_path):
    rows = [
        # Two episodes that fall to almost nothing, at different speeds: the band's lower edge would go below 0.
        write_trace(tmp_path, "fast", 0, [100, 10, 0.5, 0.1], [0.2, 0.7, 0.96, 0.99], [0, 1, 2, 3]),
        write_trace(tmp_path, "fast", 1, [100, 60, 1, 0.2, 0.1, 0.1], [0.2, 0.4, 0.9, 0.97, 1, 1], range(6)),
        write_trace(tmp_path, "slow", 0, np.linspace(100, 50, 9), np.linspace(0.2, 0.6, 9), np.linspace(0, 4, 9)),
    ]
    curves = mean_curves(tmp_path, rows, ["fast", "slow", "absent"])
    assert curves["steps"].tolist() == list(range(9))  # to the longest episode (8 steps), not to any budget
    assert curves["path_m"][-1] == 5.0 and set(curves["agents"]) == {"fast", "slow"}
    mean, band = curves["agents"]["fast"]["entropy"]
    # Episode 0 ended at step 3 and is held at its last value: the mean at step 8 averages both episodes.
    assert mean[8] == pytest.approx(0.001) and mean[2] == pytest.approx((0.005 + 0.01) / 2)
    assert band.shape == (2, 9) and np.all(band[0] >= 0.0) and np.any(band[0] == 0.0)  # clipped at 0
    cmean, cband = curves["agents"]["fast"]["coverage"]
    assert np.all((cband >= 0.0) & (cband <= 1.0)) and np.any(cband[1] == 1.0)  # clipped at 1
    assert curves["agents"]["slow"]["entropy"][1] is None  # one episode: no band


def test_frames_tile_without_empty_cells(tmp_path):
    paths = []
    for k in range(5):
        p = tmp_path / f"f{k}.png"
        Image.new("RGB", (40, 30), (k * 40, 0, 0)).save(p)
        paths.append((f"agent {k}", p))
    for n, (cols, rows) in {1: (1, 1), 2: (2, 1), 3: (1, 3), 4: (2, 2), 5: (1, 5)}.items():
        out = tile_frames(paths[:n], tmp_path / f"tiles{n}.png")
        w, h = Image.open(out).size
        assert (w, h) == (cols * 40 + (cols - 1) * 6, rows * (30 + 18) + (rows - 1) * 6), n
