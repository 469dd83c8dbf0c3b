"""PPO on a 3-D env through its 2.5-D crop: a few hundred steps, to show the wiring (not a trained agent)."""

import gymnasium as gym
from stable_baselines3 import PPO

import envs  # noqa: F401  (registers the ids)
from envs.wrappers3d import Projection25D

env = Projection25D(gym.make("exactmap/Explore3D-v0", world_kwargs={"shape": (32, 32)}, max_steps=64))
print("observation", env.observation_space.shape, env.observation_space.dtype, "actions", env.action_space)
model = PPO("CnnPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
model.learn(256)
obs, _ = env.reset(seed=0)
action, _ = model.predict(obs)
print(f"trained for {model.num_timesteps} steps; its first action in a new episode: one of {env.action_space}")
