"""The whole benchmark (:func:`run`, :func:`run_benchmark`) and its tables (:func:`table`)."""

from __future__ import annotations

import json
import math
import platform
import sys
from typing import Any

import numba
import numpy as np

import ism
from agents.benchmark.config import BenchmarkConfig
from agents.benchmark.parallel import PARALLEL_KEYS, parallel_table, run_parallel
from agents.benchmark.planning import time_planning
from agents.benchmark.ppo import ppo_key, time_ppo, time_ppo_fresh, time_recipe, time_recipe_fresh
from agents.benchmark.scans import scan_case, time_scan
from agents.benchmark.scans3d import scan3d_figures, scan_case3d, time_scan3d
from agents.benchmark.startup import STARTUP_KEYS, startup_table, time_startup
from agents.benchmark.steps import ENV_IDS, profile_batch, time_batch, time_canvas, time_env, time_vector
from agents.benchmark.teams import TEAM_SIZES, team_figures, time_team
from agents.rl.torch_threads import default_torch_threads, update_torch_threads
from ism.files import write_text_atomic
from ism.paper1d import PAPER_1D, time_1d

__all__ = [
    "ENV3D_ID",
    "check_figures",
    "env3d_figures",
    "env_figures",
    "measured_figures",
    "run",
    "run_benchmark",
    "table",
]

#: The 3-D env the benchmark steps (the issue's Explore3D-v0 defaults).
ENV3D_ID = "exactmap/Explore3D-v0"


def run(quick: bool, parallel: bool = True) -> dict:
    """Every figure but (without ``parallel``, or with ``quick``) the parallel ones (:func:`run_parallel`)."""
    # This machine has slow phases lasting seconds (a busy sibling hyperthread): every figure is
    # the best over several passes that interleave the methods, so each sees the fast phases too.
    min_seconds, passes = (0.03, 1) if quick else (0.15, 6)
    results: dict = {
        "machine": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "quick": quick,
        "methods": {},
    }
    # First, while no numba pool or torch thread of this process can spin beside the fresh interpreters.
    results.update(time_startup(quick))
    for cells, n_rays in ((128, 64), (512, 360)):
        case = scan_case(cells, n_rays)
        key = f"{cells}x{cells}_{n_rays}rays"
        methods = [*ism.METHODS, "numpy"]
        best = {m: math.inf for m in methods}
        for _ in range(passes):
            for method in methods:
                best[method] = min(best[method], time_scan(case, method, min_seconds, 2))
        row: dict = {"ray_cells": case["ray_cells"]}
        for method in methods:
            seconds = best[method]
            row[method] = scan_row(seconds, case["ray_cells"])
            print(
                f"  {key:<18} {method:<11} {seconds * 1e6:>12.1f} us/scan "
                f"{row[method]['ns_per_ray_cell']:>10.2f} ns/ray-cell",
                file=sys.stderr,
            )
        results["methods"][key] = row
    repeats = 2 if quick else 5
    one_d = time_1d(PAPER_1D["cells"], min_seconds, repeats, approx=False)
    results["paper_1d"] = one_d
    results.update(scan_figures(results))
    # The voxel update: a 64 x 48 depth image, best over passes, beside the 2-D figure above.
    case3d = scan_case3d()
    seconds3d = min(time_scan3d(case3d, min_seconds, 2) for _ in range(passes))
    results["scan3d"] = {"seconds": seconds3d, "ray_cells": case3d["ray_cells"]}
    results.update(scan3d_figures(results))
    print(
        f"  voxels, 64 x 48 depth image {seconds3d * 1e3:>9.2f} ms/scan {results['exact3d_ns_per_ray_cell']:>10.2f} "
        "ns/ray-voxel",
        file=sys.stderr,
    )
    results["envs"] = {}
    for env_id in ENV_IDS:
        rate = time_env(env_id, 100 if quick else 1000, passes if quick else 3)
        results["envs"][env_id] = rate
        print(f"  {env_id:<28} {rate['steps_per_s']:>8.0f} steps/s", file=sys.stderr)
    env3d = time_env(ENV3D_ID, 50 if quick else 500, passes if quick else 3)
    results["env3d_steps_per_s"] = env3d["steps_per_s"]
    for n in (4, 16):
        steps = (20 if quick else 200) // (n // 4)
        results[f"vec3d_env_steps_per_s_{n}"] = time_batch(ENV3D_ID, n, steps, passes if quick else 3)
    results.update(env3d_figures(results))
    print(
        f"  {ENV3D_ID:<28} {env3d['steps_per_s']:>8.0f} steps/s, native batch of 4 "
        f"{results['vec3d_env_steps_per_s_4']:>8.0f}, of 16 {results['vec3d_env_steps_per_s_16']:>8.0f} env-steps/s",
        file=sys.stderr,
    )
    vec = time_vector(ENV_IDS[0], 32, 20 if quick else 200, passes if quick else 3)
    results["vec_env_steps_per_s_32"] = vec["env_steps_per_s"]
    results["numba_threads"] = numba.get_num_threads()
    results["numba_threading_layer"] = numba.threading_layer()
    print(f"  vector env, 32 slots        {vec['env_steps_per_s']:>8.0f} env-steps/s", file=sys.stderr)
    for k in TEAM_SIZES:
        results[f"multi_steps_per_s_k{k}"] = time_team(k, 50 if quick else 500, passes if quick else 3)
        print(
            f"  team of {k} robot(s)            {results[f'multi_steps_per_s_k{k}']:>8.0f} team steps/s",
            file=sys.stderr,
        )
    results.update(team_figures(results))
    canvas = time_canvas(32, 20 if quick else 200, passes if quick else 3)
    results["canvas"] = canvas
    results["batch_profile"] = profile_batch(32, 3 if quick else 15)
    results.update(env_figures(results))
    print(
        f"  64 x 64 maps in a 240 x 320 canvas, 32 slots: kernel {results['canvas_kernel_over_alone_32']:.2f}x, "
        f"whole step {results['canvas_step_over_alone_32']:.2f}x the maps alone",
        file=sys.stderr,
    )
    # Quick mode (the smoke test) times one short run per path, with the default threads only.
    ppo_steps = 256 if quick else 8192
    results["ppo"] = {}
    update = update_torch_threads()
    defaults = {vec_kind: (default_torch_threads(vec_kind), update) for vec_kind in ("native", "dummy")}
    # (threads while the envs step, threads while PPO trains): train.py's default, and fixed counts.
    # Each figure in a fresh process (time_ppo_fresh: a started numba pool spins beside torch), the
    # paths interleaved over two rounds, the best of each kept.
    settings = {kind: [default] if quick else sorted({default, (1, 1), (2, 2)}) for kind, default in defaults.items()}

    def ppo_fps(vec_kind: str, rollout: int, upd: int, frozen: bool = False) -> float:
        if quick:  # the smoke test: in this process (a fresh one per figure takes seconds to start)
            return time_ppo(vec_kind, rollout, ppo_steps, 32, frozen, upd)
        return time_ppo_fresh(vec_kind, rollout, ppo_steps, None, upd, frozen)

    for _ in range(1 if quick else 2):
        for vec_kind, threads in settings.items():
            for rollout, upd in threads:
                fps = ppo_fps(vec_kind, rollout, upd)
                key = ppo_key(vec_kind, rollout, upd)
                results["ppo"][key] = max(results["ppo"].get(key, 0.0), fps)
                print(f"  PPO {vec_kind:<6} torch threads {rollout}/{upd}  {fps:>8.0f} fps", file=sys.stderr)
        # The docs' recipe built by hand, make_model's own thread setting (issue 28: at least 80 % of train.py's).
        fps = time_recipe(ppo_steps, 32) if quick else time_recipe_fresh(ppo_steps)
        results["ppo_fps_recipe"] = max(results.get("ppo_fps_recipe", 0.0), fps)
        print(f"  PPO recipe by hand, make_model's threads  {fps:>8.0f} fps", file=sys.stderr)
    results["ppo_fps_vec"] = results["ppo"][ppo_key("native", *defaults["native"])]
    results["ppo_fps_train_py"] = results["ppo_fps_vec"]  # train.py's path: make_training_vec_env, its threads
    results["ppo_fps_dummy"] = results["ppo"][ppo_key("dummy", *defaults["dummy"])]
    # PPO alone (an env that costs nothing) bounds what any env path can reach: with a learner
    # time L per frame, vec over dummy is at most (L + dummy's env time) / L = free / dummy.
    results["ppo_fps_free_env"] = max(ppo_fps("native", update, update, frozen=True) for _ in range(1 if quick else 2))
    results.update(ppo_figures(results))
    print(f"  PPO frozen env torch threads {update}  {results['ppo_fps_free_env']:>8.0f} fps", file=sys.stderr)
    results["planning"] = time_planning(quick)
    if parallel and not quick:  # the smoke test stays short: these start processes and Ray (--parallel-only --quick)
        results["parallel"] = run_parallel(quick)
        results.update({k: v for k, v in results["parallel"].items() if k in PARALLEL_KEYS})
    check_figures(results)
    return results


def measured_figures(results: dict) -> dict[str, Any]:
    """Every figure :func:`run` measures, by a dotted name: what :func:`check_figures` checks."""
    out: dict[str, Any] = {"scan3d.seconds": results["scan3d"]["seconds"]}
    for key, row in results["methods"].items():
        for method in (*ism.METHODS, "numpy"):
            out[f"methods.{key}.{method}.ns_per_ray_cell"] = row[method]["ns_per_ray_cell"]
    for env_id, rate in results["envs"].items():
        out.update({f"envs.{env_id}.{k}": v for k, v in rate.items()})
    names = ["env3d_steps_per_s", "vec3d_env_steps_per_s_4", "vec3d_env_steps_per_s_16", "vec_env_steps_per_s_32",
             "ppo_fps_vec", "ppo_fps_recipe", "ppo_fps_dummy", "ppo_fps_free_env",
             *(f"multi_steps_per_s_k{k}" for k in TEAM_SIZES), *STARTUP_KEYS]  # fmt: skip
    out.update({name: results[name] for name in names})
    out.update({f"cli_help_s_per_script.{k}": v for k, v in results["cli_help_s_per_script"].items()})
    planning = results["planning"]
    for name, q in planning.items():
        if isinstance(q, dict) and "decision_ms_median" in q:
            out.update({f"planning.{name}.{k}": q[k] for k in ("decision_ms_median", "decision_ms_p90")})
    out.update({f"planning.{k}": planning[k] for k in ("candidates_per_s_exact", "candidates_per_s_banded")})
    return out


def check_figures(results: dict) -> None:
    """Refuse a report in which a measured figure is missing, not a float, negative or not finite
    (a timer that never ran, a division by a zero count): the benchmark checks what it measured,
    and compares no figure with a bound.

    :raises RuntimeError: naming every such figure.
    """
    try:
        figures = measured_figures(results)
    except KeyError as err:
        raise RuntimeError(f"the benchmark's report lacks the figure {err}") from None
    bad = [name for name, v in figures.items() if not (isinstance(v, float) and math.isfinite(v) and v >= 0.0)]
    if bad:
        raise RuntimeError(f"the benchmark measured no usable figure for {', '.join(bad)}")


def env3d_figures(results: dict) -> dict:
    """The 3-D env's derived figures: the native batches' env-steps per second over one env's."""
    single = results["env3d_steps_per_s"]
    return {f"vec3d_over_single_{n}": results[f"vec3d_env_steps_per_s_{n}"] / single for n in (4, 16)}


def scan_row(seconds: float, ray_cells: int) -> dict:
    """One method's scan figures from its seconds per scan of ``ray_cells`` ray-cells."""
    return {"us_per_scan": seconds * 1e6, "ns_per_ray_cell": seconds * 1e9 / ray_cells}


def scan_figures(results: dict) -> dict:
    """The scan part's derived figures, from ``methods`` (:func:`scan_row` per method and case) and
    ``paper_1d``: the exact update's ns per ray-cell and the plain NumPy update's ratio to it."""
    m128, m512 = results["methods"]["128x128_64rays"], results["methods"]["512x512_360rays"]
    return {
        "exact_ns_per_ray_cell_128": m128["exact"]["ns_per_ray_cell"],
        "exact_ns_per_ray_cell_512": m512["exact"]["ns_per_ray_cell"],
        "numpy_over_exact_128": m128["numpy"]["ns_per_ray_cell"] / m128["exact"]["ns_per_ray_cell"],
        "numpy_over_exact_512": m512["numpy"]["ns_per_ray_cell"] / m512["exact"]["ns_per_ray_cell"],
        "bruteforce_over_prop1_1d": results["paper_1d"]["ratio"],
    }


def ppo_figures(results: dict) -> dict:
    """The training part's ratios, from ``ppo_fps_vec``, ``ppo_fps_dummy`` and ``ppo_fps_free_env``."""
    return {
        "ppo_vec_over_dummy": results["ppo_fps_vec"] / results["ppo_fps_dummy"],
        "ppo_recipe_over_train_py": results["ppo_fps_recipe"] / results["ppo_fps_train_py"],
        "ppo_free_over_dummy": results["ppo_fps_free_env"] / results["ppo_fps_dummy"],
    }


def env_figures(results: dict) -> dict:
    """The env part's derived figures, from its measured ones in ``results`` (``envs``,
    ``vec_env_steps_per_s_32``, ``canvas``, ``batch_profile``): the headline single-env rate, the
    batch's ratio to it, the bound of the parallel step kernel and the canvas's ratios."""
    single = results["envs"][ENV_IDS[0]]["steps_per_s"]
    alone, canvas = results["canvas"]["alone"], results["canvas"]["canvas"]
    # The parallel step kernel alone bounds the batch (and its ratio to the single env) whatever
    # the Python side costs: a step is that call and more.
    bound = 1e6 / results["batch_profile"]["parallel_kernel_us"]
    return {
        "env_steps_per_s": single,
        "env_steps_per_s_raw": single,
        "vec_over_single_32": results["vec_env_steps_per_s_32"] / single,
        "vec_bound_32": bound,
        "vec_bound_over_single_32": bound / single,
        "canvas_kernel_over_alone_32": canvas["kernel_env_steps_per_s"] / alone["kernel_env_steps_per_s"],
        "canvas_step_over_alone_32": canvas["env_steps_per_s"] / alone["env_steps_per_s"],
    }


def table(results: dict) -> str:
    """The figures of :func:`run` as Markdown tables and lines."""
    methods = [*ism.METHODS, "numpy"]
    lines = [
        "| case | ray-cells | " + " | ".join(f"{m} ns/ray-cell" for m in methods) + " |",
        "|---|---:|" + "---:|" * len(methods),
    ]
    for key, row in results["methods"].items():
        cells = " | ".join(f"{row[m]['ns_per_ray_cell']:.1f}" if m in row else "-" for m in methods)
        lines.append(f"| {key} | {row['ray_cells']} | {cells} |")
    d = results["paper_1d"]
    lines += [
        "",
        f"NumPy exact update / numba exact update (128x128, 64 rays): {results['numpy_over_exact_128']:.0f}x",
        f"Voxel exact update, a 64 x 48 depth image ({results['scan3d']['ray_cells']} ray-voxels): "
        f"{results['depth_image_update_ms_64x48']:.2f} ms, {results['exact3d_ns_per_ray_cell']:.1f} ns per ray-voxel, "
        f"{results['exact3d_over_2d']:.2f}x the 2-D ns per ray-cell (goal: at most 1.5x)",
        f"{ENV3D_ID}: {results['env3d_steps_per_s']:.0f} steps/s (goal: 1000); the native batch of 4 "
        f"{results['vec3d_env_steps_per_s_4']:.0f} env-steps/s ({results['vec3d_over_single_4']:.2f}x), of 16 "
        f"{results['vec3d_env_steps_per_s_16']:.0f} ({results['vec3d_over_single_16']:.2f}x; goal 2x)",
        f"Paper 1-D case, {PAPER_1D['cells']} visible cells: brute force {d['brute_s'] * 1e6:.2f} us, "
        f"Proposition 1 {d['prop1_s'] * 1e9:.1f} ns: {d['ratio']:.0f}x "
        f"(paper {PAPER_1D['ratio']}x, theory n 2^n/(n+1) = {d['theory']:.0f}); "
        f"largest difference {d['max_abs_diff']:.1e}",
        "",
        "| env id | steps/s | us/step |",
        "|---|---:|---:|",
    ]
    for env_id, rate in results["envs"].items():
        lines.append(f"| {env_id} | {rate['steps_per_s']:.0f} | {rate['us_per_step']:.0f} |")
    lines += [
        "",
        f"Vector env (make_vec, 32 slots, {results['numba_threads']} numba threads, "
        f"{results['numba_threading_layer']}): {results['vec_env_steps_per_s_32']:.0f} env-steps/s, "
        f"{results['vec_over_single_32']:.1f}x the single env. The step kernel alone on the "
        f"{results['numba_threads']} threads (the batch's Python side free) would give "
        f"{results['vec_bound_32']:.0f} env-steps/s ({results['vec_bound_over_single_32']:.1f}x the single env)",
        "",
        f"Maps of several shapes in one batch (map_sources): 32 slots of Explore-v0's 64 x 64 maps in a canvas "
        f"of 240 x 320 cells step at {results['canvas_kernel_over_alone_32']:.2f}x the rate of the maps alone "
        f"in the step kernel ({results['canvas']['canvas']['kernel_env_steps_per_s']:.0f} against "
        f"{results['canvas']['alone']['kernel_env_steps_per_s']:.0f} env-steps/s) and "
        f"{results['canvas_step_over_alone_32']:.2f}x in a whole step, which copies the canvas-sized observation",
        "",
        "Teams on one shared map (envs.multi.parallel_env, Explore-v0's settings, random actions): "
        + ", ".join(
            f"{k} robot(s) {results[f'multi_steps_per_s_k{k}']:.0f} team steps/s"
            + ("" if k == 1 else f" ({results[f'multi_k{k}_over_k1']:.2f}x one robot's)")
            for k in TEAM_SIZES
        ),
        "",
        "| stage of a batched step (32 slots) | us per env-step |",
        "|---|---:|",
    ]
    prof = results["batch_profile"]
    for stage, us in prof["us_per_env_step"].items():
        lines.append(f"| {stage} | {us:.1f} |")
    lines += [
        f"| (step kernel on one thread / on all threads) | {prof['serial_kernel_us']:.1f} / "
        f"{prof['parallel_kernel_us']:.1f} |",
        "",
        "| PPO, shipped configuration (8 envs) | torch threads (envs stepping / PPO training) | fps |",
        "|---|---|---:|",
    ]
    for key, fps in results["ppo"].items():
        vec_kind, threads = key.split("_torch")
        rollout, _, upd = threads.partition("_update")
        lines.append(f"| {vec_kind} | {rollout} / {upd or rollout} | {fps:.0f} |")
    lines.append(
        f"\nPPO through the adapter over the batch / through DummyVecEnv (default torch threads): "
        f"{results['ppo_vec_over_dummy']:.2f}x. PPO alone, on a frozen env that costs nothing: "
        f"{results['ppo_fps_free_env']:.0f} fps, so no env path can be more than "
        f"{results['ppo_free_over_dummy']:.2f}x DummyVecEnv. The docs' recipe built by hand "
        f"(make_model's own threads): {results['ppo_fps_recipe']:.0f} fps, "
        f"{results['ppo_recipe_over_train_py']:.2f}x train.py's path (goal: at least 0.8)"
    )
    p = results["planning"]
    lines += [
        "",
        "| planner (exactmap/Explore-v0) | ms per decision (median) | 90th percentile | ms per act (mean) |",
        "|---|---:|---:|---:|",
    ]
    for name in ("frontier", "infogain", "lookahead", "ppo-views-mixed"):
        q = p[name]
        lines.append(
            f"| {name} | {q['decision_ms_median']:.1f} | {q['decision_ms_p90']:.1f} | {q['act_ms_mean']:.2f} |"
        )
    lines.append(
        f"\nThe view agent's decision over the lookahead planner's (medians): {p['views_mixed_over_lookahead']:.3f}x"
    )
    lines += [
        "",
        f"Candidate views per second (90 rays, 3 m): exact {p['candidates_per_s_exact']:.0f}, "
        f"banded {p['candidates_per_s_banded']:.0f} "
        f"({p['candidates_per_s_banded'] / p['candidates_per_s_exact']:.1f}x); "
        f"banded against exact: largest error {100 * p['banded_max_rel_error']:.3f} %, "
        f"largest stated bound {100 * p['banded_max_rel_bound']:.3f} %",
    ]
    if "cli_help_s" in results:
        lines += ["", startup_table(results)]
    if "parallel" in results:
        lines.append(parallel_table(results["parallel"]))
    return "\n".join(lines)


def run_benchmark(config: BenchmarkConfig) -> dict[str, Any]:
    """Measure what ``config`` asks for, print the tables (stdout) and progress (stderr), write the JSON.

    :return: the figures (what ``config.json_path`` receives).
    """
    print("timing (best of several rounds per figure)...", file=sys.stderr)
    if config.parallel_only:
        results: dict[str, Any] = {"parallel": run_parallel(config.quick)}
        results.update({k: v for k, v in results["parallel"].items() if k in PARALLEL_KEYS})
        print(parallel_table(results["parallel"]))
    else:
        results = run(config.quick, parallel=not config.no_parallel)
        print(table(results))
    if config.json_path is not None:
        config.json_path.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(config.json_path, json.dumps(results, indent=2))
        print(f"wrote {config.json_path}", file=sys.stderr)
    return results
