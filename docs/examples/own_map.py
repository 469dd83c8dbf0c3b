import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import envs
from envs import GridMap, save_ros_map

folder = Path(tempfile.mkdtemp())
occupied = np.zeros((60, 80), dtype=bool)                 # a 4 m x 3 m office of 5 cm cells
occupied[[0, -1], :] = occupied[:, [0, -1]] = True
occupied[30, :50] = True                                  # a wall with a 1.5 m opening
save_ros_map(GridMap(occupied, 0.05, origin_m=(-2.0, -1.0)), folder / "office.yaml")  # and office.pgm

env = gym.make("exactmap/Explore-v0", map_path=str(folder / "office.yaml"))
obs, info = env.reset(seed=0)
print(env.unwrapped.map_shape, env.unwrapped.resolution_m, env.unwrapped.origin_m, info["map_name"])
print(obs["map"].shape, f"coverage after the first scan {info['coverage']:.2f}")
