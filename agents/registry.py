"""The registry of agents: every agent the harness knows by name, and the models shipped with the package.

:func:`make_agent` builds an agent by its name (a key of :data:`AGENTS`). The learned agents
import torch, SB3 and sb3-contrib when they are made, not when this module is imported, so that a
planner-only evaluation (and every worker of one) starts without them.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from agents.rl.modelfiles import SHIPPED_MODEL_DIR, SHIPPED_VIEWS_DIR

if TYPE_CHECKING:
    import gymnasium as gym

    from agents.base import Agent

__all__ = [
    "AGENTS",
    "MODEL_KEYS",
    "PPO_AGENTS",
    "SHIPPED_PPO",
    "SHIPPED_VIEWS",
    "VIEWS_AGENTS",
    "make_agent",
    "model_fingerprint",
]

#: The trained PPO model shipped with the package (trained on ``exactmap/Explore-v0``).
SHIPPED_PPO = SHIPPED_MODEL_DIR
#: The view agent's model shipped with the package.
SHIPPED_VIEWS = SHIPPED_VIEWS_DIR


# The factories import their agent's module when called, not at import: deferred for start-up time,
# so that the registry (and a script's --help, which lists its names) loads neither the envs'
# kernels nor torch, and a planner-only worker never loads torch.


def _random(env: gym.Env, ppo: Path, views: Path) -> Agent:
    from agents.base import RandomAgent

    return RandomAgent(env)


def _frontier(env: gym.Env, ppo: Path, views: Path) -> Agent:
    from agents.planning.frontier import FrontierAgent

    return FrontierAgent(env)


def _explore_lite(env: gym.Env, ppo: Path, views: Path) -> Agent:
    from agents.planning.frontier import FrontierAgent

    return FrontierAgent.explore_lite(env)


def _infogain(env: gym.Env, ppo: Path, views: Path, **kwargs: Any) -> Agent:
    from agents.planning.infogain import InfoGainAgent

    return InfoGainAgent(env, **kwargs)


def _lookahead(env: gym.Env, ppo: Path, views: Path) -> Agent:
    from agents.planning.lookahead import LookaheadAgent

    return LookaheadAgent(env)


def _sb3_agent(env: gym.Env, model: Path, name: str, guard: bool) -> Agent:
    from agents.rl.sb3 import SB3Agent

    return SB3Agent.load(model, env, name=name, guard=guard)


def _view_agent(env: gym.Env, ppo: Path, views: Path) -> Agent:
    from agents.rl.views_agent import ViewAgent

    return ViewAgent.load(views, env)


def _discrete(env: gym.Env) -> bool:
    from gymnasium import spaces

    return isinstance(env.action_space, spaces.Discrete)


#: Agent name -> factory ``(env, ppo_model_dir, views_model_dir) -> Agent``.
AGENTS: dict[str, Callable[[gym.Env, Path, Path], Agent]] = {
    "random": _random,
    "frontier": _frontier,
    "explore-lite": _explore_lite,
    "infogain": _infogain,
    "infogain-exact": lambda env, ppo, views: _infogain(env, ppo, views, method="exact", name="infogain-exact"),
    "lookahead": _lookahead,  # a beam search over sequences of views (agents.planning.lookahead)
    "ppo": lambda env, ppo, _: _sb3_agent(env, ppo, "ppo", guard=_discrete(env)),  # forward masked at believed walls
    "ppo-unguarded": lambda env, ppo, _: _sb3_agent(env, ppo, "ppo-unguarded", guard=False),
    "ppo-views": _view_agent,  # a view model (agents.rl.views_agent)
}


#: The agents that run the ``--ppo-model`` (the shipped PPO model by default).
PPO_AGENTS = frozenset({"ppo", "ppo-unguarded"})
#: The agents that run the ``--views-model`` (the shipped view model by default).
VIEWS_AGENTS = frozenset({"ppo-views"})
#: The keys of ``run.json``'s settings that name a model by its fingerprint.
MODEL_KEYS = ("ppo_model", "views_model")


def model_fingerprint(run_dir: str | Path) -> str:
    """``sha256:<16 hex digits>`` of a run folder's ``model.zip``: the same model wherever it lies."""
    path = Path(run_dir) / "model.zip"
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: --ppo-model must be a run folder of scripts/train.py")
    return "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def make_agent(
    name: str, env: gym.Env, ppo_model: str | Path = SHIPPED_PPO, views_model: str | Path = SHIPPED_VIEWS
) -> Agent:
    """The agent called ``name`` (a key of :data:`AGENTS`) for ``env``."""
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; choose from {sorted(AGENTS)}")
    agent = AGENTS[name](env, Path(ppo_model), Path(views_model))
    agent.name = name
    return agent
