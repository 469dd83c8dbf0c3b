"""One env step as numba kernels over the slots of an :class:`envs.core.state.EpisodeState`.

A step of a slot: drive the disk robot (:func:`envs.robot.move_kernel`), cast the true first
hits (:func:`ism.raycast.cast_scan`), draw the readings from the slot's own random stream
(:func:`ism.sampling.sample_into`: two uniforms per ray, inverted exactly), update the belief
(:func:`ism.batch.scan_slot`), and update the region metrics from the cells the scan touched.
:func:`step_slots` runs the slots one after another (a simulator of one slot: the single env),
:func:`step_slots_parallel` over numba's threads (the vector env); both call the same
:func:`advance_slot`, so a slot of the batch and a single env take the same steps.

The kernels take the state, the beliefs, the scratch and the outputs as four plain tuples filled
by name (:class:`SlotArrays`, :class:`BeliefArrays`, :class:`ScratchArrays`,
:class:`StepOutputs`, by :meth:`Workspace.kernel_args`) and name them again inside, and the step's
scalars likewise (:class:`StepParams`, :func:`make_spec`), so no field order is kept by hand.
:func:`run_kernel` makes the call; :func:`envs.core.run_step` is the simulator's step around it.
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
from ism.scratch import SCRATCH_ORDER
from ism.sensor import BeamModel, SensorParams, _normalize_readings

__all__ = [
    "INFO_COLUMNS",
    "SCAN_ONLY",
    "SKIP",
    "STEP",
    "BeliefArrays",
    "ScratchArrays",
    "SimSpec",
    "SlotArrays",
    "StepOutputs",
    "StepParams",
    "Workspace",
    "info_table",
    "make_spec",
    "run_kernel",
]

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
    canvas_cols: int


class SlotArrays(NamedTuple):
    """The arrays of an :class:`envs.core.state.EpisodeState` that a step reads or writes, under
    the state's own field names (:meth:`Workspace.kernel_args` fills them by name)."""

    truth: np.ndarray
    region: np.ndarray
    free: np.ndarray
    free_cells: np.ndarray
    observed: np.ndarray
    seen: np.ndarray
    obs_map: np.ndarray
    pose: np.ndarray
    steps: np.ndarray
    collisions: np.ndarray
    path_length_m: np.ndarray
    entropy_bits: np.ndarray
    prior_region_entropy_bits: np.ndarray
    metrics: np.ndarray
    rng: np.ndarray
    readings_m: np.ndarray
    shape_rc: np.ndarray
    frame_m: np.ndarray
    window: np.ndarray
    mparams: np.ndarray


class BeliefArrays(NamedTuple):
    """The beliefs of an :class:`ism.GridBatch` as :func:`ism.batch.scan_slot` takes them: the
    probabilities, flat ``(N, cells)``; the clamps and the prior beyond the grid, ``(N,)``; the
    update method's scratch, ``(N, cells)`` (``(N, 0)`` where the method needs none), named as
    :data:`ism.scratch.SCRATCH_ORDER` names what :meth:`ism.GridBatch.scratch` returns."""

    prob: np.ndarray
    p_min: np.ndarray
    p_max: np.ndarray
    outside_prior: np.ndarray
    ratio: np.ndarray
    expo: np.ndarray
    delta: np.ndarray
    weight: np.ndarray
    mark: np.ndarray
    touched: np.ndarray
    before: np.ndarray


class ScratchArrays(NamedTuple):
    """A step's own scratch, ``(N, rays)``: the true first hits, the readings as the mapping
    sensor takes them, and the two uniforms per ray the sampler draws."""

    first_hit: np.ndarray
    ranges: np.ndarray
    u_pick: np.ndarray
    u: np.ndarray


class StepOutputs(NamedTuple):
    """What a step leaves per slot, ``(N,)``: reward, terminated, truncated, collided, the bits
    of entropy removed, and the number of cells the scan touched."""

    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    collided: np.ndarray
    removed: np.ndarray
    counts: np.ndarray


class SimSpec(NamedTuple):
    """What stays fixed over a run: the step's scalars (:class:`StepParams`), the update method's
    code (its parameters depend on each map's resolution: ``EpisodeState.mparams``), the two
    sensors (:class:`ism.sensor.SensorParams`); the tuples plain, in their fields' order, which
    is how the step kernels take them."""

    params: tuple
    method_code: int
    angles_rad: np.ndarray
    sim_sensor: tuple
    map_sensor: tuple


def make_spec(config, method_code: int, canvas_cols: int) -> SimSpec:
    """The :class:`SimSpec` of an :class:`envs.EnvConfig`, for beliefs observed in a canvas of
    ``canvas_cols`` columns."""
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
        canvas_cols=int(canvas_cols),
    )
    return SimSpec(tuple(params), method_code, sim.angles(), tuple(sim.kernel_params()), tuple(sensor.kernel_params()))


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
    cols: int,
    canvas_cols: int,
    window: int,
) -> None:
    """The running region sums (:data:`envs.core.state.METRIC_FIELDS`) moved by the touched cells only:
    each cell's old contribution (``seen[c]``: probability, entropy, log-loss) out, its new one in.

    An observed cell that the scan left as it was (about half of them in an Explore-v0 episode,
    mostly cells held at a clamp) is skipped: its terms are the ones ``seen`` holds, so every sum
    would move by an exact 0.0, and skipping saves its two logs.

    A cell ``c`` of a map of ``cols`` columns is observed at ``window + row * canvas_cols + col``
    of the canvas (:class:`envs.core.state.EpisodeState`)."""
    same = cols == canvas_cols
    for j in range(nt):
        c = touched[j]
        p1 = prob[c]
        p0 = seen[c, 0]
        if p1 == p0 and observed[c]:
            continue
        seen[c, 0] = p1
        if same:
            obs_map[window + c] = np.float32(p1)
        else:
            r = c // cols
            obs_map[window + r * canvas_cols + (c - r * cols)] = np.float32(p1)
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
    params: tuple,
    code: int,
    angles: np.ndarray,
    sim_sensor: tuple,
    map_sensor: tuple,
    state: tuple,
    beliefs: tuple,
    scratch: tuple,
    out: tuple,
) -> None:
    """Slot ``i``'s step: motion (mode :data:`STEP`), truth cast, sampled readings, belief update,
    metrics, reward and episode end.

    The arguments are :func:`step_slots`'; the plain tuples are named here by the classes that
    :meth:`Workspace.kernel_args` and :func:`make_spec` filled them with, so every array is read
    by its name and no order has to match by hand.
    """
    p = StepParams(*params)
    s = SlotArrays(*state)
    g = BeliefArrays(*beliefs)
    w = ScratchArrays(*scratch)
    o = StepOutputs(*out)
    pose = s.pose
    # The slot's own map: its first rows * cols cells of every per-cell array.
    geometry = (s.shape_rc[i, 0], s.shape_rc[i, 1], s.frame_m[i, 0], s.frame_m[i, 1], s.frame_m[i, 2])
    hit = False
    if mode[i] == STEP:
        x, y, th, hit = move_kernel(
            s.truth[i],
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
            s.collisions[i] += 1
        else:
            pose[i, 0], pose[i, 1], pose[i, 2] = x, y, th
            s.path_length_m[i] += abs(distance_m[i])
        s.steps[i] += 1
    o.collided[i] = hit
    cast_scan(s.truth[i], geometry, pose[i, 0], pose[i, 1], pose[i, 2], angles, p.sim_z_max_m, w.first_hit[i])
    q = SensorParams(*sim_sensor)
    sample_into(
        w.first_hit[i],
        q.z_min_m,
        q.z_max_m,
        q.w_hit,
        q.sigma_a_m,
        q.sigma_b_per_m,
        q.sigma_linear,
        q.w_max,
        q.q_max,
        q.w_short,
        q.lambda_short_per_m,
        s.rng[i],
        w.u_pick[i],
        w.u[i],
        s.readings_m[i],
    )
    _normalize_readings(s.readings_m[i], p.map_z_max_m, p.map_no_return, w.ranges[i])
    nt, dh = scan_slot(
        code,
        s.mparams[i],
        g.prob[i],
        geometry,
        pose[i, 0],
        pose[i, 1],
        pose[i, 2],
        angles,
        w.ranges[i],
        SensorParams(*map_sensor),
        g.p_min[i],
        g.p_max[i],
        g.outside_prior[i],
        g.ratio[i],
        g.expo[i],
        g.delta[i],
        g.weight[i],
        g.mark[i],
        g.touched[i],
        g.before[i],
    )
    o.counts[i] = nt
    s.entropy_bits[i] += dh
    o.removed[i] = -dh
    m = s.metrics[i]
    _update_metrics(
        nt,
        g.touched[i],
        g.prob[i],
        s.seen[i],
        s.obs_map[i],
        s.truth[i],
        s.region[i],
        s.free[i],
        s.observed[i],
        m,
        p.free_threshold,
        geometry[1],
        p.canvas_cols,
        s.window[i],
    )
    if mode[i] == STEP:
        o.reward[i] = p.reward_scale * o.removed[i] - (p.collision_penalty if hit else 0.0)
        coverage = m[4] / max(s.free_cells[i], 1)
        done = coverage >= p.coverage_goal or m[0] <= p.entropy_goal_fraction * s.prior_region_entropy_bits[i]
        o.terminated[i] = done
        o.truncated[i] = s.steps[i] >= p.max_steps and not done
    else:
        o.reward[i] = 0.0
        o.terminated[i] = o.truncated[i] = False


@njit(cache=True, nogil=True, error_model="numpy")
def step_slots(mode, distance_m, turn_rad, params, code, angles, sim_sensor, map_sensor, state, beliefs, scratch, out):
    """Every slot's step, one after another (no thread pool: the single env).

    :param mode: int64 ``(N,)`` of :data:`SKIP`, :data:`STEP`, :data:`SCAN_ONLY`.
    :param distance_m: ``(N,)`` arc lengths of the moves; ``turn_rad`` their heading changes.
    :param params: :class:`StepParams`, as the plain tuple of :attr:`SimSpec.params`.
    :param code: the update method's code (:func:`ism.batch.method_kernel_args`); each slot's
        map geometry and the method's parameters are in ``state``.
    :param angles: the rays' angles to the heading, radians.
    :param sim_sensor: :class:`ism.sensor.SensorParams` of the simulation sensor, a plain tuple;
        ``map_sensor`` likewise of the mapping sensor.
    :param state: :class:`SlotArrays`, ``beliefs`` :class:`BeliefArrays`, ``scratch``
        :class:`ScratchArrays`, ``out`` :class:`StepOutputs`, each a plain tuple
        (:meth:`Workspace.kernel_args`): numba types a plain tuple argument several times faster
        than a NamedTuple, so the names are put back inside (:func:`advance_slot`).
    """
    for i in range(mode.size):
        if mode[i] != SKIP:
            advance_slot(
                i,
                mode,
                distance_m,
                turn_rad,
                params,
                code,
                angles,
                sim_sensor,
                map_sensor,
                state,
                beliefs,
                scratch,
                out,
            )


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def step_slots_parallel(
    mode, distance_m, turn_rad, params, code, angles, sim_sensor, map_sensor, state, beliefs, scratch, out
):
    """Every slot's step, the slots spread over numba's threads (the vector env); as :func:`step_slots`."""
    for i in prange(mode.size):
        if mode[i] != SKIP:
            advance_slot(
                i,
                mode,
                distance_m,
                turn_rad,
                params,
                code,
                angles,
                sim_sensor,
                map_sensor,
                state,
                beliefs,
                scratch,
                out,
            )


class Workspace:
    """The per-call scratch (:class:`ScratchArrays`) and outputs (:class:`StepOutputs`) of
    :func:`run_kernel` for N slots of ``n_rays`` rays, under those classes' field names, and the
    kernel's argument tuples (made once per state, as its arrays are fixed objects)."""

    def __init__(self, n: int, n_rays: int) -> None:
        self._args: tuple[tuple, tuple, tuple, tuple] | None = None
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

    def kernel_args(self, state: EpisodeState, method: str) -> tuple[tuple, tuple, tuple, tuple]:
        """``(state, beliefs, scratch, outputs)`` as the step kernels take them: a
        :class:`SlotArrays`, :class:`BeliefArrays`, :class:`ScratchArrays` and
        :class:`StepOutputs`, each filled by name and handed over as a plain tuple."""
        of = self._args_of
        if self._args is None or of[0] is not state or of[1] is not state.grids or of[2] != method:
            g = state.grids
            arrays = SlotArrays(**{name: getattr(state, name) for name in SlotArrays._fields})
            scratch_of_method = dict(zip(SCRATCH_ORDER, g.scratch(method), strict=True))
            beliefs = BeliefArrays(
                prob=g.prob.reshape(g.n, -1),
                p_min=g.p_min,
                p_max=g.p_max,
                outside_prior=g.outside_prior,
                **scratch_of_method,
            )
            scratch = ScratchArrays(**{name: getattr(self, name) for name in ScratchArrays._fields})
            out = StepOutputs(**{name: getattr(self, name) for name in StepOutputs._fields})
            self._args = (tuple(arrays), tuple(beliefs), tuple(scratch), tuple(out))
            self._args_of = (state, state.grids, method)
        return self._args

    def forget(self) -> None:
        """Drop the cached argument tuples (after a failed call, or when the state is replaced)."""
        self._args, self._args_of = None, ()

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_args"], state["_args_of"] = None, ()  # tuples of another object's arrays
        return state


def run_kernel(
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
            spec.method_code,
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
