"""The settings of an evaluation (:class:`EvalConfig`, what :func:`agents.evaluation.runner.evaluate` takes).

Light on purpose: ``scripts/evaluate.py``'s parser reads its defaults and choices from here, so
this module loads no envs, numba or torch. A results folder's ``run.json`` holds the config under
``"config"`` (:meth:`EvalConfig.to_dict`), and :meth:`EvalConfig.from_run` reads it back.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.common.configs import RunConfig, as_path, check_choice, check_optional_mapping, check_positive
from agents.registry import SHIPPED_PPO, SHIPPED_VIEWS, TEAM_AGENTS, check_agent_names, check_team_agent_names

__all__ = ["BACKENDS", "DEFAULT_AGENTS", "EvalConfig"]

#: Where :func:`agents.evaluation.runner.evaluate` runs the episodes (``backend``).
BACKENDS: tuple[str, ...] = ("local", "ray")

#: The agents of the default comparison.
DEFAULT_AGENTS: tuple[str, ...] = ("random", "frontier", "infogain", "ppo")


@dataclass(frozen=True)
class EvalConfig(RunConfig):
    """An evaluation: every agent on the same seeded episodes, the results into ``out``.

    Every default is defined here once (``scripts/evaluate.py`` shows these). Misspelt keys of
    :meth:`from_dict` are refused with the closest field; bad values at construction, naming the
    field and what it allows.

    :param out: the results folder; a rerun with the same settings continues it.
    :param env_id: a registered id.
    :param agents: distinct names from :data:`agents.registry.AGENTS`, or agents of your own as
        ``"package.module:Name"`` or ``"path/to/file.py:Name"`` (:mod:`agents.registry`); a list
        is taken as a tuple.
    :param episodes: episodes per agent.
    :param seed: episode ``i`` uses seed ``seed + i``.
    :param map_dir: a folder of map images or of ROS map files (sets the env's ``map_dir``;
        episode ``i`` takes map ``i % len(folder)``).
    :param map_path: one map file, a ROS ``map_server`` YAML or an image (sets the env's
        ``map_path``; an image needs ``env_kwargs={"map_kwargs": {"pixel_m": ...}}``).
    :param env_kwargs: more settings for ``gymnasium.make``; any of them may hold a map (a
        ``GridMap`` ``map_source``, ``map_path``, ``map_dir``), recorded by its hash.
    :param ppo_model: a run folder of ``scripts/train.py`` for the ``ppo`` agents.
    :param views_model: a run folder of ``scripts/train.py --algo maskable-ppo`` for ``ppo-views``.
    :param command: the command line, recorded in ``run.json``.
    :param workers: ``backend="local"``: worker processes (None or 1: every episode in this
        process); ``"ray"``: the CPUs of the local Ray instance, or on a cluster the tasks at once
        (None: every CPU).
    :param backend: one of :data:`BACKENDS`: ``"local"`` (this machine's processes) or ``"ray"``
        (one Ray task per episode; needs ``pip install -e ".[ray]"``).
    :param ray_address: ``backend="ray"``: None starts a local Ray instance; ``"auto"`` or
        ``"ray://host:port"`` joins a running cluster.
    :param robots: None: one robot, the env of ``env_id``. A number ``k``: a team of ``k`` robots
        on one shared map with ``env_id``'s settings (:func:`envs.multi.parallel_env`), the agents
        team planners (:data:`agents.registry.TEAM_AGENTS`, all of them by default) or single-robot
        agents, one per robot (:func:`agents.registry.make_team_agent`).
    """

    out: Path = Path("results/default")
    env_id: str = "exactmap/Explore-v0"
    agents: tuple[str, ...] = DEFAULT_AGENTS
    episodes: int = 20
    seed: int = 0
    map_dir: str | None = None
    map_path: str | None = None
    env_kwargs: dict[str, Any] | None = None
    ppo_model: Path = SHIPPED_PPO
    views_model: Path = SHIPPED_VIEWS
    command: str | None = None
    workers: int | None = None
    backend: str = "local"
    ray_address: str | None = None
    robots: int | None = None

    WHAT = "evaluation setting(s)"

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: the normalised values are set once, here
        set_(self, "out", as_path(self.out, "out"))
        if not isinstance(self.env_id, str) or not self.env_id:
            raise ValueError(f"env_id must be a registered env id (a non-empty str), got {self.env_id!r}")
        if not isinstance(self.agents, (list, tuple)):
            raise ValueError(f"agents must be a list of agent names, got {self.agents!r}")
        if self.robots is None:
            set_(self, "agents", tuple(check_agent_names(self.agents)))
        else:
            check_positive(self.robots, "robots")
            agents = TEAM_AGENTS if tuple(self.agents) == DEFAULT_AGENTS else self.agents
            set_(self, "agents", tuple(check_team_agent_names(agents)))
        check_positive(self.episodes, "episodes")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")
        check_optional_mapping(self.env_kwargs, "env_kwargs")
        if self.env_kwargs is not None:
            set_(self, "env_kwargs", dict(self.env_kwargs))
        for name in ("map_dir", "map_path"):
            value = getattr(self, name)
            if value is not None:
                set_(self, name, str(as_path(value, name)))
        set_(self, "ppo_model", as_path(self.ppo_model, "ppo_model"))
        set_(self, "views_model", as_path(self.views_model, "views_model"))
        if self.command is not None and not isinstance(self.command, str):
            raise TypeError(f"command must be a str or None, got {type(self.command).__name__}")
        check_choice(self.backend, "backend", BACKENDS)
        check_positive(self.workers, "workers", optional=True)
        if self.ray_address is not None and self.backend != "ray":
            raise ValueError(f"ray_address applies to backend='ray' only, got backend={self.backend!r}")

    def env_settings(self) -> dict[str, Any]:
        """The settings for ``gymnasium.make``: ``env_kwargs`` with ``map_dir`` and ``map_path`` set."""
        kwargs = dict(self.env_kwargs or {})
        for key, value in (("map_dir", self.map_dir), ("map_path", self.map_path)):
            if value is not None:
                kwargs[key] = str(value)
        return kwargs

    @classmethod
    def from_run(cls, run_dir: str | Path) -> EvalConfig:
        """The config a results folder was made with (its ``run.json``'s ``"config"``), ``out`` set to the folder.

        :raises FileNotFoundError: without ``run.json``.
        :raises ValueError: for a ``run.json`` without a config record (a run of a release before it).
        """
        return cls._from_record(run_dir, "run.json", "evaluate()")
