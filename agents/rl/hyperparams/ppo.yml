# PPO on the low-level envs through the egocentric crop (agents.sb3), in the RL Zoo's format (agents/zoo.py).
# The values are agents.sb3.DEFAULT_HYPERPARAMS["ppo"], those of the shipped model (agents/rl/models/ppo-explore-v0).
exactmap/Explore-v0:
  n_timesteps: 300000
  n_envs: 8
  policy: CnnPolicy
  n_steps: 128
  batch_size: 256
  n_epochs: 4
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.01
  clip_range: 0.2
