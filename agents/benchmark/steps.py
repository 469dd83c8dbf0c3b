"""The env figures: steps per second of the single envs and of the native vector env, what a canvas
for maps of several shapes costs (:func:`time_canvas`), and where the time of a batched step goes
(:func:`profile_batch`, each stage of the step kernel timed on its own, the readings' sampling
among them)."""

from __future__ import annotations

import math
import time
from typing import Any, cast

import gymnasium as gym
import numpy as np
from numba import njit

import envs  # noqa: F401  (registers the exactmap/ ids)
from envs.core import run_step
from envs.core.step import STEP, StepParams, Workspace, make_spec, step_slots, step_slots_parallel
from envs.robot import move_kernel
from envs.vector import ActiveMappingVectorEnv
from ism.batch import method_kernel_args, scan_slot
from ism.raycast import cast_scan
from ism.sampling import sample_into
from ism.sensor import SensorParams

__all__ = ["CANVAS_SOURCES", "ENV_IDS", "profile_batch", "time_canvas", "time_env", "time_vector"]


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


def time_batch(env_id: str, num_envs: int, steps: int, passes: int) -> float:
    """Env-steps per second of ``gymnasium.make_vec(env_id, num_envs)`` (whatever batch its id
    registers; Gymnasium's own for one without a vector entry point) under seeded random actions,
    best of ``passes``."""
    venv = gym.make_vec(env_id, num_envs=num_envs)
    best = _best_batch_seconds(venv, steps, passes)
    venv.close()
    return num_envs * steps / best


def _best_batch_seconds(venv: Any, steps: int, passes: int) -> float:
    """Seconds of ``steps`` batch steps of ``venv`` under seeded random actions, best of ``passes``
    after a pass that compiles and warms up."""
    venv.reset(seed=0)
    venv.action_space.seed(0)
    actions = [venv.action_space.sample() for _ in range(steps)]
    best = math.inf
    for k in range(passes + 1):
        t0 = time.perf_counter()
        for a in actions:
            venv.step(a)
        if k:
            best = min(best, time.perf_counter() - t0)
    return best


#: The maps of :func:`time_canvas`: Explore-v0's, with a source of 240 x 320-cell maps (the
#: DungeonMaps' size) of a weight so small that no slot ever draws one; it only sets the canvas.
CANVAS_SOURCES = [
    {"map_source": "rooms"},
    {"map_source": "rooms", "map_kwargs": {"shape": (240, 320)}, "weight": 1e-12},
]


def time_vector(env_id: str, num_envs: int, steps: int, passes: int, **settings: Any) -> dict:
    """Env-steps per second of ``gymnasium.make_vec(env_id, num_envs, **settings)`` under seeded
    random actions (autoresets included), best of ``passes``; and of the step kernel alone
    (``kernel_env_steps_per_s``: :func:`envs.core.run_step` moving every slot forward, no
    observation, no resets)."""
    venv = gym.make_vec(env_id, num_envs=num_envs, **settings)
    best = _best_batch_seconds(venv, steps, passes)
    sim = cast(ActiveMappingVectorEnv, venv.unwrapped).sim
    forward, still = np.full(num_envs, 0.2), np.zeros(num_envs)
    kernel = math.inf
    for k in range(passes + 1):
        t0 = time.perf_counter()
        for _ in range(steps):
            run_step(sim, forward, still)
        if k:
            kernel = min(kernel, time.perf_counter() - t0)
    return {
        "env_steps_per_s": num_envs * steps / best,
        "us_per_batch_step": best * 1e6 / steps,
        "kernel_env_steps_per_s": num_envs * steps / kernel,
    }


def time_canvas(num_envs: int, steps: int, passes: int) -> dict:
    """The cost of a canvas: Explore-v0's 64 x 64 maps in slots sized for 240 x 320 cells
    (:data:`CANVAS_SOURCES`) against the same maps alone, the two timed in turn. The step kernel's
    work follows each slot's own map, so their ratio (:func:`agents.benchmark.run.env_figures`) is
    about 1; a whole step also copies the canvas-sized observation."""
    alone = time_vector("exactmap/Explore-v0", num_envs, steps, passes)
    canvas = time_vector("exactmap/Explore-v0", num_envs, steps, passes, map_sources=CANVAS_SOURCES)
    return {"alone": alone, "canvas": canvas}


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
    st, cfg = u.state, u.config
    # The kernel spec and the scratch of a step, made from the env's public config as the env makes
    # its own (nothing private of it is read); the stages write into this scratch, the env's own
    # step (the whole step below) into its own.
    code, mparams = method_kernel_args(cfg.ism, u.resolution_m, **cfg.ism_options)
    spec = make_spec(cfg, code, u.map_shape[1])
    work = Workspace(num_envs, u.angles_rad.size)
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
            mparams,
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
            spec.method_code,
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
