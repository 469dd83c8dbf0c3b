import numpy as np

from envs.multi import parallel_env  # PettingZoo's Parallel API; envs.multi.env(...): AEC

env = parallel_env(n_robots=2)       # Explore-v0's settings, one shared exact belief
obs, infos = env.reset(seed=0)
print(env.agents, sorted(obs["robot_0"]))
rng = np.random.default_rng(0)
while env.agents:                    # one action per robot, every step
    actions = {agent: int(rng.integers(3)) for agent in env.agents}
    obs, rewards, terminated, truncated, infos = env.step(actions)
team = infos["robot_0"]
print(f"{team['steps']} team steps: coverage {team['coverage']:.2f}, "
      f"overlap {team['overlap']:.2f}, {team['collisions']} collisions")
for agent, info in infos.items():
    print(f"{agent}: {info['robot_path_length_m']:.1f} m, {info['robot_collisions']} collisions")
