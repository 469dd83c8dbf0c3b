import gymnasium as gym
import envs  # registers the exactmap/ ids
from agents.planning.infogain import InfoGainAgent

env = gym.make("exactmap/Explore-v0")
agent = InfoGainAgent(env)                     # next-best view, banded exact gain
agent.reset(seed=0)
obs, info = env.reset(seed=0)
while True:
    obs, reward, terminated, truncated, info = env.step(agent.act(obs, info))
    if terminated or truncated:
        break
print(f"{info['steps']} steps, {agent.decisions} decisions, {info['path_length_m']:.1f} m, "
      f"{info['collisions']} collisions")
print(f"coverage {info['coverage']:.3f}, region entropy {info['region_entropy_bits']:.0f} bits, "
      f"Brier {info['brier']:.4f}")
