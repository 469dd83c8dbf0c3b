import gymnasium as gym
import numpy as np
import envs

sources = [
    {"map_source": "rooms"},  # 64 x 64 cells of 10 cm
    {"map_source": "rooms", "map_kwargs": {"shape": (60, 120), "resolution_m": 0.05}, "weight": 2},
    {"map_source": "maze", "map_kwargs": {"shape": (40, 40), "resolution_m": 0.15}},
]
venv = gym.make_vec("exactmap/Explore-v0", num_envs=8, map_sources=sources)
print(venv.unwrapped.episodes.sources.describe())
obs, info = venv.reset(seed=0)
print("obs['map']:", obs["map"].shape)  # the canvas
for i, frame in enumerate(venv.get_attr("frame")[:4]):  # each slot's own map
    print(f"slot {i}: {info['map_name'][i]:5} {frame.rows} x {frame.cols} cells "
          f"of {frame.resolution_m} m, at row {frame.top}, col {frame.left}")
venv.action_space.seed(0)
for _ in range(400):
    obs, rewards, terminated, truncated, info = venv.step(venv.action_space.sample())
around = set()
for i, frame in enumerate(venv.get_attr("frame")):
    canvas = obs["map"][i, 0].copy()
    canvas[frame.window] = np.nan  # the map itself
    around |= set(canvas[~np.isnan(canvas)].tolist())
print("the canvas around the maps holds:", sorted(around))  # p_max: known obstacle
