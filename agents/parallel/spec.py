"""What an evaluation worker holds and does, whatever runs it: this process, a local worker
process (:mod:`agents.parallel.processes`) or a Ray task (:mod:`agents.parallel.ray_tasks`).

An evaluation travels to its workers as an :class:`EvalSpec`: the env id and settings, the agent
names, the seed and the PPO model's folder and fingerprint, never a live env or agent. Each worker
process re-creates the env and the agents from it once (:class:`WorkerState`, cached per process
by :func:`worker_state`, so the PPO model is loaded once per worker) and runs episodes by their
``(agent, episode)`` index (:meth:`WorkerState.run`). A worker on another machine checks that the
maps and the model it reads there are the ones the run was started with (by their hashes).
"""

from __future__ import annotations

import hashlib
import json
import os
import traceback
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

from agents import rollout, team_rollout
from agents.common.records import comparable, describe_settings
from agents.common.threads import limit_threads
from agents.registry import (
    PPO_AGENTS,
    SHIPPED_PPO,
    SHIPPED_VIEWS,
    VIEWS_AGENTS,
    make_agent,
    make_team_agent,
    model_fingerprint,
)
from agents.rollout import EpisodeResult
from envs.core.simulator import ShellAttributes
from envs.unwrapped import base_env

__all__ = ["MAX_ATTEMPTS", "EvalSpec", "Outcome", "WorkerState", "describe_error", "run_task", "worker_state"]

#: Attempts of one task on workers that die under it (a local process or a Ray worker) before it
#: is reported as failed.
MAX_ATTEMPTS = 3


@dataclass(frozen=True)
class EvalSpec:
    """Everything a worker needs to run any episode of an evaluation (small and picklable).

    :param env_id: a registered id.
    :param env_kwargs: the settings for ``gymnasium.make`` (maps by path, or as a ``GridMap``).
    :param agents: the agent names (keys of :data:`agents.registry.AGENTS`).
    :param seed: episode ``i`` uses ``seed + i``.
    :param ppo_model: the PPO run folder; None: the model shipped with the worker's own install.
    :param ppo_fingerprint: :func:`agents.registry.model_fingerprint` of the model at the head,
        checked by the workers (None when no agent is ``ppo``).
    :param views_model: the view model's run folder; None: the shipped one.
    :param views_fingerprint: its fingerprint at the head (None when no agent is ``ppo-views``).
    :param record: :func:`agents.common.records.describe_settings` of ``env_kwargs`` at the head, checked
        by the workers (their map files must hash the same).
    :param threads: torch and numba threads per worker process.
    :param robots: None: one robot in ``env_id``'s env; ``k``: a team of ``k`` on one shared map
        with ``env_id``'s settings (:func:`envs.multi.parallel_env`), the agents team planners.
    """

    env_id: str
    env_kwargs: dict[str, Any]
    agents: tuple[str, ...]
    seed: int
    ppo_model: str | None
    ppo_fingerprint: str | None
    record: dict[str, Any]
    threads: int = 1
    views_model: str | None = None
    views_fingerprint: str | None = None
    robots: int | None = None
    key: str = field(init=False)

    def __post_init__(self) -> None:
        fingerprints = [self.ppo_fingerprint, self.views_fingerprint]
        parts = [self.env_id, self.record, self.agents, self.seed, *fingerprints, self.robots]
        text = json.dumps(parts, sort_keys=True)
        object.__setattr__(self, "key", hashlib.sha256(text.encode()).hexdigest()[:16])


@dataclass
class Outcome:
    """One finished task: the episode's result, or why it failed (``error``), and where it ran."""

    agent: str
    episode: int
    result: EpisodeResult | None = None
    error: str | None = None
    where: str = ""


def describe_error(err: BaseException) -> str:
    """``Type: message`` of an exception and the line of the project's code that raised it."""
    frames = [f for f in traceback.extract_tb(err.__traceback__) if f"{os.sep}site-packages{os.sep}" not in f.filename]
    where = f" (at {os.path.basename(frames[-1].filename)}:{frames[-1].lineno})" if frames else ""
    return f"{type(err).__name__}: {err}{where}"


class WorkerState:
    """The env and agents of one evaluation in one process, made from an :class:`EvalSpec`.

    :param spec: the evaluation.
    :param check_files: compare the maps and the model read here with the hashes in ``spec``
        (for workers, which may run on other machines; the head made the hashes itself).
    """

    def __init__(self, spec: EvalSpec, check_files: bool = True) -> None:
        self.spec = spec
        if check_files:
            here = describe_settings(spec.env_kwargs)
            if comparable(here) != comparable(spec.record):
                raise ValueError(
                    f"the env settings read on this worker ({here}) differ from the run's ({spec.record}): "
                    "every machine must hold the same map files at the same paths"
                )
        self._check_model = check_files
        self._make_env()

    def _make_env(self) -> None:
        spec = self.spec
        if spec.robots is None:
            self.env: Any = gym.make(spec.env_id, render_mode="rgb_array", **spec.env_kwargs)
            self.base: ShellAttributes = base_env(self.env)
        else:
            from envs.multi import team_of  # deferred: PettingZoo is for teams only

            self.env = self.base = team_of(spec.env_id, spec.robots, render_mode="rgb_array", **spec.env_kwargs)
        self.folder = self.base.folder
        self._agents: dict[str, Any] = {}

    @property
    def model_dir(self) -> str:
        return str(SHIPPED_PPO if self.spec.ppo_model is None else self.spec.ppo_model)

    @property
    def views_dir(self) -> str:
        return str(SHIPPED_VIEWS if self.spec.views_model is None else self.spec.views_model)

    def agent(self, name: str) -> Any:
        """The agent ``name``, made on first use (a model is loaded once per process): an
        :class:`agents.Agent`, or for a team a :class:`agents.planning.team.TeamPlanner`."""
        if name not in self._agents:
            if self._check_model:
                if name in PPO_AGENTS:
                    self._check_fingerprint("PPO", self.model_dir, self.spec.ppo_fingerprint)
                if name in VIEWS_AGENTS:
                    self._check_fingerprint("view", self.views_dir, self.spec.views_fingerprint)
            make = make_agent if self.spec.robots is None else make_team_agent
            self._agents[name] = make(name, self.env, self.model_dir, self.views_dir)
        return self._agents[name]

    @staticmethod
    def _check_fingerprint(kind: str, folder: str, expected: str | None) -> None:
        if expected is None:
            return
        found = model_fingerprint(folder)
        if found != expected:
            raise ValueError(
                f"the {kind} model at {folder} on this worker is {found}, the run's is {expected}: "
                "every machine must hold the same model"
            )

    def map_name(self, episode: int) -> str:
        """The file name of episode ``episode``'s map, or the env's own map (for failure reports)."""
        if self.folder is not None:
            return self.folder.files[episode % len(self.folder)].name
        config = self.base.config
        source = config.map_source
        return str(config.map_path or (source if isinstance(source, str) else source.name))

    def run(self, name: str, episode: int) -> EpisodeResult:
        """Episode ``episode`` of agent ``name``: seed ``seed + episode``, map ``episode`` mod the folder's
        size; the final frame is kept for episode 0 only (the one the report shows)."""
        options = {"map_index": episode % len(self.folder)} if self.folder is not None else None
        # Looked up at call time: a wrapped agents.rollout.run_episode (tests do) applies here too.
        run = rollout.run_episode if self.spec.robots is None else team_rollout.run_team_episode
        # Other episodes' frames (1 MB each) nobody reads: not rendered.
        agent, seed = self.agent(name), self.spec.seed + episode
        return run(self.env, agent, seed, options, self.spec.env_id, episode, render=episode == 0)

    def outcome(self, name: str, episode: int, where: str = "") -> Outcome:
        """:meth:`run` as an :class:`Outcome`: an exception from the episode's own input (a bad map
        file, an agent that fails there) becomes its ``error``, naming the map."""
        try:
            return Outcome(name, episode, self.run(name, episode), where=where)
        except Exception as err:  # noqa: BLE001  (any failure of one episode is reported, the others go on)
            error = f"map {self.map_name(episode)}: {describe_error(err)}"
            # The failure may have left the env or the agents half-way (a reset that raised leaves
            # gymnasium's env checker in a state where the next step returns None): start afresh.
            self.close()
            self._make_env()
            return Outcome(name, episode, error=error, where=where)

    def close(self) -> None:
        self.env.close()


def run_task(spec: EvalSpec, name: str, episode: int, where: str = "") -> Outcome:
    """Episode ``episode`` of agent ``name`` in this worker process, as an :class:`Outcome`; a worker
    that cannot make the env or the agent here reports that as the episode's error."""
    try:
        state = worker_state(spec)
    except Exception as err:  # noqa: BLE001  (reported per episode, like an episode's own failure)
        return Outcome(name, episode, error=f"worker setup: {describe_error(err)}", where=where)
    return state.outcome(name, episode, where)


_STATE: dict[str, WorkerState] = {}


def worker_state(spec: EvalSpec) -> WorkerState:
    """This process's :class:`WorkerState` for ``spec``: made on the first task, reused by the next."""
    state = _STATE.get(spec.key)
    if state is None:
        for old in _STATE.values():
            old.close()
        _STATE.clear()
        limit_threads(spec.threads)
        state = _STATE[spec.key] = WorkerState(spec)
    return state
