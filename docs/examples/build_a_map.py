import numpy as np
import ism

rng = np.random.default_rng(0)
truth = np.zeros((80, 80), dtype=bool)          # ground truth: a 4 m x 4 m room, 5 cm cells
truth[[0, -1], :] = truth[:, [0, -1]] = True
truth[40, 10:50] = True                          # an inner wall

grid = ism.OccupancyGrid(truth.shape, resolution_m=0.05, prior=0.1)
sensor = ism.lidar(n_rays=180, max_range_m=5.0)
print(f"prior entropy: {grid.entropy():.0f} bits")
for pose in [(1.0, 1.0, 0.0), (3.0, 1.2, 1.6), (2.0, 3.0, 3.1)]:
    first_hit = ism.cast_ranges(truth, grid, pose, sensor.angles(), sensor.z_max_m)
    readings = sensor.sample(first_hit, rng)     # simulated scan
    gain = ism.update_scan(grid, pose, sensor.angles(), readings, sensor, method="exact")
    print(f"scan at {pose}: entropy change {gain:+.0f} bits")
print(f"posterior entropy: {grid.entropy():.0f} bits")
print(f"P(occupied) on the inner wall: {grid.prob[40, 20]:.4f}, beside it: {grid.prob[35, 20]:.4f}")
