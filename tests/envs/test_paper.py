"""The paper's 2-D scenario: the figure-eight path and the single scan."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.generators import paper_map
from envs.paper import figure_eight, run_figure_eight, single_scan
from envs.robot import disk_fits


def test_the_figure_eight_is_free_loops_round_both_triangles_and_reverses():
    m = paper_map()
    poses = figure_eight(200)
    assert poses.shape == (400, 3)
    assert all(disk_fits(m, x, y, 0.2) for x, y, _ in poses)
    # The reverse lap visits the same places backwards, facing the other way.
    np.testing.assert_allclose(poses[200:, :2], poses[:200][::-1, :2])
    turned = np.angle(np.exp(1j * (poses[200:, 2] - poses[:200][::-1, 2])))
    np.testing.assert_allclose(np.abs(turned), math.pi, atol=1e-9)
    # Each triangle's centre is enclosed by one loop (winding number 1).
    x, y = poses[:200, 0], poses[:200, 1]
    for cx in (1.5, 3.5):
        half = x < 2.5 if cx < 2.5 else x >= 2.5
        a = np.unwrap(np.arctan2(y[half] - 2.5, x[half] - cx))
        assert abs(a[-1] - a[0]) > 1.5 * math.pi


def test_paper_map_scales_with_its_cells():
    big = paper_map(resolution_m=0.025, cells=200)
    assert big.shape == (200, 200) and big.extent_m == (0.0, 5.0, 0.0, 5.0)
    with pytest.raises(ValueError, match="cells"):
        paper_map(cells=10)


def test_every_model_sees_the_same_readings_and_learns(monkeypatch):
    import envs.paper

    seen: dict[str, list] = {}
    real = envs.paper.update_scan_cells

    def spy(grid, pose, angles, readings, sensor, method):
        seen.setdefault(method, []).append(np.array(readings))
        return real(grid, pose, angles, readings, sensor, method)

    monkeypatch.setattr(envs.paper, "update_scan_cells", spy)
    run = run_figure_eight(6, prior=0.07)
    assert set(seen) == set(run.entropy_bits) and all(len(v) == 12 for v in seen.values())
    for method, scans in seen.items():
        for a, b in zip(scans, seen["exact"]):
            np.testing.assert_array_equal(a, b, err_msg=method)
    assert run.times_s.tolist() == list(range(1, 13))
    for m, h in run.entropy_bits.items():
        assert h.shape == (12,) and h[-1] < run.prior_entropy_bits, m
    changes = single_scan(prior=0.0345)
    assert all(v < 0 for v in changes.values())
    with pytest.raises(ValueError, match="models"):
        run_figure_eight(2, models=("magic",))
