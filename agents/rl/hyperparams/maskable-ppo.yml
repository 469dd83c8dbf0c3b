# MaskablePPO (sb3-contrib) on the view-level envs, in the RL Zoo's format (agents/zoo.py).
# Read by: python scripts/train.py --algo maskable-ppo --hyperparams agents/rl/hyperparams/maskable-ppo.yml
# The first entry is the previous shipped model's run, PPO from scratch; the shipped model
# (agents/rl/models/ppo-views) is fitted to the rollout teacher instead (--teacher-episodes; see the README).
exactmap/ExploreViews-v0:
  n_timesteps: 10000
  n_envs: 4
  policy: ViewPolicy  # agents.views_agent.ViewPolicy
  n_steps: 32
  batch_size: 64
  n_epochs: 4
  learning_rate: !!float 3e-4
  gamma: 0.95
  gae_lambda: 0.95
  ent_coef: 0.01
  clip_range: 0.2
# A starting point for the DungeonMaps (not trained here: a view-step on their 240 x 320 cells runs about
# 4x slower than on Explore-v0).
exactmap/ExploreViewsFolder-v0:
  n_timesteps: 24000
  n_envs: 4
  policy: ViewPolicy  # agents.views_agent.ViewPolicy
  n_steps: 64
  batch_size: 64
  n_epochs: 4
  learning_rate: !!float 3e-4
  gamma: 0.97
  gae_lambda: 0.95
  ent_coef: 0.01
  clip_range: 0.2
