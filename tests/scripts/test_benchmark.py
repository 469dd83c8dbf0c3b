"""scripts/benchmark.py --quick (agents.benchmark) writes the figures the README reports, and each means
what its key says: a ratio is the ratio of the two figures written beside it, a figure with a unit in
its name is in that unit, the start-up figures are there. No assertion on how fast anything is."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from agents.benchmark.ppo import ppo_key
from agents.benchmark.run import env_figures
from agents.benchmark.steps import ENV_IDS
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


def test_the_scan_figures_are_per_scan_and_per_ray_cell_and_the_ratios_theirs(quick):
    data, _ = quick
    assert set(data["methods"]) == {"128x128_64rays", "512x512_360rays"}
    for key, row in data["methods"].items():
        assert set(row) == {"ray_cells", *METHODS, "numpy"}, key
        assert isinstance(row["ray_cells"], int) and row["ray_cells"] > 0
        for method in (*METHODS, "numpy"):
            # us per scan and ns per ray-cell: the same time in two units.
            assert close(row[method]["ns_per_ray_cell"], row[method]["us_per_scan"] * 1e3 / row["ray_cells"]), method
    m128, m512 = data["methods"]["128x128_64rays"], data["methods"]["512x512_360rays"]
    assert data["exact_ns_per_ray_cell_128"] == m128["exact"]["ns_per_ray_cell"]
    assert data["exact_ns_per_ray_cell_512"] == m512["exact"]["ns_per_ray_cell"]
    assert close(data["numpy_over_exact_128"], m128["numpy"]["ns_per_ray_cell"] / m128["exact"]["ns_per_ray_cell"])
    assert close(data["numpy_over_exact_512"], m512["numpy"]["ns_per_ray_cell"] / m512["exact"]["ns_per_ray_cell"])


def test_the_paper_1d_figures(quick):
    data, _ = quick
    d = data["paper_1d"]
    assert d["cells"] == 10 and d["max_abs_diff"] < 1e-12
    assert close(d["ratio"], d["brute_s"] / d["prop1_s"]) and data["bruteforce_over_prop1_1d"] == d["ratio"]
    assert close(d["theory"], 10 * 2**10 / 11)


def test_the_env_part_reports_every_figure(quick):
    data, _ = quick
    assert list(data["envs"]) == list(ENV_IDS)
    for env_id, rate in data["envs"].items():
        assert set(rate) == {"steps_per_s", "us_per_step"} and all(v > 0 for v in rate.values()), env_id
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


def test_the_ppo_figures_are_those_of_the_default_threads_and_the_ratios_theirs(quick):
    data, _ = quick
    update = update_torch_threads()
    native = ppo_key("native", default_torch_threads("native"), update)
    dummy = ppo_key("dummy", default_torch_threads("dummy"), update)
    assert set(data["ppo"]) == {native, dummy}  # quick: the default threads only
    assert data["ppo_fps_vec"] == data["ppo"][native] and data["ppo_fps_dummy"] == data["ppo"][dummy]
    assert close(data["ppo_vec_over_dummy"], data["ppo_fps_vec"] / data["ppo_fps_dummy"])
    assert close(data["ppo_free_over_dummy"], data["ppo_fps_free_env"] / data["ppo_fps_dummy"])
    assert all(fps > 0 for fps in (data["ppo_fps_vec"], data["ppo_fps_dummy"], data["ppo_fps_free_env"]))


def test_the_planning_figures(quick):
    data, _ = quick
    p = data["planning"]
    for name in ("frontier", "infogain", "lookahead", "ppo-views-mixed"):
        q = p[name]
        assert q["decisions"] > 0 and q["decision_ms_median"] <= q["decision_ms_p90"]
    assert p["lookahead_ms_per_decision"] == p["lookahead"]["decision_ms_median"]
    views = p["ppo-views-mixed"]["decision_ms_median"]
    assert close(p["views_mixed_over_lookahead"], views / p["lookahead_ms_per_decision"])
    assert close(p["lookahead_over_infogain"], p["lookahead_ms_per_decision"] / p["infogain"]["decision_ms_median"])
    assert p["candidates_per_s_exact"] > 0 and p["candidates_per_s_banded"] > 0
    assert p["banded_max_rel_error"] <= p["banded_max_rel_bound"] + 1e-9


def test_the_start_up_figures_are_seconds_of_every_script_the_worker_and_the_imports(quick):
    data, _ = quick
    per_script = data["cli_help_s_per_script"]
    assert sorted(per_script) == SCRIPTS
    assert data["cli_help_s"] == max(per_script.values())
    # Seconds (a sanity bound on the unit, not a speed test: nothing here takes ten minutes).
    for key in ("cli_help_s", "worker_start_s", "import_s_ism", "import_s_envs", "import_s_agents"):
        assert isinstance(data[key], float) and 0.0 < data[key] < 600.0, key
    assert all(0.0 < s < 600.0 for s in per_script.values())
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
