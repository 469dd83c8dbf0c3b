"""scripts/benchmark.py --quick (agents.benchmark) writes the figures the README reports, and each means
what its key says: the derived figures (ratios, per-unit figures) are tested on made-up measurements
by the functions that derive them, and the quick run is checked to hold them all. No assertion on
how fast anything is, nor arithmetic on measured times."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from agents.benchmark.planning import planning_figures
from agents.benchmark.ppo import ppo_key
from agents.benchmark.run import check_figures, env3d_figures, env_figures, ppo_figures, scan_figures, scan_row
from agents.benchmark.scans3d import scan3d_figures
from agents.benchmark.steps import ENV_IDS
from agents.benchmark.teams import team_figures
from agents.rl.training import default_torch_threads, update_torch_threads
from ism import METHODS

pytestmark = pytest.mark.slow  # each test runs the benchmark or waits on its quick run

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = sorted(p.stem for p in (ROOT / "scripts").glob("*.py"))


@pytest.fixture(scope="module")
def quick(tmp_path_factory) -> tuple[dict, str]:
    """The figures of one quick run (the JSON it wrote) and the tables it printed."""
    from contextlib import redirect_stdout
    from io import StringIO

    from agents.commands.benchmark import main

    out = tmp_path_factory.mktemp("bench") / "bench.json"
    printed = StringIO()
    with redirect_stdout(printed):
        assert main(["--quick", "--json", str(out)]) == 0
    return json.loads(out.read_text()), printed.getvalue()


def close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=0.0)


def test_the_scan_figures_are_there_for_every_case_and_method(quick):
    data, _ = quick
    assert set(data["methods"]) == {"128x128_64rays", "512x512_360rays"}
    for key, row in data["methods"].items():
        assert set(row) == {"ray_cells", *METHODS, "numpy"}, key
        assert isinstance(row["ray_cells"], int) and row["ray_cells"] > 0
        for method in (*METHODS, "numpy"):
            assert set(row[method]) == {"us_per_scan", "ns_per_ray_cell"}, (key, method)
    assert {k: data[k] for k in scan_figures(data)} == scan_figures(data)  # the derived figures are in the report


def test_the_scan_figures_derive_from_the_seconds_per_scan():
    assert scan_row(2e-3, 4000) == {"us_per_scan": 2000.0, "ns_per_ray_cell": 500.0}
    row = {"ray_cells": 1, "exact": {"ns_per_ray_cell": 10.0}, "numpy": {"ns_per_ray_cell": 250.0}}
    big = {"ray_cells": 1, "exact": {"ns_per_ray_cell": 8.0}, "numpy": {"ns_per_ray_cell": 400.0}}
    measured = {"methods": {"128x128_64rays": row, "512x512_360rays": big}, "paper_1d": {"ratio": 7.5}}
    assert scan_figures(measured) == {
        "exact_ns_per_ray_cell_128": 10.0,
        "exact_ns_per_ray_cell_512": 8.0,
        "numpy_over_exact_128": 25.0,
        "numpy_over_exact_512": 50.0,
        "bruteforce_over_prop1_1d": 7.5,
    }


def test_the_voxel_figures_are_there_and_derive_from_the_seconds_per_image(quick):
    data, printed = quick
    assert isinstance(data["scan3d"]["ray_cells"], int)
    assert {k: data[k] for k in scan3d_figures(data)} == scan3d_figures(data)
    assert "Voxel exact update, a 64 x 48 depth image" in printed
    assert {k: data[k] for k in env3d_figures(data)} == env3d_figures(data)
    made_up = {"vec3d_env_steps_per_s_4": 3000.0, "vec3d_env_steps_per_s_16": 900.0, "env3d_steps_per_s": 1200.0}
    assert env3d_figures(made_up) == {"vec3d_over_single_4": 2.5, "vec3d_over_single_16": 0.75}
    measured = {"scan3d": {"seconds": 2e-3, "ray_cells": 100_000}, "exact_ns_per_ray_cell_128": 16.0}
    assert scan3d_figures(measured) == {
        "exact3d_ns_per_ray_cell": 20.0,
        "exact3d_over_2d": 1.25,
        "depth_image_update_ms_64x48": 2.0,
    }


def test_the_benchmark_refuses_a_report_whose_figure_is_missing_or_not_a_number(quick):
    data, _ = quick  # the quick run checked its own figures (benchmark.check_figures) and finished
    check_figures(data)
    for name, spoil in (("env3d_steps_per_s", math.nan), ("worker_start_s", -1.0), ("ppo_fps_vec", None)):
        broken = {**data, name: spoil}
        if spoil is None:
            del broken[name]
        with pytest.raises(RuntimeError, match=name):
            check_figures(broken)


def test_the_paper_1d_figures(quick):
    data, _ = quick
    d = data["paper_1d"]
    assert d["cells"] == 10 and d["max_abs_diff"] < 1e-12
    assert {"brute_s", "prop1_s", "ratio"} <= set(d) and data["bruteforce_over_prop1_1d"] == d["ratio"]
    assert close(d["theory"], 10 * 2**10 / 11)


def test_the_env_part_reports_every_figure(quick):
    data, _ = quick
    assert list(data["envs"]) == list(ENV_IDS)  # each id's rates are checked by the benchmark itself (check_figures)
    prof = data["batch_profile"]
    assert set(prof) == {"us_per_env_step", "serial_kernel_us", "parallel_kernel_us", "step_us"}
    assert set(prof["us_per_env_step"]) == {
        "motion check", "truth cast", "sampling", "belief update", "metrics and the rest",
        "Python (actions, obs, info, resets)",
    }  # fmt: skip
    assert all(us >= 0 for us in prof["us_per_env_step"].values())
    assert set(data["canvas"]) == {"alone", "canvas"}
    assert {k: data[k] for k in env_figures(data)} == env_figures(data)  # the derived figures are in the report
    assert data["numba_threads"] >= 1 and isinstance(data["numba_threading_layer"], str)


def test_the_team_figures_are_there_and_derive_from_the_team_rates(quick):
    data, table = quick
    assert {k: data[k] for k in team_figures(data)} == team_figures(data)
    assert "Teams on one shared map" in table
    measured = {"multi_steps_per_s_k1": 2000.0, "multi_steps_per_s_k2": 1000.0, "multi_steps_per_s_k4": 400.0}
    assert team_figures(measured) == {"multi_k2_over_k1": 0.5, "multi_k4_over_k1": 0.2}


def test_the_env_figures_derive_from_the_measured_ones():
    measured = {
        "envs": {
            env_id: {"steps_per_s": 2000.0 * (i + 1), "us_per_step": 500.0 / (i + 1)}
            for i, env_id in enumerate(ENV_IDS)
        },
        "vec_env_steps_per_s_32": 8000.0,
        "batch_profile": {"parallel_kernel_us": 50.0},
        "canvas": {
            "alone": {"env_steps_per_s": 10000.0, "kernel_env_steps_per_s": 20000.0},
            "canvas": {"env_steps_per_s": 5000.0, "kernel_env_steps_per_s": 19000.0},
        },
    }
    assert env_figures(measured) == {
        "env_steps_per_s": 2000.0,  # the first id's
        "env_steps_per_s_raw": 2000.0,
        "vec_over_single_32": 4.0,
        "vec_bound_32": 20000.0,  # a parallel kernel of 50 us per env-step
        "vec_bound_over_single_32": 10.0,
        "canvas_kernel_over_alone_32": 0.95,
        "canvas_step_over_alone_32": 0.5,
    }


def test_the_ppo_figures_are_those_of_the_default_threads(quick):
    data, _ = quick
    update = update_torch_threads()
    native = ppo_key("native", default_torch_threads("native"), update)
    dummy = ppo_key("dummy", default_torch_threads("dummy"), update)
    assert set(data["ppo"]) == {native, dummy}  # quick: the default threads only
    headline = {"ppo_fps_vec": native, "ppo_fps_train_py": native, "ppo_fps_dummy": dummy}  # the default threads' runs
    assert {name: data["ppo"][key] for name, key in headline.items()} == {name: data[name] for name in headline}
    assert {k: data[k] for k in ppo_figures(data)} == ppo_figures(data)


def test_the_ppo_ratios_derive_from_the_frames_per_second():
    measured = {"ppo_fps_vec": 900.0, "ppo_fps_dummy": 300.0, "ppo_fps_free_env": 1500.0, "ppo_fps_recipe": 720.0,
                "ppo_fps_train_py": 900.0}  # fmt: skip
    assert ppo_figures(measured) == {
        "ppo_vec_over_dummy": 3.0,
        "ppo_recipe_over_train_py": 0.8,
        "ppo_free_over_dummy": 5.0,
    }


def test_the_planning_figures(quick):
    data, _ = quick
    p = data["planning"]
    for name in ("frontier", "infogain", "lookahead", "ppo-views-mixed"):
        q = p[name]
        assert q["decisions"] > 0
    assert {k: p[k] for k in planning_figures(p)} == planning_figures(p)
    assert p["banded_max_rel_error"] <= p["banded_max_rel_bound"] + 1e-9


def test_the_planning_ratios_derive_from_the_medians():
    medians = {name: {"decision_ms_median": ms} for name, ms in (("lookahead", 500.0), ("infogain", 125.0))}
    medians["ppo-views-mixed"] = {"decision_ms_median": 25.0}
    assert planning_figures(medians) == {
        "lookahead_ms_per_decision": 500.0,
        "lookahead_over_infogain": 4.0,
        "views_mixed_over_lookahead": 0.05,
    }


def test_the_start_up_figures_are_seconds_of_every_script_the_worker_and_the_imports(quick):
    data, _ = quick
    per_script = data["cli_help_s_per_script"]
    assert sorted(per_script) == SCRIPTS
    assert data["cli_help_s"] == max(per_script.values())
    assert data["worker_loads_torch"] is False  # a planner-only worker starts without torch


def test_the_quick_run_has_no_parallel_figures_and_prints_its_tables(quick):
    data, table = quick
    assert "parallel" not in data and data["quick"] is True
    assert "| 128x128_64rays |" in table and "Proposition 1" in table and "| exactmap/Explore-v0 |" in table
    assert "| infogain |" in table and "| lookahead |" in table and "Candidate views per second" in table
    assert "| scripts/train.py --help |" in table and "planner-only evaluation worker ready" in table


def test_parallel_only_and_no_parallel_are_refused_together(capsys):
    from agents.commands.benchmark import main

    with pytest.raises(SystemExit):
        main(["--parallel-only", "--no-parallel"])
    assert "exclude each other" in capsys.readouterr().err
