"""The voxel update against the 2-D one in one run, as docs/voxels.md reports it: the benchmark's
own cases and timers (agents.benchmark.scans, agents.benchmark.scans3d), six passes interleaved,
the best of each kept::

    python docs/sweeps/voxel_speed.py
"""

import math

from agents.benchmark.scans import scan_case, time_scan
from agents.benchmark.scans3d import scan_case3d, time_scan3d

flat, voxels = scan_case(128, 64), scan_case3d()
best_2d = best_3d = math.inf
for _ in range(6):
    best_2d = min(best_2d, time_scan(flat, "exact", 0.15, 2))
    best_3d = min(best_3d, time_scan3d(voxels, 0.15, 2))
ns_2d = best_2d * 1e9 / flat["ray_cells"]
ns_3d = best_3d * 1e9 / voxels["ray_cells"]
print(f"2-D exact update (128 x 128 cells, 64 rays): {ns_2d:.1f} ns per ray-cell")
print(
    f"3-D exact update (a 64 x 48 depth image, {voxels['ray_cells']} ray-voxels): {ns_3d:.1f} ns per ray-voxel, "
    f"{best_3d * 1e3:.2f} ms per image"
)
print(f"3-D / 2-D per ray-cell: {ns_3d / ns_2d:.2f}x (the goal: at most 1.5x)")
