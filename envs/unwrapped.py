"""The :class:`envs.ActiveMappingEnv` under any wrappers: what planners, drivers and agents are built on."""

from __future__ import annotations

import gymnasium as gym

from envs.env import ActiveMappingEnv

__all__ = ["base_env"]


def base_env(env: gym.Env) -> ActiveMappingEnv:
    """The :class:`envs.ActiveMappingEnv` under any wrappers, or a TypeError naming what was given."""
    base = getattr(env, "unwrapped", env)
    if not isinstance(base, ActiveMappingEnv):
        raise TypeError(f"env must be an envs.ActiveMappingEnv or a wrapper of one, got {type(base).__name__}")
    return base
