import gymnasium as gym
import envs

venv = gym.make_vec("exactmap/Explore-v0", num_envs=32)      # envs.ActiveMappingVectorEnv
obs, info = venv.reset(seed=0)                                 # slot i is seeded with 0 + i
print(type(venv).__name__, obs["map"].shape, venv.metadata["autoreset_mode"])
venv.action_space.seed(0)
for _ in range(400):                                           # one episode: max_steps is 400
    obs, rewards, terminated, truncated, info = venv.step(venv.action_space.sample())
ended = info["_final_info"]                                    # the slots whose episode ended here
print(f"{ended.sum()} episodes ended; mean coverage {info['final_info']['coverage'][ended].mean():.2f}; "
      f"slot 0 starts anew at step {info['steps'][0]}")
