"""The parallel figures: evaluation on local workers and on Ray against the serial run, the
machine's own parallel capacity measured in the same run, PPO on Ray actors against the local batch,
and the bytes that travel."""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.benchmark.ppo import time_ppo_fresh
from agents.benchmark.views import time_view_decisions
from agents.evaluation.runner import evaluate

__all__ = ["EVAL_RUN", "PARALLEL_KEYS", "parallel_capacity", "parallel_table", "run_parallel", "transfer_sizes"]


def _spin(n: int, start: Any, out: Any) -> None:
    """A fixed CPU-bound loop (pure Python), timed from a common start: the machine's parallel capacity."""
    start.wait()
    t0 = time.perf_counter()
    x = 0
    for i in range(n):
        x = (x * 31 + i) % 1_000_003
    out.put(time.perf_counter() - t0)


def parallel_capacity(n: int, processes: int) -> float:
    """Throughput of ``processes`` processes running the same loop at once over one process's
    (2.0: two full cores; about 1.2-1.3: two hyperthreads of one core)."""

    def wall(k: int) -> float:
        ctx = mp.get_context("spawn")
        start, out = ctx.Event(), ctx.Queue()
        procs = [ctx.Process(target=_spin, args=(n, start, out)) for _ in range(k)]
        for p in procs:
            p.start()
        time.sleep(1.0)  # every process is up and waiting (spawn imports this module)
        start.set()
        times = [out.get() for _ in procs]
        for p in procs:
            p.join()
        return max(times)

    one = min(wall(1) for _ in range(2))
    many = min(wall(processes) for _ in range(2))
    return processes * one / many


def cpu_times() -> list[int] | None:
    """The machine's CPU time counters (``/proc/stat``'s ``cpu`` line: user, nice, system, idle,
    iowait, irq, softirq, steal), or None where there is no ``/proc``."""
    try:
        with open("/proc/stat") as f:
            return [int(v) for v in f.readline().split()[1:9]]
    except (OSError, ValueError):
        return None


def steal_fraction(start: list[int] | None, end: list[int] | None) -> float | None:
    """The share of the CPU time between two :func:`cpu_times` that the host took from this
    virtual machine (steal time: the timings ran on less than the machine's cores meanwhile)."""
    if start is None or end is None:
        return None
    delta = [b - a for a, b in zip(start, end)]
    return delta[7] / max(sum(delta), 1)


#: The fixed evaluation run of the throughput figures.
EVAL_RUN: dict[str, Any] = {"env_id": "exactmap/Explore-v0", "agents": ["frontier"], "episodes": 20, "seed": 0}


def time_evaluation(run: dict[str, Any], **backend: Any) -> float:
    """Episodes per second of the evaluation ``run`` into a fresh folder (the whole ``evaluate``
    call: worker start-up included)."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        evaluate(Path(tmp) / "run", progress=False, log=None, **run, **backend)
        return run["episodes"] / (time.perf_counter() - t0)


def transfer_sizes() -> dict:
    """Bytes that travel (pickled, as Ray and the local pipes send them): an evaluation's spec, one
    episode's task and outcome (no frame: only episode 0 sends one), and one step of an actor of
    RayVecEnv with 4 envs (its actions down, its observations, rewards, dones and infos up)."""
    import gymnasium as gym

    from agents.parallel.spec import EvalSpec, WorkerState
    from agents.rl.crop import CROP_KWARGS
    from agents.rl.vec_env import SB3VecEnvAdapter
    from envs import EgocentricCropVector

    spec = EvalSpec(EVAL_RUN["env_id"], {}, ("frontier",), 0, None, None, {}, 1)
    state = WorkerState(spec, check_files=False)
    outcome = state.outcome("frontier", 1)
    assert outcome.result is not None, outcome.error
    frame = state.run("frontier", 0).frame
    state.close()
    # What an actor of RayVecEnv steps (agents.rl.ray_vec_env): a cropped native batch behind the SB3
    # adapter, seeded 0-3; it sends up the step's observations, rewards, dones, infos and reset infos.
    venv = SB3VecEnvAdapter(EgocentricCropVector(gym.make_vec(EVAL_RUN["env_id"], num_envs=4), **CROP_KWARGS))
    venv.seed(0)
    venv.set_options([{}] * 4)
    venv.reset()
    actions = np.zeros(4, dtype=np.int64)
    obs, rewards, dones, infos = venv.step(actions)
    step = (obs, rewards, dones, infos, venv.reset_infos)
    venv.close()
    return {
        "spec_bytes": len(pickle.dumps(spec)),
        "task_bytes": len(pickle.dumps(("frontier", 1))),
        "outcome_bytes": len(pickle.dumps(outcome)),
        "steps_per_episode": outcome.result.row["steps"],
        "frame_bytes": int(frame.nbytes) if frame is not None else 0,
        "step_actions_bytes_4envs": len(pickle.dumps(actions)),
        "step_result_bytes_4envs": len(pickle.dumps(step)),
    }


def run_parallel(quick: bool) -> dict:
    """Evaluation on local workers and Ray against the serial run, the machine's own parallel
    capacity measured in the same run, PPO on RayVecEnv against the local batch, transfer sizes."""
    from agents.common.raycluster import ray_session

    run = dict(EVAL_RUN, episodes=4) if quick else dict(EVAL_RUN)
    out: dict = {"load_average_1min_at_start": os.getloadavg()[0], "eval_run": run}
    times_at_start = cpu_times()
    spins = 2_000_000 if quick else 20_000_000
    # Measured at the start and again at the end, the best kept: while the host takes CPU from this
    # machine (`top`'s steal time) two processes get less than two cores for a while.
    capacity = [parallel_capacity(spins, 2)]
    print(f"  parallel capacity, 2 processes   {capacity[0]:.2f}x one", file=sys.stderr)
    # Runs of 1-3 s on a machine with slow phases lasting seconds: the warm figures are each the
    # best of two runs, and the serial one brackets the others (one run before, one after).
    time_evaluation(run)  # warm-up: the kernels' caches loaded in this process
    serial = [time_evaluation(run)]
    out["eval_eps_per_s_workers2"] = time_evaluation(run, workers=2)
    # The forkserver has imported already.
    out["eval_eps_per_s_workers2_warm"] = max(time_evaluation(run, workers=2) for _ in range(2))
    t0 = time.perf_counter()
    with ray_session(None, num_cpus=2):
        out["ray_start_s"] = time.perf_counter() - t0
        out["eval_eps_per_s_ray2"] = time_evaluation(run, backend="ray")
        # Its workers hold the env already.
        out["eval_eps_per_s_ray2_warm"] = max(time_evaluation(run, backend="ray") for _ in range(2))
    serial.append(time_evaluation(run))
    # Each PPO figure in a process of its own (time_ppo_fresh; RayVecEnv's starts its own local
    # instance of 2 CPUs); two rounds, the paths interleaved, the best of each: both see the
    # machine's fast phases.
    ppo_steps = 256 if quick else 4096
    # Torch threads while the envs step and while PPO trains: 1 and 1, 2 and 2, 1 and 2 (train.py's
    # default, agents.rl.training.TorchThreadsByPhase).
    for _ in range(1 if quick else 2):
        for threads, update in ((1, 1), (2, 2), (1, 2)):
            for vec_kind in ("native", "ray"):
                fps = time_ppo_fresh(vec_kind, threads, ppo_steps, 32 if quick else None, update)
                key = f"ppo_fps_{vec_kind}_torch{threads}" + ("" if update == threads else f"_update{update}")
                out[key] = max(out.get(key, 0.0), fps)
                print(
                    f"  PPO {vec_kind:<6} torch threads {threads}, {update} training  {fps:>8.0f} fps", file=sys.stderr
                )
    # The view env, one env against two processes, interleaved, the best of each.
    view_decisions = 20 if quick else 300
    for _ in range(1 if quick else 2):
        for key, n_envs, subproc in (
            ("view_decisions_per_s_dummy1", 1, False),
            ("view_decisions_per_s_subproc2", 2, True),
        ):
            rate = time_view_decisions(n_envs, subproc, view_decisions)
            out[key] = max(out.get(key, 0.0), rate)
            print(
                f"  view env, {n_envs} env(s){' in processes' if subproc else ''}  {rate:>8.1f} decisions/s",
                file=sys.stderr,
            )
    out["view_subproc2_over_dummy1"] = out["view_decisions_per_s_subproc2"] / out["view_decisions_per_s_dummy1"]
    out["eval_eps_per_s_serial"] = max(serial)
    capacity.append(parallel_capacity(spins, 2))
    print(f"  parallel capacity, 2 processes   {capacity[1]:.2f}x one (at the end)", file=sys.stderr)
    out["parallel_capacity_2"], out["parallel_capacity_2_runs"] = max(capacity), capacity
    for key in [k for k in out if k.startswith("eval_eps_per_s")]:
        print(f"  {key:<32} {out[key]:.2f}", file=sys.stderr)
    for name in ("workers2", "workers2_warm", "ray2", "ray2_warm"):
        out[f"{name}_over_serial"] = out[f"eval_eps_per_s_{name}"] / out["eval_eps_per_s_serial"]
        out[f"{name}_of_capacity"] = out[f"{name}_over_serial"] / out["parallel_capacity_2"]
    for vec_kind in ("native", "ray"):
        out[f"ppo_fps_{vec_kind}"] = max(v for k, v in out.items() if k.startswith(f"ppo_fps_{vec_kind}_torch"))
    out["ppo_ray_over_native"] = out["ppo_fps_ray"] / out["ppo_fps_native"]
    out["transfer"] = transfer_sizes()
    out["load_average_1min_at_end"] = os.getloadavg()[0]
    out["steal_fraction"] = steal_fraction(times_at_start, cpu_times())
    return out


#: The figures of :func:`run_parallel` at the top level of the results.
PARALLEL_KEYS = ("eval_eps_per_s_serial", "eval_eps_per_s_workers2", "eval_eps_per_s_ray2", "parallel_capacity_2",
                 "workers2_warm_of_capacity", "ray2_warm_of_capacity", "ppo_fps_ray",
                 "ppo_ray_over_native", "view_decisions_per_s_dummy1", "view_decisions_per_s_subproc2",
                 "view_subproc2_over_dummy1")  # fmt: skip


def parallel_table(p: dict) -> str:
    t = p["transfer"]
    return "\n".join(
        [
            "",
            f"Parallel evaluation ({p['eval_run']['episodes']}-episode frontier run on {p['eval_run']['env_id']}, "
            "episodes/s; "
            f"load average {p['load_average_1min_at_start']:.1f} at the start, {p['load_average_1min_at_end']:.1f} "
            "at the end"
            + (
                ""
                if p.get("steal_fraction") is None
                else f"; the host took {100 * p['steal_fraction']:.0f} % of the CPU time as steal time"
            )
            + "):",
            "",
            "| backend | episodes/s | over serial | of the machine's capacity |",
            "|---|---:|---:|---:|",
            f"| serial (this process, best of 2) | {p['eval_eps_per_s_serial']:.2f} | 1.00x | |",
            f"| --workers 2 | {p['eval_eps_per_s_workers2']:.2f} | {p['workers2_over_serial']:.2f}x | "
            f"{100 * p['workers2_of_capacity']:.0f} % |",
            f"| --workers 2, second run (best of 2) | {p['eval_eps_per_s_workers2_warm']:.2f} | "
            f"{p['workers2_warm_over_serial']:.2f}x | {100 * p['workers2_warm_of_capacity']:.0f} % |",
            f"| --backend ray, 2 CPUs | {p['eval_eps_per_s_ray2']:.2f} | {p['ray2_over_serial']:.2f}x | "
            f"{100 * p['ray2_of_capacity']:.0f} % |",
            f"| --backend ray, workers warm (best of 2) | {p['eval_eps_per_s_ray2_warm']:.2f} | "
            f"{p['ray2_warm_over_serial']:.2f}x | {100 * p['ray2_warm_of_capacity']:.0f} % |",
            "",
            f"Parallel capacity (2 processes of a fixed loop over 1, best of the start and the end): "
            f"{p['parallel_capacity_2']:.2f}x; "
            f"a local Ray instance starts in {p['ray_start_s']:.1f} s",
            "",
            "| PPO, 8 envs (fps, best of 2 interleaved runs) | torch 1 thread | 2 threads | 1, 2 while training |",
            "|---|---:|---:|---:|",
            f"| native batch | {p['ppo_fps_native_torch1']:.0f} | {p['ppo_fps_native_torch2']:.0f} | "
            f"{p['ppo_fps_native_torch1_update2']:.0f} |",
            f"| RayVecEnv, 2 actors x 4 envs | {p['ppo_fps_ray_torch1']:.0f} | {p['ppo_fps_ray_torch2']:.0f} | "
            f"{p['ppo_fps_ray_torch1_update2']:.0f} |",
            "",
            f"PPO on RayVecEnv / on the native batch (best threads each): {p['ppo_ray_over_native']:.2f}x",
            "View env (ExploreViews-v0, random valid slots), decisions/s: "
            f"one env {p['view_decisions_per_s_dummy1']:.1f}, "
            f"two in processes (--vec subproc) {p['view_decisions_per_s_subproc2']:.1f}, "
            f"{p['view_subproc2_over_dummy1']:.2f}x",
            f"Transfer: spec {t['spec_bytes']} B once per worker; per episode a task of {t['task_bytes']} B down "
            f"and an outcome of {t['outcome_bytes']} B up ({t['steps_per_episode']} steps; episode 0 adds its "
            f"frame, {t['frame_bytes']} B); per step of a 4-env actor {t['step_actions_bytes_4envs']} B down, "
            f"{t['step_result_bytes_4envs']} B up",
        ]
    )
