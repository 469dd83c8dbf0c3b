"""scripts/benchmark.py runs end to end and writes the figures the README reports."""

from __future__ import annotations

import json


def test_benchmark_quick_writes_json(tmp_path, capsys, load_script):
    out = tmp_path / "bench.json"
    assert load_script("benchmark").main(["--quick", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    for key in (
        "exact_ns_per_ray_cell_128",
        "exact_ns_per_ray_cell_512",
        "numpy_over_exact_128",
        "bruteforce_over_prop1_1d",
        "env_steps_per_s",
        "vec_env_steps_per_s_32",
        "vec_bound_32",
        "ppo_fps_vec",
        "ppo_fps_dummy",
        "ppo_fps_free_env",
    ):
        assert data[key] > 0, key
    assert data["paper_1d"]["max_abs_diff"] < 1e-12
    assert set(data["methods"]["128x128_64rays"]) >= {"exact", "sequential", "logodds", "approx", "numpy"}
    planning = data["planning"]
    assert planning["candidates_per_s_banded"] > 0 and planning["frontier"]["decisions"] > 0
    assert planning["banded_max_rel_error"] <= planning["banded_max_rel_bound"] + 1e-9
    table = capsys.readouterr().out
    assert "| 128x128_64rays |" in table and "Proposition 1" in table and "| exactmap/Explore-v0 |" in table
    assert "| infogain |" in table and "Candidate views per second" in table
