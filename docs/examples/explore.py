import gymnasium as gym
import envs  # registers the exactmap/ ids

env = gym.make("exactmap/Explore-v0")
obs, info = env.reset(seed=0)
env.action_space.seed(0)
print(obs["map"].shape, obs["map"].dtype, obs["pose"].round(2))
print(f"after the first scan: {info['entropy_bits']:.0f} bits, coverage {info['coverage']:.2f}")
ret = 0.0
for _ in range(200):
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    ret += reward
    if terminated or truncated:
        break
print(f"{info['steps']} random steps: return {ret:.2f}, coverage {info['coverage']:.2f}, "
      f"Brier {info['brier']:.3f}, {info['collisions']} collisions, {info['path_length_m']:.1f} m")
