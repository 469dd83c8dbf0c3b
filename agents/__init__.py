"""exactmap's exploration policies: random, frontier and information-gain planners, SB3 baselines,
and the evaluation harness that compares them (:mod:`agents.evaluation`).

Every agent follows :class:`agents.Agent`: ``reset(seed=None)`` and ``act(obs, info=None)`` on the
``Dict`` observation of :class:`envs.ActiveMappingEnv`.
"""

from agents.base import Agent, RandomAgent
from agents.frontier import FrontierAgent
from agents.infogain import InfoGainAgent
from agents.sb3 import SB3Agent, TinyCNN, make_model, make_training_vec_env
from agents.vec_env import SB3VecEnvAdapter

__all__ = [
    "Agent",
    "FrontierAgent",
    "InfoGainAgent",
    "RandomAgent",
    "SB3Agent",
    "SB3VecEnvAdapter",
    "TinyCNN",
    "make_model",
    "make_training_vec_env",
]
