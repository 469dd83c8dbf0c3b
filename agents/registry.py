"""The registry of agents: every agent the harness knows by name, and the models shipped with the package.

:func:`make_agent` builds an agent by its name (a key of :data:`AGENTS`). The learned agents
import torch, SB3 and sb3-contrib when they are made, not when this module is imported, so that a
planner-only evaluation (and every worker of one) starts without them.

**Your own agent** is named by where it is (:data:`OWN_AGENT_FORM`): ``"package.module:Name"`` (an
importable module) or ``"path/to/file.py:Name"`` (a file, read from its path). ``Name`` is an
:class:`agents.Agent` subclass, made as ``Name(env)``, or a function ``act(obs, info) -> action``,
wrapped in an :class:`agents.base.FunctionAgent`. The harness treats it as any other agent, in
every worker, under the name as given.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from agents.rl.modelfiles import MODELS_DIR, SHIPPED_MODEL_DIR, SHIPPED_VIEWS_DIR

if TYPE_CHECKING:
    import gymnasium as gym

    from agents.base import Agent

__all__ = [
    "AGENTS",
    "MIXED_MODELS",
    "MODEL_KEYS",
    "PPO_AGENTS",
    "SHIPPED_PPO",
    "SHIPPED_PPO3D",
    "SHIPPED_VIEWS",
    "TEAM_AGENTS",
    "AGENTS3D_NAMES",
    "VIEWS_AGENTS",
    "OWN_AGENT_FORM",
    "agent_file_name",
    "check_agent_names",
    "check_team_agent_names",
    "is_agent_name",
    "load_own_agent",
    "make_agent",
    "make_team_agent",
    "model_fingerprint",
    "own_agent_source",
]

#: How an agent of your own is named (the module docstring).
OWN_AGENT_FORM = "package.module:Name or path/to/file.py:Name"
_OWN = re.compile(r"^(?P<where>[^:]+):(?P<attr>[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*)$")

#: The trained PPO model shipped with the package (trained on ``exactmap/Explore-v0``).
SHIPPED_PPO = SHIPPED_MODEL_DIR
#: The view agent's model shipped with the package.
SHIPPED_VIEWS = SHIPPED_VIEWS_DIR
#: The 3-D envs' PPO (``exactmap/Explore3D-v0``, the 2.5-D crop; agents.evaluation.explore3d).
SHIPPED_PPO3D = MODELS_DIR / "ppo-explore3d-v0"
#: The agents of the models trained on mixed map sources (Explore-v0's generated rooms and the
#: DungeonMaps' training plans; docs: training.md, view-agent.md): name -> shipped folder. Their
#: model is always that one (``--ppo-model`` and ``--views-model`` are for ``ppo`` and ``ppo-views``).
MIXED_MODELS: dict[str, Path] = {
    "ppo-mixed": MODELS_DIR / "ppo-mixed",
    "ppo-views-mixed": MODELS_DIR / "ppo-views-mixed",
}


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


def _view_agent(env: gym.Env, ppo: Path, views: Path, name: str = "ppo-views") -> Agent:
    from agents.rl.views_agent import ViewAgent

    return ViewAgent.load(views, env, name=name)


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
    "ppo-mixed": lambda env, ppo, _: _sb3_agent(env, MIXED_MODELS["ppo-mixed"], "ppo-mixed", guard=_discrete(env)),
    "ppo-views-mixed": lambda env, ppo, _: _view_agent(env, ppo, MIXED_MODELS["ppo-views-mixed"], "ppo-views-mixed"),
}


#: The agents that run the ``--ppo-model`` (the shipped PPO model by default).
PPO_AGENTS = frozenset({"ppo", "ppo-unguarded"})
#: The agents that run the ``--views-model`` (the shipped view model by default).
VIEWS_AGENTS = frozenset({"ppo-views"})
#: The keys of ``run.json``'s settings that name a model by its fingerprint (``<agent>_model`` for
#: the agents of :data:`MIXED_MODELS`, with ``-`` as ``_``).
MODEL_KEYS = ("ppo_model", "views_model", *(f"{name.replace('-', '_')}_model" for name in MIXED_MODELS))


def model_fingerprint(run_dir: str | Path) -> str:
    """``sha256:<16 hex digits>`` of a run folder's ``model.zip``: the same model wherever it lies."""
    path = Path(run_dir) / "model.zip"
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} not found: a model folder (--ppo-model, --views-model) is a run folder of scripts/train.py"
        )
    return "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def agent_file_name(name: str) -> str:
    """The name of ``name``'s files in a results folder (``final_map_<this>.png``, ``traces/<this>/``):
    the name itself when it holds only letters, digits, ``.``, ``-`` and ``_`` (every key of
    :data:`AGENTS`); else, for one of your own, its last part with anything else replaced, and a
    short hash of the whole name (two files' ``Agent`` classes stay apart)."""
    if re.fullmatch(r"[A-Za-z0-9._-]+", name) and name not in (".", ".."):
        return name
    stem = re.sub(r"[^A-Za-z0-9._-]", "_", name.replace("\\", "/").rsplit("/", 1)[-1])
    return f"{stem}-{hashlib.sha256(name.encode()).hexdigest()[:8]}"


def is_agent_name(name: object) -> bool:
    """Whether ``name`` names an agent: a key of :data:`AGENTS` or one of your own (:data:`OWN_AGENT_FORM`).
    Only the form is checked; :func:`load_own_agent` finds it."""
    return isinstance(name, str) and (name in AGENTS or _OWN.match(name) is not None)


def check_agent_names(names: Sequence[object], what: str = "agents") -> list[str]:
    """``names`` as a list, each an agent's name and none twice, or a ValueError naming ``what``."""
    names = list(names)
    bad = [n for n in names if not is_agent_name(n)]
    if not names or bad or len(set(names)) != len(names):
        problem = f"not agents: {bad}" if bad else ("none given" if not names else "a name given twice")
        raise ValueError(
            f"{what} must be distinct names from {sorted(AGENTS)}, or agents of your own as {OWN_AGENT_FORM} "
            f"({problem}), got {names}"
        )
    return [str(n) for n in names]


def load_own_agent(name: str) -> Callable[[gym.Env], Agent]:
    """The factory ``env -> Agent`` of an agent of your own (module docstring).

    :raises ValueError: when the module or file cannot be loaded, or holds no ``Name``.
    :raises TypeError: when ``Name`` is neither an :class:`agents.Agent` subclass nor a function.
    """
    from agents.base import Agent, FunctionAgent  # deferred: the registry itself loads no envs

    match = _OWN.match(name)
    if match is None:
        raise ValueError(f"agent {name!r} is not of the form {OWN_AGENT_FORM}")
    where, attr = match["where"], match["attr"]
    try:
        if where.endswith(".py"):
            path = Path(where).resolve()
            if not path.is_file():
                raise FileNotFoundError(f"no file {str(path)!r}")
            key = f"exactmap_own_agent_{hashlib.sha256(str(path).encode()).hexdigest()[:12]}"
            module = sys.modules.get(key)
            if module is None:
                spec = importlib.util.spec_from_file_location(key, path)
                assert spec is not None and spec.loader is not None  # a .py file has both
                module = importlib.util.module_from_spec(spec)
                sys.modules[key] = module
                try:
                    spec.loader.exec_module(module)
                except BaseException:
                    del sys.modules[key]
                    raise
        else:
            module = importlib.import_module(where)
        target: Any = module
        for part in attr.split("."):
            target = getattr(target, part)
    except (ImportError, FileNotFoundError, AttributeError) as err:
        raise ValueError(f"cannot load agent {name!r} ({OWN_AGENT_FORM}): {err}") from None
    if isinstance(target, type):
        if not issubclass(target, Agent):
            raise TypeError(f"agent {name!r} is a class but not an agents.Agent subclass: {target!r}")
        return target
    if callable(target):
        return lambda env: FunctionAgent(env, target)
    raise TypeError(f"agent {name!r} must be an agents.Agent subclass or a function act(obs, info), got {target!r}")


def own_agent_source(name: str, root: str | Path | None = None) -> dict[str, str] | None:
    """Where an agent of your own comes from, for a run's record: its import path and, where its
    code is a file under ``root`` (the working tree; None: the current folder), that file's path
    relative to it and its SHA-256; None for a shipped agent. Reads the file, imports nothing."""
    match = _OWN.match(name) if name not in AGENTS else None
    if match is None:
        return None
    where = match["where"]
    record = {"import_path": name}
    if where.endswith(".py"):
        path: Path | None = Path(where).resolve()
    else:
        try:
            spec = importlib.util.find_spec(where)
        except (ImportError, ValueError):
            spec = None
        path = Path(spec.origin).resolve() if spec is not None and spec.origin else None
    base = Path(root if root is not None else Path.cwd()).resolve()
    if path is not None and path.is_file() and path.is_relative_to(base):
        record["file"] = str(path.relative_to(base))
        record["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    return record


#: The team planners (:mod:`agents.planning.team`), by name: what ``evaluate.py --robots k`` runs.
TEAM_AGENTS: tuple[str, ...] = ("frontier", "infogain", "frontier-coord", "infogain-coord")
#: The agents of the 3-D envs (``exactmap/Explore3D-v0``, ``exactmap/ExploreDrone-v0``;
#: :data:`agents.evaluation.explore3d.AGENTS3D`).
AGENTS3D_NAMES: tuple[str, ...] = ("random", "frontier3d", "infogain3d", "ppo")


def check_team_agent_names(names: Sequence[object]) -> list[str]:
    """``names`` as a list of distinct agents for a team, or a ValueError naming ``agents``: team
    planners (:data:`TEAM_AGENTS`), or single-robot agents (:func:`is_agent_name`), of which each
    robot runs its own (:func:`make_team_agent`)."""
    names = list(names)
    bad = [n for n in names if n not in TEAM_AGENTS and not is_agent_name(n)]
    if not names or bad or len(set(names)) != len(names):
        problem = f"not agents: {bad}" if bad else ("none given" if not names else "a name given twice")
        raise ValueError(
            f"agents must be distinct team planners from {list(TEAM_AGENTS)} or single-robot agents from "
            f"{sorted(AGENTS)} or of your own as {OWN_AGENT_FORM}, with robots ({problem})"
        )
    return [str(n) for n in names]


def make_team_agent(
    name: str, team: Any, ppo_model: str | Path = SHIPPED_PPO, views_model: str | Path = SHIPPED_VIEWS
) -> Any:
    """The team's policy ``name`` for ``team`` (:class:`envs.multi.TeamEnv`): a team planner of
    :data:`TEAM_AGENTS`, or a single-robot agent (:func:`make_agent`) made for every robot on its
    seat (:meth:`envs.multi.TeamEnv.seat`), each acting on its own observation, uncoordinated (a
    model, ``ppo`` or your own, is then the team's shared policy), as an
    :class:`agents.planning.team.TeamPlanner`.

    :raises TypeError: for an agent that cannot act for one robot of a team (``ppo-views``, whose
        actions are the view env's).
    """
    from agents.planning.team import TeamPlanner, make_team_planner  # deferred: the registry itself loads no envs

    check_team_agent_names([name])
    if name in TEAM_AGENTS:
        return make_team_planner(name, team)
    try:
        return TeamPlanner(team, lambda seat, _goals: make_agent(name, seat, ppo_model, views_model), name)
    except TypeError as err:
        raise TypeError(f"agent {name!r} cannot act for one robot of a team: {err}") from err


def make_agent(
    name: str, env: Any, ppo_model: str | Path = SHIPPED_PPO, views_model: str | Path = SHIPPED_VIEWS
) -> Agent:
    """The agent called ``name`` for ``env`` (an env, or one robot's seat in a team,
    :class:`envs.unwrapped.RobotSeat`): a key of :data:`AGENTS`, or one of your own
    (:data:`OWN_AGENT_FORM`, :func:`load_own_agent`), named ``name`` in tables."""
    if name in AGENTS:
        agent = AGENTS[name](env, Path(ppo_model), Path(views_model))
    elif is_agent_name(name):
        agent = load_own_agent(name)(env)
        from agents.base import Agent

        if not isinstance(agent, Agent):
            raise TypeError(f"agent {name!r} made a {type(agent).__name__}, not an agents.Agent")
    else:
        raise ValueError(
            f"unknown agent {name!r}; choose from {sorted(AGENTS)}, or give one of your own as {OWN_AGENT_FORM}"
        )
    agent.name = name
    return agent
