"""The paper's 1-D timing: the inputs, the figures it reports, and the approximate model's ray kernel."""

from __future__ import annotations

import numpy as np
import pytest

from ism import OccupancyGrid, approx_update, lidar
from ism.approx import approx_ray
from ism.paper1d import speedup_table, theory_ratio, time_1d


def test_theory_ratio_is_the_papers():
    assert theory_ratio(10) == pytest.approx(930.909, abs=1e-3)
    assert theory_ratio(1) == 1.0


def test_time_1d_reports_every_figure_at_rounding_level():
    r = time_1d(8, min_seconds=0.01, repeats=1)
    assert r["cells"] == 8 and r["max_abs_diff"] < 1e-13
    for key in ("brute_s", "prop1_s", "prop1_with_likelihood_s", "approx_s"):
        assert 0.0 < r[key] < 1.0, key
    assert r["ratio"] == pytest.approx(r["brute_s"] / r["prop1_s"])
    table = speedup_table(range(4, 7), min_seconds=0.01, repeats=1)
    assert [t["cells"] for t in table] == [4, 5, 6] and all("approx_s" not in t for t in table)


def test_approx_ray_equals_the_scan_update_on_one_ray():
    # One ray along a row of 10 cm cells; k and s in cells as approx_update's default reads them.
    grid = OccupancyGrid((1, 12), 0.1, prior=0.5)
    sensor = lidar(n_rays=1, max_range_m=1.2, z_min_m=0.0)
    approx_update(grid, (0.0, 0.05, 0.0), [0.0], [0.63], sensor)
    out = np.empty(12)
    approx_ray((np.arange(12) + 0.5) * 0.1, 0.63, True, 0.06, 0.06, out)
    observed = ~np.isnan(out)
    expect = 1.0 / (1.0 + np.exp(-out[observed]))
    np.testing.assert_allclose(grid.prob[0, observed], np.clip(expect, grid.p_min, grid.p_max), rtol=1e-12)
    assert np.all(grid.prob[0, ~observed] == 0.5)
    assert out[0] < 0.0 < out[6]  # free in front of the return, occupied at it
