"""exactmap's exploration policies: random, frontier and information-gain planners, SB3 baselines,
and the evaluation harness that compares them (:mod:`agents.evaluation`).

Every agent follows :class:`agents.Agent`: ``reset(seed=None)`` and ``act(obs, info=None)`` on the
``Dict`` observation of :class:`envs.ActiveMappingEnv`. The registry (:mod:`agents.registry`) makes
any of them by name.

The rooms: :mod:`agents.planning` (planners), :mod:`agents.rl` (SB3 baselines, the view agent,
training), :mod:`agents.evaluation` (the harness, reports, animations, soak), :mod:`agents.parallel`
(worker processes and Ray tasks), :mod:`agents.common` (files, interruption, run records, threads,
the Ray connection) and :mod:`agents.cli` (what the scripts share).

``import agents`` loads no torch, SB3, Ray or matplotlib: each public name (``agents.FrontierAgent``,
``agents.SB3Agent``, ...) imports its module on first use, and only the learned agents' modules
(:mod:`agents.rl.sb3`, :mod:`agents.rl.vec_env`) load torch and SB3.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from agents.base import Agent, RandomAgent
    from agents.planning.frontier import FrontierAgent
    from agents.planning.infogain import InfoGainAgent
    from agents.registry import AGENTS, make_agent
    from agents.rl.sb3 import SB3Agent, TinyCNN, make_model, make_training_vec_env
    from agents.rl.vec_env import SB3VecEnvAdapter

__all__ = [
    "AGENTS",
    "Agent",
    "FrontierAgent",
    "InfoGainAgent",
    "RandomAgent",
    "SB3Agent",
    "SB3VecEnvAdapter",
    "TinyCNN",
    "make_agent",
    "make_model",
    "make_training_vec_env",
]

#: Each public name and the module it comes from.
_HOMES = {
    "AGENTS": "agents.registry",
    "Agent": "agents.base",
    "FrontierAgent": "agents.planning.frontier",
    "InfoGainAgent": "agents.planning.infogain",
    "RandomAgent": "agents.base",
    "SB3Agent": "agents.rl.sb3",
    "SB3VecEnvAdapter": "agents.rl.vec_env",
    "TinyCNN": "agents.rl.sb3",
    "make_agent": "agents.registry",
    "make_model": "agents.rl.sb3",
    "make_training_vec_env": "agents.rl.sb3",
}


def __getattr__(name: str) -> Any:
    # Deferred for start-up time (PEP 562): a submodule (a script's argument parser, a worker) loads
    # only what it uses, and torch and SB3 load when a learned agent is asked for.
    if name in _HOMES:
        value = getattr(importlib.import_module(_HOMES[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'agents' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
