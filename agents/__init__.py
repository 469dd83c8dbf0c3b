"""exactmap's exploration policies: random, frontier and information-gain planners, SB3 baselines.

Every agent follows :class:`agents.Agent`: ``reset(seed=None)`` and ``act(obs, info=None)`` on the
``Dict`` observation of :class:`envs.ActiveMappingEnv`.
"""

from agents.base import Agent, RandomAgent
from agents.sb3 import SB3Agent, TinyCNN, make_model, make_vec_env

__all__ = ["Agent", "RandomAgent", "SB3Agent", "TinyCNN", "make_model", "make_vec_env"]
