"""The 3-D envs' depth image as one numba call: the true cast, the sampled readings, the voxel
update and the region's metrics, for one slot (:func:`image_slot`) or for the slots of a batch
over numba's threads (:func:`image_slots`).

:class:`envs.explore3d.Explore3DEnv` calls :func:`image_slot` for its own step and
:class:`envs.vector3d.Explore3DVectorEnv` calls :func:`image_slots` for all of its slots, so a
slot of the batch takes, bit for bit, the steps of a single env: the same kernels in the same
order, the readings drawn from the slot's own PCG64 stream (:func:`ism.sampling.sample_into`, as
:meth:`ism.BeamModel.sample` draws them).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from ism.raycast3d import cast_scan3d
from ism.sampling import sample_into
from ism.scan3d import scan_slot3d
from ism.scratch import SCRATCH, SCRATCH_ORDER
from ism.sensor import SensorParams, _normalize_readings

__all__ = ["IMAGE_OUTPUTS", "image_scratch", "image_slot", "image_slots", "thread_rows", "track_scan"]

#: What :func:`image_slot` returns, in order.
IMAGE_OUTPUTS = ("entropy_change_bits", "region_dh", "region_dsq", "region_dll", "covered")


@njit(cache=True, nogil=True, inline="always")
def _scores(p: float, truth: bool) -> tuple:
    """A voxel's entropy, squared error and log-loss (bits) under belief ``p`` against ``truth``."""
    q = 1.0 - p
    lp, lq = math.log2(p), math.log2(q)  # the log-loss is one of the entropy's two logs
    return -(p * lp + q * lq), (p - truth) ** 2, -(lp if truth else lq)


@njit(cache=True, nogil=True)
def track_scan(
    prob: np.ndarray,
    truth: np.ndarray,
    region: np.ndarray,
    observed: np.ndarray,
    touched: np.ndarray,
    before: np.ndarray,
    nt: int,
    view: np.ndarray,
) -> tuple:
    """After a scan that touched ``touched[:nt]`` (each once; ``before[j]`` the probability of
    ``touched[j]`` before it): the voxels now observed into ``observed``; returns the changes of
    the region's entropy, squared error and log-loss (bits, against the truth; the log-loss's over
    its observed voxels) and how many region voxels were observed for the first time; each touched
    voxel's belief into the float32 observation ``view``. One pass over the touched voxels."""
    d_h = d_sq = d_ll = 0.0
    covered = 0
    p0_last = -1.0  # runs of one prior (unexplored voxels) share their scores
    h0 = sq0 = ll0 = 0.0
    t_last = False
    for j in range(nt):
        c = touched[j]
        view[c] = prob[c]
        observed_before = observed[c]
        observed[c] = True
        if not region[c]:  # outside the region no sum counts the voxel
            continue
        t = truth[c]
        p0 = before[j]
        if p0 != p0_last or t != t_last:
            h0, sq0, ll0 = _scores(p0, t)
            p0_last, t_last = p0, t
        h1, sq1, ll1 = _scores(prob[c], t)
        d_h += h1 - h0
        d_sq += sq1 - sq0
        if observed_before:
            d_ll += ll1 - ll0
        else:
            d_ll += ll1
            covered += 1
    return d_h, d_sq, d_ll, covered


@njit(cache=True, nogil=True, error_model="numpy")
def image_slot(
    occupied: np.ndarray,
    prob: np.ndarray,
    geometry: tuple,
    camera_xyz: np.ndarray,
    directions: np.ndarray,
    sensor_params: SensorParams,
    sample_params: tuple,
    no_return: float,
    state: np.ndarray,
    code: int,
    mparams: np.ndarray,
    clamps: np.ndarray,
    scratch: tuple,
    rays: tuple,
    region: np.ndarray,
    observed: np.ndarray,
    view: np.ndarray,
    out: np.ndarray,
) -> None:
    """One depth image of one slot, every array flat and every input trusted (the env made them).

    :param occupied: the truth, bool ``(voxels,)``.
    :param prob: the belief, float64 ``(voxels,)``, updated in place.
    :param geometry: the grid's ``geometry()``.
    :param camera_xyz: the camera's position.
    :param directions: the pixels' unit rays in the world, ``(rays, 3)``.
    :param sensor_params: the beam model's ``kernel_params()``; ``sample_params`` its
        :meth:`ism.BeamModel.sample_params`; ``no_return`` its code (NaN for none).
    :param state: the slot's PCG64 state (:func:`ism.sampling.pcg64_state`), advanced in place.
    :param code: the update method's code and ``mparams`` its parameters (:func:`ism.batch.method_kernel_args`).
    :param clamps: ``(p_min, p_max, outside_prior)``.
    :param scratch: scratch arrays of the grid's size in :data:`ism.scratch.SCRATCH_ORDER` (those of
        the method, and ``before`` for every method), each holding its fill value between images.
    :param rays: float64 ``(rays,)`` arrays ``(first hit, branch uniforms, value uniforms, readings)``.
    :param region: the region, bool ``(voxels,)``; ``observed`` the voxels some image touched.
    :param view: the observation's float32 belief ``(voxels,)``, kept equal to ``prob``.
    :param out: float64 ``(5,)``: :data:`IMAGE_OUTPUTS`.
    """
    first, u_pick, u, readings = rays
    x, y, z = camera_xyz[0], camera_xyz[1], camera_xyz[2]
    cast_scan3d(occupied, geometry, x, y, z, directions, sensor_params.z_max_m, first)
    sample_into(first, *sample_params, state, u_pick, u, readings)
    _normalize_readings(readings, sensor_params.z_max_m, no_return, readings)  # a sample is never negative
    ratio, expo, delta, weight, mark, touched, before = scratch
    nt, dh = scan_slot3d(
        code, mparams, prob, geometry, x, y, z, directions, readings, sensor_params, clamps[0], clamps[1], clamps[2],
        ratio, expo, delta, weight, mark, touched, before,
    )  # fmt: skip
    d_h, d_sq, d_ll, covered = track_scan(prob, occupied, region, observed, touched, before, nt, view)
    out[0], out[1], out[2], out[3], out[4] = dh, d_h, d_sq, d_ll, covered


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def image_slots(
    active: np.ndarray,
    occupied: np.ndarray,
    prob: np.ndarray,
    geometry: tuple,
    camera_xyz: np.ndarray,
    directions: np.ndarray,
    sensor_params: SensorParams,
    sample_params: tuple,
    no_return: float,
    states: np.ndarray,
    code: int,
    mparams: np.ndarray,
    clamps: np.ndarray,
    scratch: tuple,
    rays: tuple,
    region: np.ndarray,
    observed: np.ndarray,
    view: np.ndarray,
    out: np.ndarray,
) -> None:
    """:func:`image_slot` for every slot ``i`` with ``active[i]``, over numba's threads: each
    per-slot argument stacked on a first axis of slots, the scratch
    and the rays' arrays on a first axis of threads (:func:`thread_rows`): a thread's scratch is
    back at its fill values after each image, so the slots it takes share it, and the batch's
    memory stays at the beliefs, the truths and the regions."""
    ratio, expo, delta, weight, mark, touched, before = scratch
    first, u_pick, u, readings = rays
    for i in prange(active.shape[0]):
        if not active[i]:
            continue
        t = numba.get_thread_id()
        image_slot(
            occupied[i], prob[i], geometry, camera_xyz[i], directions[i], sensor_params, sample_params, no_return,
            states[i], code, mparams, clamps[i], (ratio[t], expo[t], delta[t], weight[t], mark[t], touched[t],
            before[t]), (first[t], u_pick[t], u[t], readings[t]), region[i], observed[i], view[i], out[i],
        )  # fmt: skip


def thread_rows() -> int:
    """Rows of per-thread scratch :func:`image_slots` needs: one per thread numba may run."""
    return int(numba.config.NUMBA_NUM_THREADS)


def image_scratch(method: str, voxels: int, rows: int | None = None) -> tuple[np.ndarray, ...]:
    """The scratch :func:`image_slot` takes for ``method`` on grids of ``voxels``, in
    :data:`ism.scratch.SCRATCH_ORDER`, at their fill values (empty where the method does not use
    one; ``before`` always): one set, or ``rows`` sets stacked (:func:`image_slots`)."""
    arrays: list[np.ndarray] = []
    for name in SCRATCH_ORDER:
        spec = SCRATCH[name]
        size = voxels if method in spec.users or name == "before" else 0
        arrays.append(np.full(size if rows is None else (rows, size), spec.fill, dtype=spec.dtype))
    return tuple(arrays)
