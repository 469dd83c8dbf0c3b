"""Measure the core kernels in one run: ns per ray-cell of every scan-update method, the plain
NumPy version of the exact update, brute-force enumeration against Proposition 1, the step
rate of the environments, and the planners (time per decision, candidate views per second).

    python scripts/benchmark.py [--json PATH] [--quick]

It also measures the native vector env (``gymnasium.make_vec``, 32 slots) against the single env,
profiles one batched step, and times PPO training through the SB3 adapter over the batch and
through SB3's ``DummyVecEnv``.

Figures are ratios measured in the same process on the same inputs; absolute times depend on
the machine. No test asserts on them.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import pickle
import platform
import queue
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numba
import numpy as np
import torch
from numba import njit
from stable_baselines3.common.vec_env import VecEnvWrapper

import envs  # noqa: F401  (registers the exactmap/ ids)
import ism
from agents.cli.arguments import ArgumentParser, HelpFormatter, output_file
from agents.common.interrupt import interruptible
from agents.evaluation.runner import evaluate
from agents.planning.frontier import FrontierAgent
from agents.planning.infogain import InfoGainAgent
from agents.rl.sb3 import DEFAULT_HYPERPARAMS, make_model, make_training_vec_env
from agents.rl.training import TorchThreadsByPhase, default_torch_threads, update_torch_threads
from envs.core.step import STEP, StepParams, step_slots, step_slots_parallel
from envs.robot import move_kernel
from envs.unwrapped import base_env
from envs.vector import ActiveMappingVectorEnv
from ism.batch import scan_slot
from ism.files import write_text_atomic
from ism.gain import scan_gains
from ism.oracles.reference import synergistic_update_numpy
from ism.paper1d import PAPER_1D, best_time, time_1d
from ism.raycast import cast_scan
from ism.sampling import sample_into
from ism.sensor import SensorParams


def rooms_truth(cells: int, seed: int) -> np.ndarray:
    """A square map with outer walls and a few inner walls with doors, as a boolean array."""
    rng = np.random.default_rng(seed)
    occ = np.zeros((cells, cells), dtype=bool)
    occ[[0, -1], :] = True
    occ[:, [0, -1]] = True
    for _ in range(4):
        k = int(rng.integers(cells // 8, cells - cells // 8))
        door = int(rng.integers(2, cells - cells // 6))
        if rng.random() < 0.5:
            occ[k, :] = True
            occ[k, door : door + cells // 8] = False
        else:
            occ[:, k] = True
            occ[door : door + cells // 8, k] = False
    return occ


def scan_case(cells: int, n_rays: int, seed: int = 0) -> dict:
    """A grid, a sensor at its centre whose rays reach the walls, and one sampled scan."""
    res = 0.05
    side = cells * res
    sensor = ism.lidar(n_rays=n_rays, max_range_m=0.5 * side * math.sqrt(2.0))
    # The first author's map prior; the outer walls close the world, so nothing lies outside the grid.
    grid = ism.OccupancyGrid((cells, cells), res, prior=0.1, outside_prior=0.0)
    truth = rooms_truth(cells, seed)
    rng = np.random.default_rng(seed)
    free = np.argwhere(~truth[cells // 4 : -cells // 4, cells // 4 : -cells // 4]) + cells // 4
    r, c = free[rng.integers(len(free))]
    pose = ((c + 0.37) * res, (r + 0.61) * res, 0.3)
    angles = sensor.angles()
    readings = sensor.sample(ism.cast_ranges(truth, grid, pose, angles, sensor.z_max_m), rng)
    ray_cells = 0
    for a in angles:
        ray = ism.traverse_ray(grid, pose[0], pose[1], pose[2] + a, sensor.z_max_m)
        ray_cells += int(np.count_nonzero(ray.entry_m >= sensor.z_min_m))
    return dict(grid=grid, sensor=sensor, pose=pose, angles=angles, readings=readings, ray_cells=ray_cells)


def time_scan(case: dict, method: str, min_seconds: float, repeats: int) -> float:
    """Seconds per scan update; every call starts from the same map (restoring it is not counted)."""
    grid = case["grid"].copy()
    start = grid.prob.copy()
    args = (case["pose"], case["angles"], case["readings"], case["sensor"])

    def restore() -> None:
        np.copyto(grid.prob, start)

    def update() -> None:
        restore()
        if method == "numpy":
            synergistic_update_numpy(grid, *args)
        else:
            ism.update_scan(grid, *args, method=method)

    return best_time(update, min_seconds, repeats) - best_time(restore, min_seconds, repeats)


#: Env ids whose step rate is measured.
ENV_IDS = ("exactmap/Explore-v0", "exactmap/ExploreKinect-v0", "exactmap/PaperScenario-v0")


def time_env(env_id: str, steps: int, passes: int) -> dict:
    """Steps per second of ``env_id`` under seeded random actions (resets included), best of ``passes``."""
    env = gym.make(env_id)
    env.action_space.seed(0)
    env.reset(seed=0)
    best = math.inf
    for k in range(passes + 1):  # the first pass compiles and warms up
        t0 = time.perf_counter()
        for _ in range(steps):
            *_, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
        if k:
            best = min(best, time.perf_counter() - t0)
    return {"steps_per_s": steps / best, "us_per_step": best * 1e6 / steps}


def time_vector(env_id: str, num_envs: int, steps: int, passes: int) -> dict:
    """Env-steps per second of ``gymnasium.make_vec(env_id, num_envs)`` under seeded random actions
    (autoresets included), best of ``passes``."""
    venv = gym.make_vec(env_id, num_envs=num_envs)
    venv.reset(seed=0)
    venv.action_space.seed(0)
    actions = [venv.action_space.sample() for _ in range(steps)]
    best = math.inf
    for k in range(passes + 1):  # the first pass compiles and warms up
        t0 = time.perf_counter()
        for a in actions:
            venv.step(a)
        if k:
            best = min(best, time.perf_counter() - t0)
    return {"env_steps_per_s": num_envs * steps / best, "us_per_batch_step": best * 1e6 / steps}


@njit(cache=False)
def _motion_only(occ, geometry, pose, radius, out):
    for i in range(pose.shape[0]):
        out[i] = move_kernel(occ[i], geometry, pose[i, 0], pose[i, 1], pose[i, 2], 0.2, 0.0, radius, 0.05)[0]


@njit(cache=False)
def _cast_only(occ, geometry, pose, angles, z_max, out):
    for i in range(pose.shape[0]):
        cast_scan(occ[i], geometry, pose[i, 0], pose[i, 1], pose[i, 2], angles, z_max, out[i])


@njit(cache=False)
def _sample_only(first_hit, s, rng, u_pick, u, out):
    for i in range(first_hit.shape[0]):
        sample_into(
            first_hit[i],
            s.z_min_m,
            s.z_max_m,
            s.w_hit,
            s.sigma_a_m,
            s.sigma_b_per_m,
            s.sigma_linear,
            s.w_max,
            s.q_max,
            s.w_short,
            s.lambda_short_per_m,
            rng[i],
            u_pick[i],
            u[i],
            out[i],
        )


@njit(cache=False)
def _update_only(code, mparams, prob, geometry, pose, angles, ranges, s, p_min, p_max, outside, grids):
    ratio, expo, delta, weight, mark, touched, before = grids
    for i in range(pose.shape[0]):
        scan_slot(
            code,
            mparams,
            prob[i],
            geometry,
            pose[i, 0],
            pose[i, 1],
            pose[i, 2],
            angles,
            ranges[i],
            s,
            p_min[i],
            p_max[i],
            outside[i],
            ratio[i],
            expo[i],
            delta[i],
            weight[i],
            mark[i],
            touched[i],
            before[i],
        )


def profile_batch(num_envs: int, rounds: int) -> dict:
    """Where the time of a batched step of Explore-v0 goes, in microseconds per env-step.

    Each stage of the step kernel is timed on its own over the slots, one thread; "metrics and the
    rest" is the serial kernel's time less those stages. The Python side (actions, observation,
    info, autoresets) is a whole ``step`` less the parallel kernel call.
    """
    venv = gym.make_vec("exactmap/Explore-v0", num_envs=num_envs)
    venv.reset(seed=0)
    venv.action_space.seed(0)
    for _ in range(30):  # a few steps into the episodes, so the maps are partly known
        venv.step(venv.action_space.sample())
    u = cast(ActiveMappingVectorEnv, venv.unwrapped)  # the batched env exactmap/ ids make
    st, spec, work = u.state, u.sim.spec, u.sim.work
    named = StepParams(*spec.params)
    g = st.grids
    geometry = g.geometry()
    mode = np.full(num_envs, STEP, dtype=np.int64)
    forward, still = np.full(num_envs, 0.2), np.zeros(num_envs)
    prob0, rng0 = g.prob.copy(), st.rng.copy()
    state0 = st.copy()

    def best(fn, restore=None) -> float:
        times = []
        for _ in range(rounds):
            if restore is not None:
                restore()
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        return min(times) * 1e6 / num_envs

    def restore_all() -> None:
        # Every array of the state back to where the profile started.
        for name in (
            "truth",
            "observed",
            "seen",
            "obs_map",
            "pose",
            "steps",
            "collisions",
            "path_length_m",
            "entropy_bits",
            "metrics",
            "rng",
            "readings_m",
        ):
            np.copyto(getattr(st, name), getattr(state0, name))
        np.copyto(g.prob, prob0)

    first_hit = np.empty_like(work.first_hit)
    readings = np.empty_like(work.first_hit)
    ranges = np.empty_like(work.first_hit)
    rng = rng0.copy()
    moved = np.empty(num_envs)
    stages = {
        "motion check": lambda: _motion_only(st.truth, geometry, st.pose, named.robot_radius_m, moved),
        "truth cast": lambda: _cast_only(st.truth, geometry, st.pose, spec.angles_rad, named.sim_z_max_m, first_hit),
        "sampling": lambda: _sample_only(first_hit, SensorParams(*spec.sim_sensor), rng, work.u_pick, work.u, readings),
    }
    out = {}
    for name, fn in stages.items():
        fn()  # compiles
        out[name] = best(fn)
    ranges[:] = np.where(readings >= SensorParams(*spec.map_sensor).z_max_m, np.inf, readings)
    scratch = g.scratch(u.config.ism)

    def update() -> None:
        _update_only(
            spec.method_code,
            spec.method_params,
            g.prob.reshape(num_envs, -1),
            geometry,
            st.pose,
            spec.angles_rad,
            ranges,
            SensorParams(*spec.map_sensor),
            g.p_min,
            g.p_max,
            g.outside_prior,
            scratch,
        )

    update()
    out["belief update"] = best(update, lambda: np.copyto(g.prob, prob0))
    args = work.kernel_args(st, u.config.ism)

    def kernel(parallel: bool):
        k = step_slots_parallel if parallel else step_slots
        return lambda: k(
            mode,
            forward,
            still,
            spec.params,
            geometry,
            spec.method_code,
            spec.method_params,
            spec.angles_rad,
            spec.sim_sensor,
            spec.map_sensor,
            *args,
        )

    serial = best(kernel(False), restore_all)
    out["metrics and the rest"] = max(serial - sum(out.values()), 0.0)
    parallel = best(kernel(True), restore_all)
    whole = best(lambda: venv.step(venv.action_space.sample()), restore_all)
    out["Python (actions, obs, info, resets)"] = max(whole - parallel, 0.0)
    return {"us_per_env_step": out, "serial_kernel_us": serial, "parallel_kernel_us": parallel, "step_us": whole}


class FrozenVecEnv(VecEnvWrapper):
    """The wrapped VecEnv's first observations returned at every step without stepping it (reward
    0, no episode end): PPO's own cost per frame, the ceiling of every env path's fps."""

    def reset(self) -> Any:
        self._obs = self.venv.reset()
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        pass

    def step_wait(self) -> Any:
        n = self.num_envs
        return self._obs, np.zeros(n, dtype=np.float32), np.zeros(n, dtype=np.bool_), [{} for _ in range(n)]


def time_ppo(
    vec: str,
    torch_threads: int,
    steps: int,
    n_steps: int | None = None,
    frozen: bool = False,
    update_threads: int | None = None,
) -> float:
    """Frames per second of PPO with the shipped configuration (8 envs, :data:`DEFAULT_HYPERPARAMS`)
    on Explore-v0, after one rollout of warm-up; ``frozen``: on :class:`FrozenVecEnv` over ``vec``.
    Torch runs ``torch_threads`` threads while the envs step and ``update_threads`` (default: the
    same) while PPO trains, as ``scripts/train.py`` does (:class:`agents.rl.training.TorchThreadsByPhase`)."""
    saved = torch.get_num_threads()
    torch.set_num_threads(torch_threads)
    phases = TorchThreadsByPhase(torch_threads, torch_threads if update_threads is None else update_threads)
    try:
        venv = make_training_vec_env("exactmap/Explore-v0", 8, 0, vec=vec)
        if frozen:
            venv = FrozenVecEnv(venv)
        hyper: dict[str, Any] = {} if n_steps is None else {"n_steps": n_steps, "batch_size": n_steps * 2}
        model = make_model("ppo", venv, 0, **hyper)
        rollout = (n_steps or DEFAULT_HYPERPARAMS["ppo"]["n_steps"]) * 8
        model.learn(rollout, callback=phases)
        t0 = time.perf_counter()
        model.learn(steps, reset_num_timesteps=False, callback=phases)
        fps = steps / (time.perf_counter() - t0)
        venv.close()
    finally:
        torch.set_num_threads(saved)
    return fps


def _ppo_in_process(args: tuple, out: Any) -> None:
    out.put(time_ppo(*args))


def time_ppo_fresh(
    vec: str,
    torch_threads: int,
    steps: int,
    n_steps: int | None = None,
    update_threads: int | None = None,
    frozen: bool = False,
) -> float:
    """:func:`time_ppo` in a fresh process, as a training run has one.

    Once numba's OpenMP pool has started in a process (the native batch starts it), its idle
    worker spins at 100 % of a core whenever torch computes, even on one torch thread (measured
    here: 1.95 s of CPU in 2 s of convolutions): a path timed after the native batch in the same
    process would share the cores with that thread.
    """
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    proc = ctx.Process(target=_ppo_in_process, args=((vec, torch_threads, steps, n_steps, frozen, update_threads), out))
    proc.start()
    try:
        while True:
            try:
                return out.get(timeout=1.0)
            except queue.Empty:
                if not proc.is_alive():
                    code = proc.exitcode
                    raise RuntimeError(f"the PPO timing process (vec={vec!r}) died, exit code {code}") from None
    finally:
        proc.join()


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
        time.sleep(1.0)  # every process is up and waiting (spawn imports this script)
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
    from agents.parallel.spec import EvalSpec, WorkerState
    from agents.rl.crop import CROP_KWARGS
    from agents.rl.ray_vec_env import _EnvActor

    spec = EvalSpec(EVAL_RUN["env_id"], {}, ("frontier",), 0, None, None, {}, 1)
    state = WorkerState(spec, check_files=False)
    outcome = state.outcome("frontier", 1)
    assert outcome.result is not None, outcome.error
    frame = state.run("frontier", 0).frame
    state.close()
    actor = _EnvActor(EVAL_RUN["env_id"], 4, {}, CROP_KWARGS)
    actor.reset([0, 1, 2, 3], [{}] * 4)
    actions = np.zeros(4, dtype=np.int64)
    step = actor.step(actions)
    actor.venv.close()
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
            f"Transfer: spec {t['spec_bytes']} B once per worker; per episode a task of {t['task_bytes']} B down "
            f"and an outcome of {t['outcome_bytes']} B up ({t['steps_per_episode']} steps; episode 0 adds its "
            f"frame, {t['frame_bytes']} B); per step of a 4-env actor {t['step_actions_bytes_4envs']} B down, "
            f"{t['step_result_bytes_4envs']} B up",
        ]
    )


def time_planning(quick: bool) -> dict:
    """Planning on the default id: time per decision of the frontier and information-gain agents
    (100 candidates), the time of a whole ``act`` call, and candidate views evaluated per second."""
    env = gym.make("exactmap/Explore-v0")
    out: dict = {}
    episodes = 1 if quick else 4
    for name, make in (("frontier", FrontierAgent), ("infogain", lambda e: InfoGainAgent(e, n_candidates=100))):
        agent = make(env)
        decisions, acts = [], []
        for episode in range(episodes + 1):  # the first episode compiles and warms up
            agent.reset(seed=episode)
            obs, info = env.reset(seed=episode)
            step_times = []
            while True:
                t0 = time.perf_counter()
                action = agent.act(obs, info)
                step_times.append(time.perf_counter() - t0)
                obs, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break
            if episode:
                decisions += agent.decision_times_s
                acts += step_times
        out[name] = {
            "decision_ms_median": 1e3 * float(np.median(decisions)),
            "decision_ms_p90": 1e3 * float(np.percentile(decisions, 90)),
            "act_ms_mean": 1e3 * float(np.mean(acts)),
            "decisions": len(decisions),
        }
        print(f"  {name:<10} {out[name]['decision_ms_median']:>8.2f} ms per decision (median)", file=sys.stderr)
    # Candidate views per second, on a map half explored by the frontier agent.
    agent = FrontierAgent(env)
    agent.reset(seed=0)
    obs, info = env.reset(seed=0)
    for _ in range(60):
        obs, *_, info = env.step(agent.act(obs, info))
    u = base_env(env)
    grid = u.grid
    assert grid is not None  # set by the reset above
    free = np.argwhere(grid.prob < u.config.free_threshold)
    rng = np.random.default_rng(0)
    cells = free[rng.choice(len(free), 100, replace=False)]
    x, y = grid.cell_to_world(cells[:, 0], cells[:, 1])
    poses = np.stack([x, y, rng.uniform(-math.pi, math.pi, 100)], axis=1)
    passes = 2 if quick else 5
    for method in ("exact", "banded"):
        scan_gains(grid, poses[:1], u.angles_rad, u.config.sensor, method)
        best = math.inf
        for _ in range(passes):
            t0 = time.perf_counter()
            scan_gains(grid, poses, u.angles_rad, u.config.sensor, method)
            best = min(best, time.perf_counter() - t0)
        out[f"candidates_per_s_{method}"] = len(poses) / best
        print(f"  gain {method:<7} {len(poses) / best:>8.0f} candidate views/s", file=sys.stderr)
    gains, bounds = scan_gains(grid, poses, u.angles_rad, u.config.sensor, "banded")
    exact, _ = scan_gains(grid, poses, u.angles_rad, u.config.sensor, "exact")
    out["banded_max_rel_error"] = float(np.max(np.abs(gains - exact) / exact))
    out["banded_max_rel_bound"] = float(np.max(bounds / exact))
    return out


def run(quick: bool, parallel: bool = True) -> dict:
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
    for cells, n_rays in ((128, 64), (512, 360)):
        case = scan_case(cells, n_rays)
        key = f"{cells}x{cells}_{n_rays}rays"
        methods = [*ism.METHODS, "numpy"]
        best = {m: math.inf for m in methods}
        for _ in range(passes):
            for method in methods:
                best[method] = min(best[method], time_scan(case, method, min_seconds, 2))
        row = {"ray_cells": case["ray_cells"]}
        for method in methods:
            seconds = best[method]
            row[method] = {"us_per_scan": seconds * 1e6, "ns_per_ray_cell": seconds * 1e9 / case["ray_cells"]}
            print(
                f"  {key:<18} {method:<11} {seconds * 1e6:>12.1f} us/scan "
                f"{row[method]['ns_per_ray_cell']:>10.2f} ns/ray-cell",
                file=sys.stderr,
            )
        results["methods"][key] = row
    repeats = 2 if quick else 5
    one_d = time_1d(PAPER_1D["cells"], min_seconds, repeats, approx=False)
    results["paper_1d"] = one_d
    m128, m512 = results["methods"]["128x128_64rays"], results["methods"]["512x512_360rays"]
    results["exact_ns_per_ray_cell_128"] = m128["exact"]["ns_per_ray_cell"]
    results["exact_ns_per_ray_cell_512"] = m512["exact"]["ns_per_ray_cell"]
    results["numpy_over_exact_128"] = m128["numpy"]["ns_per_ray_cell"] / m128["exact"]["ns_per_ray_cell"]
    results["numpy_over_exact_512"] = m512["numpy"]["ns_per_ray_cell"] / m512["exact"]["ns_per_ray_cell"]
    results["bruteforce_over_prop1_1d"] = one_d["ratio"]
    results["envs"] = {}
    for env_id in ENV_IDS:
        rate = time_env(env_id, 100 if quick else 1000, passes if quick else 3)
        results["envs"][env_id] = rate
        print(f"  {env_id:<28} {rate['steps_per_s']:>8.0f} steps/s", file=sys.stderr)
    results["env_steps_per_s"] = results["envs"][ENV_IDS[0]]["steps_per_s"]
    results["env_steps_per_s_raw"] = results["env_steps_per_s"]
    vec = time_vector(ENV_IDS[0], 32, 20 if quick else 200, passes if quick else 3)
    results["vec_env_steps_per_s_32"] = vec["env_steps_per_s"]
    results["vec_over_single_32"] = vec["env_steps_per_s"] / results["env_steps_per_s_raw"]
    results["numba_threads"] = numba.get_num_threads()
    results["numba_threading_layer"] = numba.threading_layer()
    print(f"  vector env, 32 slots        {vec['env_steps_per_s']:>8.0f} env-steps/s", file=sys.stderr)
    results["batch_profile"] = profile_batch(32, 3 if quick else 15)
    # The parallel step kernel alone bounds the batch (and its ratio to the single env) whatever
    # the Python side costs: a step is that call and more.
    kernel_us = results["batch_profile"]["parallel_kernel_us"]
    results["vec_bound_32"] = 1e6 / kernel_us
    results["vec_bound_over_single_32"] = results["vec_bound_32"] / results["env_steps_per_s_raw"]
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
        if quick:  # the smoke test: in this process (a script loaded by path cannot be spawned)
            return time_ppo(vec_kind, rollout, ppo_steps, 32, frozen, upd)
        return time_ppo_fresh(vec_kind, rollout, ppo_steps, None, upd, frozen)

    for _ in range(1 if quick else 2):
        for vec_kind, threads in settings.items():
            for rollout, upd in threads:
                fps = ppo_fps(vec_kind, rollout, upd)
                key = ppo_key(vec_kind, rollout, upd)
                results["ppo"][key] = max(results["ppo"].get(key, 0.0), fps)
                print(f"  PPO {vec_kind:<6} torch threads {rollout}/{upd}  {fps:>8.0f} fps", file=sys.stderr)
    results["ppo_fps_vec"] = results["ppo"][ppo_key("native", *defaults["native"])]
    results["ppo_fps_dummy"] = results["ppo"][ppo_key("dummy", *defaults["dummy"])]
    results["ppo_vec_over_dummy"] = results["ppo_fps_vec"] / results["ppo_fps_dummy"]
    # PPO alone (an env that costs nothing) bounds what any env path can reach: with a learner
    # time L per frame, vec over dummy is at most (L + dummy's env time) / L = free / dummy.
    results["ppo_fps_free_env"] = max(ppo_fps("native", update, update, frozen=True) for _ in range(1 if quick else 2))
    results["ppo_free_over_dummy"] = results["ppo_fps_free_env"] / results["ppo_fps_dummy"]
    print(f"  PPO frozen env torch threads {update}  {results['ppo_fps_free_env']:>8.0f} fps", file=sys.stderr)
    results["planning"] = time_planning(quick)
    if parallel and not quick:  # the smoke test stays short: these start processes and Ray (--parallel-only --quick)
        results["parallel"] = run_parallel(quick)
        results.update({k: v for k, v in results["parallel"].items() if k in PARALLEL_KEYS})
    return results


def ppo_key(vec: str, rollout: int, update: int) -> str:
    """The results' key of a PPO figure: ``native_torch1_update2`` (``native_torch2`` when both agree)."""
    return f"{vec}_torch{rollout}" + ("" if rollout == update else f"_update{update}")


#: The figures of :func:`run_parallel` at the top level of the results.
PARALLEL_KEYS = ("eval_eps_per_s_serial", "eval_eps_per_s_workers2", "eval_eps_per_s_ray2", "parallel_capacity_2",
                 "workers2_warm_of_capacity", "ray2_warm_of_capacity", "ppo_fps_ray",
                 "ppo_ray_over_native")  # fmt: skip


def table(results: dict) -> str:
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
        f"{results['ppo_free_over_dummy']:.2f}x DummyVecEnv"
    )
    p = results["planning"]
    lines += [
        "",
        "| planner (exactmap/Explore-v0) | ms per decision (median) | 90th percentile | ms per act (mean) |",
        "|---|---:|---:|---:|",
    ]
    for name in ("frontier", "infogain"):
        q = p[name]
        lines.append(
            f"| {name} | {q['decision_ms_median']:.1f} | {q['decision_ms_p90']:.1f} | {q['act_ms_mean']:.2f} |"
        )
    lines += [
        "",
        f"Candidate views per second (90 rays, 3 m): exact {p['candidates_per_s_exact']:.0f}, "
        f"banded {p['candidates_per_s_banded']:.0f} "
        f"({p['candidates_per_s_banded'] / p['candidates_per_s_exact']:.1f}x); "
        f"banded against exact: largest error {100 * p['banded_max_rel_error']:.3f} %, "
        f"largest stated bound {100 * p['banded_max_rel_bound']:.3f} %",
    ]
    if "parallel" in results:
        lines.append(parallel_table(results["parallel"]))
    return "\n".join(lines)


@interruptible("benchmark.py", "nothing is kept, the timings run again")
def main(argv: list[str] | None = None) -> int:
    parser = ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
    parser.add_argument("--json", type=output_file, help="also write the figures to this JSON file")
    parser.add_argument("--quick", action="store_true", help="short timing rounds (for smoke tests)")
    parser.add_argument(
        "--parallel-only", action="store_true", help="only the parallel evaluation, Ray and parallel-capacity figures"
    )
    parser.add_argument(
        "--no-parallel", action="store_true", help="everything but the figures of --parallel-only (a shorter run)"
    )
    args = parser.parse_args(argv)
    if args.parallel_only and args.no_parallel:
        parser.error("--parallel-only and --no-parallel exclude each other")
    print("timing (best of several rounds per figure)...", file=sys.stderr)
    if args.parallel_only:
        results = {"parallel": run_parallel(args.quick)}
        results.update({k: v for k, v in results["parallel"].items() if k in PARALLEL_KEYS})
        print(parallel_table(results["parallel"]))
    else:
        results = run(args.quick, parallel=not args.no_parallel)
        print(table(results))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(args.json, json.dumps(results, indent=2))
        print(f"wrote {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
