"""One Kinect depth image of a desk, seen from below its top, into a voxel map: every method."""

import numpy as np

import ism
from envs.paper3d import DESK_POSE, DESK_RESOLUTION_M, DESK_TOP, desk_room

truth = desk_room()  # (layers, rows, cols) = (z, y, x) voxels of 5 cm: a 3 x 3 x 1.5 m room with a desk
camera = ism.kinect_depth(64, 48)  # 57 x 43 deg, 0.5-4.5 m, the Kinect's depth noise
start = DESK_POSE[:3]  # 35 cm up, below the desk's top (75 cm), tilted up 17 deg, facing it
directions = camera.directions(DESK_POSE)  # one unit ray per pixel, in the world
grid = ism.OccupancyGrid3D(truth.shape, DESK_RESOLUTION_M)
readings = camera.beam.sample(ism.cast_ranges3d(truth, grid, start, directions, 4.5), np.random.default_rng(0))

prior = ism.density_prior(DESK_RESOLUTION_M)  # the first author's obstacle density, 0.1 per 7.5 cm
print(f"{camera.n_rays} rays, prior {prior:.3f}; P(occupied) of the desk's top, mean over its voxels:")
for method in ("exact", "sequential", "approx", "logodds"):
    grid = ism.OccupancyGrid3D(truth.shape, DESK_RESOLUTION_M, prior=prior)
    change = ism.update_scan3d(grid, start, directions, readings, camera.beam, method)
    print(f"  {method:<10} entropy change {change:8.0f} bits, desk top {grid.prob[DESK_TOP].mean():.3f}")
