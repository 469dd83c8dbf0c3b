import gymnasium as gym
from stable_baselines3.common.vec_env import VecMonitor
import envs
from agents import SB3VecEnvAdapter, make_model
from envs import EgocentricCropVector

batch = gym.make_vec("exactmap/Explore-v0", num_envs=8)
venv = VecMonitor(SB3VecEnvAdapter(EgocentricCropVector(batch)))  # what make_training_vec_env builds
venv.seed(0)                                                      # env i is seeded 0 + i at the next reset
model = make_model("ppo", venv, seed=0, n_steps=32, batch_size=64).learn(512)
print(venv.observation_space.shape, venv.num_envs, model.num_timesteps)
