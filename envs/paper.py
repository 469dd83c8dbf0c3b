"""The paper's 2-D experiments on :func:`envs.paper_map`: the figure-eight drive and the single scan.

Every model sees the same readings: each scan is simulated once from the ground truth and fed
to every model's map, so the curves differ only by the inverse sensor model.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from envs.generators import paper_map
from envs.metrics import map_metrics
from ism import METHODS, BeamModel, OccupancyGrid, cast_ranges, kinect, update_scan_cells
from ism._checks import check_positive_int

__all__ = ["FigureEightRun", "figure_eight", "run_figure_eight", "single_scan"]

#: The models compared, in the order of the paper's figures and tables.
MODELS = ("exact", "sequential", "approx", "logodds")


def kinect_640() -> BeamModel:
    """A Kinect with its 640 depth columns as rays (57 deg, 0.5-4.5 m, sigma 1 mm + 1.4e-3 d^2)."""
    return kinect(n_rays=640)


def figure_eight(scans_per_lap: int, room_m: float = 5.0) -> np.ndarray:
    """Poses ``(n, 3)`` of a figure-eight (a lemniscate of Gerono) driven once forward, then in reverse.

    The curve ``x = c + 0.4 L sin t``, ``y = c + 0.48 L sin t cos t`` (``L`` the room's side, ``c``
    its centre) loops around the two triangles of :func:`envs.paper_map`. Forward, the robot
    faces its direction of travel; the second lap runs the same curve backwards, again facing the
    way it drives, so the camera sees the other side of every wall. One pose per scan,
    ``scans_per_lap`` per lap.
    """
    n = check_positive_int(scans_per_lap, "scans_per_lap")
    t = 2.0 * math.pi * np.arange(n) / n
    c, a, b = 0.5 * room_m, 0.4 * room_m, 0.48 * room_m
    x, y = c + a * np.sin(t), c + b * np.sin(t) * np.cos(t)
    heading = np.arctan2(b * np.cos(2.0 * t), a * np.cos(t))
    forward = np.stack([x, y, heading], axis=1)
    back = forward[::-1].copy()
    back[:, 2] = np.arctan2(np.sin(back[:, 2] + math.pi), np.cos(back[:, 2] + math.pi))
    return np.concatenate([forward, back])


@dataclass
class FigureEightRun:
    """Per-model curves of a figure-eight run, one entry per scan (after the scan).

    :param times_s: time of each scan (one scan per second).
    :param entropy_bits: map entropy after each scan, per model.
    :param brier: mean squared error against the truth over the whole map, per model.
    :param log_loss_bits: mean ``-log2`` probability of the truth over the cells observed so far.
    :param grids: the final maps.
    :param seconds: time spent in the updates, per model.
    """

    times_s: np.ndarray
    poses: np.ndarray
    prior_entropy_bits: float
    entropy_bits: dict[str, np.ndarray] = field(default_factory=dict)
    brier: dict[str, np.ndarray] = field(default_factory=dict)
    log_loss_bits: dict[str, np.ndarray] = field(default_factory=dict)
    grids: dict[str, OccupancyGrid] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)


def run_figure_eight(
    scans_per_lap: int = 60,
    models: tuple[str, ...] = MODELS,
    prior: float = 0.1,
    sensor: BeamModel | None = None,
    seed: int = 0,
    progress=None,
) -> FigureEightRun:
    """Drive the figure-eight on the paper map, one scan per second, and map with every model.

    :param progress: called with 1 after each scan (e.g. a progress bar's ``update``).
    """
    bad = [m for m in models if m not in METHODS]
    if bad:
        raise ValueError(f"models must be among {sorted(METHODS)}, got {bad}")
    truth = paper_map()
    sensor = kinect_640() if sensor is None else sensor
    rng = np.random.default_rng(seed)
    poses = figure_eight(scans_per_lap)
    grids = {m: truth.blank_grid(prior) for m in models}
    observed = {m: np.zeros(truth.shape, dtype=bool) for m in models}
    every = np.arange(truth.occupied.size, dtype=np.int64)
    free = np.flatnonzero(~truth.occupied).astype(np.int64)
    run = FigureEightRun(np.arange(1, len(poses) + 1, dtype=float), poses, next(iter(grids.values())).entropy())
    curves: dict[str, tuple[list[float], list[float], list[float]]] = {m: ([], [], []) for m in models}
    seconds = dict.fromkeys(models, 0.0)
    angles = sensor.angles()
    frame = grids[models[0]]
    for pose in poses:
        readings = sensor.sample(cast_ranges(truth.occupied, frame, pose, angles, sensor.z_max_m), rng)
        for m in models:
            t0 = time.perf_counter()
            update = update_scan_cells(grids[m], pose, angles, readings, sensor, m)
            seconds[m] += time.perf_counter() - t0
            observed[m].ravel()[update.flat_cells] = True
            met = map_metrics(grids[m].prob, truth.occupied, observed[m], every, free, 0.05)
            curves[m][0].append(met.region_entropy_bits)
            curves[m][1].append(met.brier)
            curves[m][2].append(met.log_loss_bits)
        if progress is not None:
            progress(1)
    for m in models:
        run.entropy_bits[m], run.brier[m], run.log_loss_bits[m] = (np.array(c) for c in curves[m])
    run.grids, run.seconds = grids, seconds
    return run


def single_scan(
    models: tuple[str, ...] = MODELS, prior: float = 0.1, sensor: BeamModel | None = None, seed: int = 0
) -> dict[str, float]:
    """The paper's single-scan experiment: one Kinect scan of a 200 x 200 map; entropy change per model.

    The map is :func:`envs.paper_map` with 200 cells of 2.5 cm; the scan is taken from its start
    pose (the room's centre, facing 45 deg) and fed to every model on a map at ``prior``.
    """
    truth = paper_map(resolution_m=0.025, cells=200)
    sensor = kinect_640() if sensor is None else sensor
    rng = np.random.default_rng(seed)
    pose = cast(tuple[float, float, float], truth.start_pose)  # paper_map places the robot, heading too
    angles = sensor.angles()
    frame = truth.blank_grid(prior)
    readings = sensor.sample(cast_ranges(truth.occupied, frame, pose, angles, sensor.z_max_m), rng)
    return {
        m: update_scan_cells(truth.blank_grid(prior), pose, angles, readings, sensor, m).entropy_change_bits
        for m in models
    }
