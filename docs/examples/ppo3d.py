"""PPO on a 3-D env through its 2.5-D crop and the SB3 adapter: a few hundred steps, to show the wiring (not a trained agent)."""

import gymnasium as gym
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from stable_baselines3.common.vec_env import VecMonitor

import envs  # noqa: F401  (registers the ids)
from agents import SB3VecEnvAdapter, make_model
from envs.wrappers3d import Projection25D


def make() -> gym.Env:
    return Projection25D(gym.make("exactmap/Explore3D-v0", world_kwargs={"shape": (32, 32)}, max_steps=64))


# Two cropped envs in Gymnasium's own batch (its autoreset in the same step, as SB3 expects), behind the adapter.
venv = VecMonitor(SB3VecEnvAdapter(SyncVectorEnv([make, make], autoreset_mode=AutoresetMode.SAME_STEP)))
venv.seed(0)
print("observation", venv.observation_space.shape, venv.observation_space.dtype, "actions", venv.action_space)
model = make_model("ppo", venv, seed=0, n_steps=64, batch_size=64, n_epochs=1)
model.learn(256)
print(f"trained for {model.num_timesteps} steps on {venv.num_envs} envs")
