"""Path planning on the belief map: cell classes, the cells a robot's centre may use, and Dijkstra.

Cell classes, from the belief ``p`` (thresholds in :class:`PlanOptions`):

- believed free: ``p < free_threshold`` (the env's own explored-free threshold by default);
- believed occupied: ``p > occupied_threshold``;
- unknown: everything between.

A cell is *passable* when it is believed free (or the robot has stood on it) and a disk of the robot's
radius plus ``clearance_m`` centred on it overlaps no believed-occupied cell (the env's exact
disk check, :func:`envs.robot.fits_mask`, on the believed-occupied mask). Unknown cells under the disk
are allowed: the sensor has a blind zone around the robot, so a strict rule would forbid the cells
the robot itself stands on. Paths are 8-connected; a diagonal step needs both cells beside it
passable, so a path never cuts a corner.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from envs.maps import GridMap
from envs.robot import fits_mask, segment_box_dist2
from ism._checks import check_finite_scalar, check_fraction, check_positive_int

__all__ = ["PlanOptions", "dijkstra", "dijkstra_reference", "extract_path", "mark_swept", "passable_cells"]

_SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class PlanOptions:
    """Settings shared by the planning agents.

    :param free_threshold: believed free below this; None takes the env's ``free_threshold``.
    :param occupied_threshold: believed occupied above this.
    :param clearance_m: added to the robot's radius when checking where its centre may go.
    :param goal_tolerance_m: a goal closer than this to the robot's centre is reached.
    :param lookahead_m: the path follower steers at the path point this far ahead.
    :param stall_steps: a goal whose remaining path has not shrunk for this many steps is blacklisted.
    :param blacklist_radius_m: targets within this distance of a blacklisted goal are skipped.
    :param min_frontier_cells: smaller frontier regions are ignored (sensor noise makes specks).
    :param target_reach_m: a frontier region can be seen from passable cells this close to it.
    :param livelock_steps: steps with no progress in entropy, pose or goal distance that make a stall
        (:mod:`envs.navigation.livelock`): the goal is blacklisted, the bumps forgotten, and the agent replans.
        Thirty steps are over two full turns in place at the envs' 30 deg.
    :param max_stalls: stalls in a row, with no entropy or pose progress between them, after which
        the agent gives up (``done``) until progress resumes.
    :param progress_bits: a drop of the belief's entropy that counts as progress. Repeated scans from
        one place move the entropy of the generated maps by up to about 6 bits over 100 steps (sensor
        noise on cells at the edge of being seen); ten bits is above that and below what one new view
        of unexplored space gives (tens to hundreds of bits).
    :param progress_m: a drop of the path length to the goal that counts as progress.
    """

    free_threshold: float | None = None
    occupied_threshold: float = 0.5
    clearance_m: float = 0.03
    goal_tolerance_m: float = 0.15
    lookahead_m: float = 0.4
    stall_steps: int = 12
    blacklist_radius_m: float = 0.3
    min_frontier_cells: int = 3
    target_reach_m: float = 0.3
    livelock_steps: int = 30
    max_stalls: int = 3
    progress_bits: float = 10.0
    progress_m: float = 0.1

    def __post_init__(self) -> None:
        if self.free_threshold is not None:
            check_fraction(self.free_threshold, "free_threshold", open_low=True, open_high=True)
        check_fraction(self.occupied_threshold, "occupied_threshold", open_low=True, open_high=True)
        if self.free_threshold is not None and not self.free_threshold < self.occupied_threshold:
            raise ValueError(
                "free_threshold must be below occupied_threshold, "
                f"got {self.free_threshold} >= {self.occupied_threshold}"
            )
        check_finite_scalar(self.clearance_m, "clearance_m", nonnegative=True)
        for name in (
            "goal_tolerance_m",
            "lookahead_m",
            "blacklist_radius_m",
            "target_reach_m",
            "progress_bits",
            "progress_m",
        ):
            check_finite_scalar(getattr(self, name), name, positive=True)
        for name in ("stall_steps", "min_frontier_cells", "livelock_steps", "max_stalls"):
            check_positive_int(getattr(self, name), name)


def passable_cells(
    occupied: np.ndarray, free: np.ndarray, resolution_m: float, origin_m: tuple[float, float], radius_m: float
) -> np.ndarray:
    """Bool ``(rows, cols)``: cells where the robot's centre may go (module docstring).

    :param occupied: believed-occupied mask.
    :param free: believed-free mask (include the cells the robot has stood on).
    :param radius_m: robot radius plus clearance.
    """
    if occupied.all():
        return np.zeros_like(free)
    return fits_mask(GridMap(occupied, resolution_m, origin_m, name="belief"), radius_m) & free


@njit(cache=True)
def _mark_swept(mask: np.ndarray, geometry: tuple, ax: float, ay: float, bx: float, by: float, radius: float) -> None:
    rows, cols, ox, oy, res = geometry
    r2 = radius * radius
    for row in range(
        max(math.floor((min(ay, by) - radius - oy) / res), 0),
        min(math.floor((max(ay, by) + radius - oy) / res) + 1, rows),
    ):
        for col in range(
            max(math.floor((min(ax, bx) - radius - ox) / res), 0),
            min(math.floor((max(ax, bx) + radius - ox) / res) + 1, cols),
        ):
            x0, y0 = ox + col * res, oy + row * res
            if segment_box_dist2(ax, ay, bx, by, x0, y0, x0 + res, y0 + res) < r2:
                mask[row, col] = True


def mark_swept(
    mask: np.ndarray,
    resolution_m: float,
    origin_m: tuple[float, float],
    a_xy: tuple[float, float],
    b_xy: tuple[float, float],
    radius_m: float,
) -> np.ndarray:
    """Set, in place, every cell of ``mask`` that a disk of ``radius_m`` swept from ``a_xy`` to ``b_xy`` overlaps.

    The test is the env's own (:func:`envs.robot.capsule_hits`): a cell is overlapped when the segment
    comes closer than the radius to its square. With ``a_xy == b_xy`` it is the disk's footprint.
    """
    if radius_m > 0.0:
        geometry = (mask.shape[0], mask.shape[1], float(origin_m[0]), float(origin_m[1]), float(resolution_m))
        _mark_swept(mask, geometry, float(a_xy[0]), float(a_xy[1]), float(b_xy[0]), float(b_xy[1]), float(radius_m))
    return mask


@njit(cache=True)
def _heap_push(keys: np.ndarray, vals: np.ndarray, size: int, key: float, val: int) -> int:
    i = size
    keys[i], vals[i] = key, val
    while i > 0:
        parent = (i - 1) >> 1
        if keys[parent] <= keys[i]:
            break
        keys[parent], keys[i] = keys[i], keys[parent]
        vals[parent], vals[i] = vals[i], vals[parent]
        i = parent
    return size + 1


@njit(cache=True)
def _heap_pop(keys: np.ndarray, vals: np.ndarray, size: int) -> tuple:
    key, val = keys[0], vals[0]
    size -= 1
    keys[0], vals[0] = keys[size], vals[size]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        child = left
        if left + 1 < size and keys[left + 1] < keys[left]:
            child = left + 1
        if keys[i] <= keys[child]:
            break
        keys[child], keys[i] = keys[i], keys[child]
        vals[child], vals[i] = vals[i], vals[child]
        i = child
    return key, val, size


@njit(cache=True)
def _dijkstra(passable: np.ndarray, rows: int, cols: int, start: int, dist: np.ndarray, parent: np.ndarray) -> None:
    n = rows * cols
    for c in range(n):
        dist[c] = math.inf
        parent[c] = -1
    # Lazy deletion: a cell can be pushed once per improvement, at most 8 times.
    keys = np.empty(8 * n + 1, dtype=np.float64)
    vals = np.empty(8 * n + 1, dtype=np.int64)
    dist[start] = 0.0
    size = _heap_push(keys, vals, 0, 0.0, start)
    while size > 0:
        d, c, size = _heap_pop(keys, vals, size)
        if d > dist[c]:
            continue
        r, k = divmod(c, cols)
        for dr in (-1, 0, 1):
            for dk in (-1, 0, 1):
                if dr == 0 and dk == 0:
                    continue
                a, b = r + dr, k + dk
                if a < 0 or a >= rows or b < 0 or b >= cols or not passable[a * cols + b]:
                    continue
                step = 1.0
                if dr != 0 and dk != 0:
                    if c != start and not (passable[r * cols + b] and passable[a * cols + k]):
                        continue  # no corner cutting (except out of the start, where the robot really is)
                    step = _SQRT2
                nd = d + step
                m = a * cols + b
                if nd < dist[m]:
                    dist[m] = nd
                    parent[m] = c
                    size = _heap_push(keys, vals, size, nd, m)


def _check_grid_args(passable: np.ndarray, start: tuple[int, int]) -> tuple[np.ndarray, int]:
    mask = np.asarray(passable)
    if mask.dtype != np.bool_ or mask.ndim != 2:
        raise TypeError(f"passable must be a 2-D boolean array, got {mask.dtype} with shape {mask.shape}")
    rows, cols = mask.shape
    r, k = (int(v) for v in start)
    if not (0 <= r < rows and 0 <= k < cols):
        raise ValueError(f"start must be a cell (row, col) inside the {rows} x {cols} grid, got {start}")
    return np.ascontiguousarray(mask), r * cols + k


def dijkstra(passable: np.ndarray, start: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Shortest 8-connected path lengths (in cells) from ``start`` over passable cells, and parents.

    The start cell is a source even when it is not passable itself (the robot may stand on a cell
    the belief does not call free yet, e.g. tight in a corner), and a diagonal step out of it needs
    no free cells beside it: the robot is already there, so the step cuts no corner of the belief.

    :return: ``(dist, parent)`` of shape ``(rows, cols)``: ``inf`` / ``-1`` where unreachable;
        ``parent`` holds flat indices.
    """
    mask, s = _check_grid_args(passable, start)
    rows, cols = mask.shape
    dist = np.empty(rows * cols, dtype=np.float64)
    parent = np.empty(rows * cols, dtype=np.int64)
    _dijkstra(mask.ravel(), rows, cols, s, dist, parent)
    return dist.reshape(rows, cols), parent.reshape(rows, cols)


def dijkstra_reference(passable: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """The same distances with Python's heapq (the test oracle of :func:`dijkstra`)."""
    mask, s = _check_grid_args(passable, start)
    rows, cols = mask.shape
    dist = np.full(rows * cols, np.inf)
    dist[s] = 0.0
    heap = [(0.0, s)]
    while heap:
        d, c = heapq.heappop(heap)
        if d > dist[c]:
            continue
        r, k = divmod(c, cols)
        for dr in (-1, 0, 1):
            for dk in (-1, 0, 1):
                a, b = r + dr, k + dk
                if (dr, dk) == (0, 0) or not (0 <= a < rows and 0 <= b < cols) or not mask[a, b]:
                    continue
                if dr and dk and c != s and not (mask[r, b] and mask[a, k]):
                    continue
                nd = d + (_SQRT2 if dr and dk else 1.0)
                if nd < dist[a * cols + b]:
                    dist[a * cols + b] = nd
                    heapq.heappush(heap, (nd, a * cols + b))
    return dist.reshape(rows, cols)


def extract_path(parent: np.ndarray, dist: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """Cells ``(row, col)`` from the Dijkstra source to ``goal``, shape ``(k, 2)``.

    :param dist: the distances from :func:`dijkstra`; an unreachable goal is a ValueError.
    """
    rows, cols = parent.shape
    if not np.isfinite(dist[goal]):
        raise ValueError(f"goal {goal} is not reachable from the Dijkstra source")
    flat = parent.ravel()
    c = int(goal[0]) * cols + int(goal[1])
    cells = [c]
    while flat[c] >= 0:
        c = int(flat[c])
        cells.append(c)
        if len(cells) > flat.size:
            raise RuntimeError("parent array has a cycle")
    cells.reverse()
    return np.array([divmod(c, cols) for c in cells], dtype=np.int64).reshape(-1, 2)
