import gymnasium as gym
import envs  # registers the exactmap/ ids, the view-level ones too

env = gym.make("exactmap/ExploreViews-v0")
obs, info = env.reset(seed=0)
print({key: value.shape for key, value in obs.items()}, env.action_space)
slots = env.unwrapped.driver.current                        # envs.navigation.candidates.ViewCandidates, best utility first
print(f"{slots.valid.sum()} valid slots; slot 0: {slots.gains[0]:.0f} bits, {slots.path_m[0]:.1f} m away")
obs, reward, terminated, truncated, info = env.step(0)      # go to slot 0
print(f"{info['view_steps']} low-level steps, {info['view_path_m']:.1f} m, "
      f"{info['view_entropy_removed_bits']:.0f} bits removed, reward {reward:.2f}")
