"""The paper's Kinect experiment in 3-D: one depth image of a desk, seen from below its top.

The paper's Kinect experiment maps one scan of a real room into a 2-D grid (its 200 x 200 map,
-3487 bits with the exact model against -557 with the approximate one). A depth camera sees far
more than a slice: here a room of voxels holds a desk, and a Kinect below the desk's top, tilted
up, takes one 64 x 48 depth image. A 2-D map at the camera's height holds the desk's legs and
never sees its top. Every model sees the same readings (:func:`desk_scan`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ism import DepthCamera, OccupancyGrid3D, cast_ranges3d, kinect_depth, update_scan3d_cells

__all__ = ["DESK_POSE", "DeskScan", "desk_room", "desk_scan"]

#: The room's voxels (5 cm) and shape ``(layers, rows, cols)``: 3 m x 3 m, 1.5 m high, walls included.
DESK_RESOLUTION_M = 0.05
DESK_SHAPE = (30, 60, 60)
#: The desk's top: layer 15 (75-80 cm up), over x 1.5-2.5 m and y 1.0-2.0 m.
DESK_TOP = (15, slice(20, 40), slice(30, 50))
#: The camera: 35 cm up, 0.9 m before the desk, tilted up 17 deg (a negative pitch), facing it.
DESK_POSE = (0.6, 1.5, 0.35, 0.0, -0.3, 0.0)


def desk_room() -> np.ndarray:
    """The room's truth, bool ``(layers, rows, cols)``: floor, ceiling and walls, the desk's top and
    its four legs."""
    truth = np.zeros(DESK_SHAPE, dtype=bool)
    truth[[0, -1]] = True
    truth[:, [0, -1], :] = True
    truth[:, :, [0, -1]] = True
    truth[DESK_TOP] = True
    top = DESK_TOP[0]
    rows, cols = DESK_TOP[1], DESK_TOP[2]
    for row in (rows.start, rows.stop - 1):
        for col in (cols.start, cols.stop - 1):
            truth[1:top, row, col] = True
    return truth


@dataclass
class DeskScan:
    """One depth image of :func:`desk_room` fed to every model.

    :param truth: the room's voxels.
    :param camera: the depth camera.
    :param readings: the image's ranges along each pixel's ray.
    :param grids: model -> its voxel map after the image.
    :param entropy_change_bits: model -> the map's entropy change.
    :param desk_top: model -> the mean probability of the voxels of the desk's top.
    :param prior: the prior of every voxel before the image.
    """

    truth: np.ndarray
    camera: DepthCamera
    readings: np.ndarray
    grids: dict[str, OccupancyGrid3D]
    entropy_change_bits: dict[str, float]
    desk_top: dict[str, float]
    prior: float


def desk_scan(models: tuple[str, ...], prior: float, camera: DepthCamera | None = None, seed: int = 0) -> DeskScan:
    """One seeded depth image of the desk from :data:`DESK_POSE` (``camera``: the Kinect of
    :func:`ism.kinect_depth` by default), fed to a map at ``prior`` for each of ``models``
    (:data:`ism.METHODS3D` names)."""
    truth = desk_room()
    camera = kinect_depth(64, 48) if camera is None else camera
    start = DESK_POSE[:3]
    directions = camera.directions(DESK_POSE)
    blank = OccupancyGrid3D(DESK_SHAPE, DESK_RESOLUTION_M, prior=prior)
    first_hit = cast_ranges3d(truth, blank, start, directions, camera.beam.z_max_m)
    readings = camera.beam.sample(first_hit, np.random.default_rng(seed))
    grids, changes, tops = {}, {}, {}
    for m in models:
        grid = blank.copy()
        changes[m] = update_scan3d_cells(grid, start, directions, readings, camera.beam, m).entropy_change_bits
        grids[m] = grid
        tops[m] = float(grid.prob[DESK_TOP].mean())
    return DeskScan(truth, camera, readings, grids, changes, tops, float(blank.prob.flat[0]))
