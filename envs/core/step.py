"""One env step as numba kernels over the slots of an :class:`envs.core.state.EpisodeState`.

A step of a slot: drive the disk robot (:func:`envs.robot.move_kernel`), cast the true first
hits (:func:`ism.raycast.cast_scan`), draw the readings from the slot's own random stream
(:func:`ism.sampling.sample_into`), update the belief (:func:`ism.batch.scan_slot`), and update
the region metrics from the cells the scan touched. :func:`step_slots` runs the slots one after
another (the single env), :func:`step_slots_parallel` over numba's threads (the vector env); both
call the same :func:`advance_slot`, so a slot of the batch and a single env take the same steps.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from envs.core.state import EpisodeState
from envs.metrics import cell_terms
from envs.robot import MAX_CHORD_RAD, move_kernel
from ism.batch import scan_slot
from ism.raycast import cast_scan
from ism.sampling import sample_into
from ism.sensor import BeamModel, SensorParams, _normalize_readings

__all__ = ["INFO_COLUMNS", "SCAN_ONLY", "SKIP", "STEP", "SimSpec", "StepParams", "Workspace", "info_table", "run_step"]

#: What a slot does in a call: nothing, move then scan, or scan where it stands (a reset).
SKIP, STEP, SCAN_ONLY = 0, 1, 2


#: Columns of :func:`info_table`, the numeric part of the env's info.
INFO_COLUMNS = (
    "entropy_bits",
    "entropy_removed_bits",
    "region_entropy_bits",
    "coverage",
    "brier",
    "log_loss_bits",
    "collided",
    "collisions",
    "path_length_m",
    "steps",
)


class StepParams(NamedTuple):
    """The scalars of a step, by name, as the kernels take them."""

    robot_radius_m: float
    max_chord_rad: float
    reward_scale: float
    collision_penalty: float
    coverage_goal: float
    entropy_goal_fraction: float
    max_steps: int
    free_threshold: float
    sim_z_max_m: float
    map_z_max_m: float
    map_no_return: float


class SimSpec(NamedTuple):
    """What stays fixed over a run: the step's scalars (:class:`StepParams`), the update method,
    the two sensors (:class:`ism.sensor.SensorParams`); the three as plain tuples, in their fields'
    order, which is how the step kernels take them."""

    params: tuple
    method_code: int
    method_params: np.ndarray
    angles_rad: np.ndarray
    sim_sensor: tuple
    map_sensor: tuple


def make_spec(config, method_code: int, method_params: np.ndarray) -> SimSpec:
    """The :class:`SimSpec` of an :class:`envs.EnvConfig`."""
    sim: BeamModel = config.sim
    sensor: BeamModel = config.sensor
    params = StepParams(
        robot_radius_m=float(config.robot_radius_m),
        max_chord_rad=MAX_CHORD_RAD,
        reward_scale=float(config.reward_scale),
        collision_penalty=float(config.collision_penalty),
        coverage_goal=float(config.coverage_goal),
        entropy_goal_fraction=float(config.entropy_goal_fraction),
        max_steps=int(config.max_steps),
        free_threshold=float(config.free_threshold),
        sim_z_max_m=float(sim.z_max_m),
        map_z_max_m=float(sensor.z_max_m),
        map_no_return=math.nan if sensor.no_return is None else float(sensor.no_return),
    )
    return SimSpec(
        tuple(params),
        method_code,
        method_params,
        sim.angles(),
        tuple(sim.kernel_params()),
        tuple(sensor.kernel_params()),
    )


@njit(cache=True, nogil=True, inline="always")
def _update_metrics(
    nt: int,
    touched: np.ndarray,
    prob: np.ndarray,
    seen: np.ndarray,
    obs_map: np.ndarray,
    truth: np.ndarray,
    region: np.ndarray,
    free: np.ndarray,
    observed: np.ndarray,
    metrics: np.ndarray,
    free_threshold: float,
) -> None:
    """The running region sums (:data:`envs.core.state.METRIC_FIELDS`) moved by the touched cells only:
    each cell's old contribution (``seen[c]``: probability, entropy, log-loss) out, its new one in.

    An observed cell that the scan left as it was (about half of them in an Explore-v0 episode,
    mostly cells held at a clamp) is skipped: its terms are the ones ``seen`` holds, so every sum
    would move by an exact 0.0, and skipping saves its two logs."""
    for j in range(nt):
        c = touched[j]
        p1 = prob[c]
        p0 = seen[c, 0]
        if p1 == p0 and observed[c]:
            continue
        seen[c, 0] = p1
        obs_map[c] = np.float32(p1)
        if region[c]:
            t = 1.0 if truth[c] else 0.0
            h1, loss1 = cell_terms(p1, truth[c])
            metrics[0] += h1 - seen[c, 1]
            metrics[1] += (p1 - t) * (p1 - t) - (p0 - t) * (p0 - t)
            if observed[c]:
                metrics[2] += loss1 - seen[c, 2]
            else:
                metrics[2] += loss1
                metrics[3] += 1.0
            seen[c, 1] = h1
            seen[c, 2] = loss1
        if free[c]:
            metrics[4] += (1.0 if p1 < free_threshold else 0.0) - (1.0 if p0 < free_threshold else 0.0)
        observed[c] = True


@njit(cache=True, nogil=True, error_model="numpy")
def advance_slot(
    i: int,
    mode: np.ndarray,
    distance_m: np.ndarray,
    turn_rad: np.ndarray,
    setup: tuple,
    state: tuple,
    grids: tuple,
    work: tuple,
    out: tuple,
) -> None:
    """Slot ``i``'s step: motion (mode :data:`STEP`), truth cast, sampled readings, belief update,
    metrics, reward and episode end. ``setup`` is what every slot shares: ``(StepParams, geometry,
    method code, method params, ray angles, simulation SensorParams, mapping SensorParams)``."""
    p, geometry, code, mparams, angles, sim_sensor, map_sensor = setup
    (
        truth,
        region,
        free,
        free_cells,
        observed,
        seen,
        obs_map,
        pose,
        steps,
        collisions,
        path_length,
        entropy_bits,
        prior_region_h,
        metrics,
        rng,
        readings,
    ) = state
    prob, p_min, p_max, outside, ratio, expo, delta, weight, mark, touched, before = grids
    first_hit, ranges, u_pick, u = work
    reward, terminated, truncated, collided, removed, counts = out
    hit = False
    if mode[i] == STEP:
        x, y, th, hit = move_kernel(
            truth[i],
            geometry,
            pose[i, 0],
            pose[i, 1],
            pose[i, 2],
            distance_m[i],
            turn_rad[i],
            p.robot_radius_m,
            p.max_chord_rad,
        )
        if hit:
            collisions[i] += 1
        else:
            pose[i, 0], pose[i, 1], pose[i, 2] = x, y, th
            path_length[i] += abs(distance_m[i])
        steps[i] += 1
    collided[i] = hit
    cast_scan(truth[i], geometry, pose[i, 0], pose[i, 1], pose[i, 2], angles, p.sim_z_max_m, first_hit[i])
    s = sim_sensor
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
        readings[i],
    )
    _normalize_readings(readings[i], p.map_z_max_m, p.map_no_return, ranges[i])
    nt, dh = scan_slot(
        code,
        mparams,
        prob[i],
        geometry,
        pose[i, 0],
        pose[i, 1],
        pose[i, 2],
        angles,
        ranges[i],
        map_sensor,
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
    counts[i] = nt
    entropy_bits[i] += dh
    removed[i] = -dh
    m = metrics[i]
    _update_metrics(
        nt, touched[i], prob[i], seen[i], obs_map[i], truth[i], region[i], free[i], observed[i], m, p.free_threshold
    )
    if mode[i] == STEP:
        reward[i] = p.reward_scale * removed[i] - (p.collision_penalty if hit else 0.0)
        coverage = m[4] / max(free_cells[i], 1)
        done = coverage >= p.coverage_goal or m[0] <= p.entropy_goal_fraction * prior_region_h[i]
        terminated[i] = done
        truncated[i] = steps[i] >= p.max_steps and not done
    else:
        reward[i] = 0.0
        terminated[i] = truncated[i] = False


@njit(cache=True, nogil=True, error_model="numpy")
def step_slots(
    mode, distance_m, turn_rad, p, geometry, code, mparams, angles, sim_sensor, map_sensor, state, grids, work, out
):
    """Every slot's step, one after another (no thread pool: the single env).

    ``p``, ``sim_sensor`` and ``map_sensor`` come as plain tuples (:class:`SimSpec`) and are
    named here: numba types a plain tuple argument four times faster than a NamedTuple.
    """
    setup = (StepParams(*p), geometry, code, mparams, angles, SensorParams(*sim_sensor), SensorParams(*map_sensor))
    for i in range(mode.size):
        if mode[i] != SKIP:
            advance_slot(i, mode, distance_m, turn_rad, setup, state, grids, work, out)


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def step_slots_parallel(
    mode, distance_m, turn_rad, p, geometry, code, mparams, angles, sim_sensor, map_sensor, state, grids, work, out
):
    """Every slot's step, the slots spread over numba's threads (the vector env); as :func:`step_slots`.

    The setup tuple is made inside the loop: numba cannot hand a tuple holding NamedTuples to the
    threads of a parallel loop (it is a few register moves per slot, no allocation).
    """
    for i in prange(mode.size):
        if mode[i] != SKIP:
            setup = (
                StepParams(*p),
                geometry,
                code,
                mparams,
                angles,
                SensorParams(*sim_sensor),
                SensorParams(*map_sensor),
            )
            advance_slot(i, mode, distance_m, turn_rad, setup, state, grids, work, out)


class Workspace:
    """The per-call scratch and outputs of :func:`run_step` for N slots of ``n_rays`` rays, and the
    kernel's argument tuples (made once per state, as its arrays are fixed objects)."""

    def __init__(self, n: int, n_rays: int) -> None:
        self._args: tuple | None = None
        self._args_of: tuple = ()
        self.first_hit = np.empty((n, n_rays))
        self.ranges = np.empty((n, n_rays))
        self.u_pick = np.empty((n, n_rays))
        self.u = np.empty((n, n_rays))
        self.reward = np.zeros(n)
        self.terminated = np.zeros(n, dtype=np.bool_)
        self.truncated = np.zeros(n, dtype=np.bool_)
        self.collided = np.zeros(n, dtype=np.bool_)
        self.removed = np.zeros(n)
        self.counts = np.zeros(n, dtype=np.int64)
        self.info = np.zeros((n, len(INFO_COLUMNS)))

    def kernel_args(self, state: EpisodeState, method: str) -> tuple:
        """``(state arrays, grid arrays, scratch, outputs)`` as the step kernels take them."""
        of = self._args_of
        if self._args is None or of[0] is not state or of[1] is not state.grids or of[2] != method:
            g = state.grids
            arrays = (
                state.truth,
                state.region,
                state.free,
                state.free_cells,
                state.observed,
                state.seen,
                state.obs_map,
                state.pose,
                state.steps,
                state.collisions,
                state.path_length_m,
                state.entropy_bits,
                state.prior_region_entropy_bits,
                state.metrics,
                state.rng,
                state.readings_m,
            )
            grids = (g.prob.reshape(g.n, -1), g.p_min, g.p_max, g.outside_prior, *g.scratch(method))
            scratch = (self.first_hit, self.ranges, self.u_pick, self.u)
            out = (self.reward, self.terminated, self.truncated, self.collided, self.removed, self.counts)
            self._args, self._args_of = (arrays, grids, scratch, out), (state, state.grids, method)
        return self._args

    def forget(self) -> None:
        """Drop the cached argument tuples (after a failed call, or when the state is replaced)."""
        self._args, self._args_of = None, ()

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_args"], state["_args_of"] = None, ()  # tuples of another object's arrays
        return state


def run_step(
    state: EpisodeState,
    spec: SimSpec,
    work: Workspace,
    mode: np.ndarray,
    distance_m: np.ndarray,
    turn_rad: np.ndarray,
    parallel: bool,
    method: str,
) -> None:
    """Advance the slots of ``state`` by one call of the step kernel; the per-slot results
    (reward, terminated, truncated, collided, removed bits) are left in ``work``.

    :param mode: int64 ``(N,)`` of :data:`SKIP`, :data:`STEP`, :data:`SCAN_ONLY`.
    :param distance_m: ``(N,)`` arc lengths of the moves; ``turn_rad`` their heading changes.
    :param parallel: spread the slots over numba's threads.
    :param method: the update method's name (for its scratch arrays).
    """
    args = work.kernel_args(state, method)
    kernel = step_slots_parallel if parallel else step_slots
    try:
        kernel(
            mode,
            distance_m,
            turn_rad,
            spec.params,
            state.grids.geometry(),
            spec.method_code,
            spec.method_params,
            spec.angles_rad,
            spec.sim_sensor,
            spec.map_sensor,
            *args,
        )
    except BaseException:
        state.grids.drop_scratch()
        work.forget()
        raise


@njit(cache=True, nogil=True, error_model="numpy")
def info_table(
    metrics: np.ndarray,
    free_cells: np.ndarray,
    region_cells: np.ndarray,
    entropy_bits: np.ndarray,
    removed: np.ndarray,
    collided: np.ndarray,
    collisions: np.ndarray,
    path_length_m: np.ndarray,
    steps: np.ndarray,
    out: np.ndarray,
) -> None:
    """``out[i]``: slot ``i``'s :data:`INFO_COLUMNS` from the running sums (log-loss NaN before
    any region cell is observed)."""
    for i in range(out.shape[0]):
        m = metrics[i]
        out[i, 0] = entropy_bits[i]
        out[i, 1] = removed[i]
        out[i, 2] = m[0]
        out[i, 3] = m[4] / max(free_cells[i], 1)
        out[i, 4] = m[1] / max(region_cells[i], 1)
        out[i, 5] = m[2] / m[3] if m[3] > 0.0 else math.nan
        out[i, 6] = 1.0 if collided[i] else 0.0
        out[i, 7] = collisions[i]
        out[i, 8] = path_length_m[i]
        out[i, 9] = steps[i]
