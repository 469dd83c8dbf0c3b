"""The evaluation harness: the same seeded episodes for every agent, the same metrics, resumable results.

Episode ``i`` of a run with seed ``S`` resets the env with ``seed = S + i`` (and, on a map folder,
``options={"map_index": i % len(folder)}``), so every agent meets the same map, start pose and
sensor-noise stream; the agent is reset with the same seed. Each episode runs until the env
terminates (coverage or entropy goal) or truncates (its ``max_steps`` budget).

The per-episode metrics (the columns of ``episodes.csv``) are :mod:`agents.rollout`'s.

Each finished episode saves its curves in ``traces/<agent>/<episode>.npz`` at once and its row
into ``episodes.csv`` (rewritten atomically, at most once a second on a long run; a stop writes the
rows still pending, a process killed outright loses at most that second's rows, whose episodes a
rerun repeats); a rerun of the same command skips what is there. The episodes may run in this
process, in local worker processes or as Ray tasks (:func:`evaluate`'s ``workers`` and ``backend``;
:mod:`agents.parallel.spec`), with the same results.
``run.json`` (the settings, :mod:`agents.common.records`, and under ``"config"`` the
:class:`~agents.evaluation.config.EvalConfig`, read back by :meth:`~agents.evaluation.config.EvalConfig.from_run`)
is written with the first finished episode, so
a run refused before it (bad settings, a model that does not fit the env) leaves the folder as it was.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

import envs  # noqa: F401  (registers the ids)
from agents.common.files import write_atomic, write_csv_atomic, write_text_atomic
from agents.common.interrupt import deferred
from agents.common.progress import progress_bar
from agents.common.records import comparable, describe_settings
from agents.evaluation.config import BACKENDS, EvalConfig
from agents.parallel.processes import run_in_processes
from agents.parallel.spec import EvalSpec, WorkerState
from agents.registry import (
    MIXED_MODELS,
    MODEL_KEYS,
    PPO_AGENTS,
    SHIPPED_PPO,
    SHIPPED_VIEWS,
    VIEWS_AGENTS,
    agent_file_name,
    model_fingerprint,
    own_agent_source,
)
from agents.rollout import COLUMNS, EpisodeResult
from agents.team_rollout import TEAM_COLUMNS
from envs.mapfiles import describe_map_source, map_geometry

__all__ = [
    "BACKENDS",
    "EvalConfig",
    "EpisodeFailure",
    "EpisodesFailed",
    "evaluate",
    "read_episodes",
    "save_result",
    "write_episodes",
]


def write_episodes(path: Path, rows: Iterable[dict[str, Any]]) -> None:
    """``episodes.csv`` with :data:`COLUMNS` (and a team's :data:`agents.team_rollout.TEAM_COLUMNS`
    after them), written atomically (floats with 6 significant digits)."""
    rows = list(rows)
    team = bool(rows) and all("robots" in r for r in rows)
    write_csv_atomic(path, COLUMNS + TEAM_COLUMNS if team else COLUMNS, rows)


_TEXT_COLUMNS = ("agent", "env_id", "map_name", "robot_path_m", "robot_collisions")
_INT_COLUMNS = ("episode", "seed", "steps", "collisions", "t90_steps", "robots")


def _cell_value(key: str, text: str) -> Any:
    """One cell of ``episodes.csv`` as :func:`write_episodes` wrote it; ``ValueError`` if it cannot be."""
    if key in _TEXT_COLUMNS:
        return text
    if key == "terminated":
        if text not in ("True", "False"):
            raise ValueError(f"column terminated holds {text!r}, not True or False")
        return text == "True"
    if text == "":
        return None
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"column {key} holds {text!r}, not a number") from None
    if key in _INT_COLUMNS:
        if not value.is_integer():
            raise ValueError(f"column {key} holds {text!r}, not a whole number")
        return int(value)
    return value


def _episode_rows(text: str) -> list[dict[str, Any]]:
    """The rows of ``episodes.csv``'s text; ``ValueError("line N: ...")`` for the first one that is damaged."""
    if not text:
        raise ValueError("line 1: the file is empty (no header)")
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader)
    columns = COLUMNS + TEAM_COLUMNS if header == COLUMNS + TEAM_COLUMNS else COLUMNS  # a team's, or one robot's
    if header != columns:
        missing, unknown = [c for c in COLUMNS if c not in header], [c for c in header if c not in columns]
        what = f"missing {missing}, unknown {unknown}" if missing or unknown else "the same names in another order"
        raise ValueError(f"line 1: the columns are not evaluate's ({what})")
    rows: list[dict[str, Any]] = []
    seen: dict[tuple[str, int], int] = {}
    while True:
        try:
            record = next(reader)
        except StopIteration:
            break
        except csv.Error as err:  # a NUL byte, an unclosed quote: not text evaluate wrote
            raise ValueError(f"line {reader.line_num}: {err}") from None
        line = reader.line_num
        if len(record) != len(columns):
            raise ValueError(f"line {line}: {len(record)} fields, {len(columns)} expected (cut short or edited)")
        try:
            row = {key: _cell_value(key, cell) for key, cell in zip(columns, record)}
        except ValueError as err:
            raise ValueError(f"line {line}: {err}") from None
        if not row["agent"] or row["episode"] is None:
            raise ValueError(f"line {line}: no agent or no episode number")
        key = (row["agent"], row["episode"])
        if key in seen:
            raise ValueError(f"line {line}: agent {key[0]} episode {key[1]} again (first on line {seen[key]})")
        seen[key] = line
        rows.append(row)
    if not text.endswith("\n"):
        raise ValueError(f"line {reader.line_num}: the last line has no line end (the file was cut short)")
    return rows


def read_episodes(path: str | Path) -> list[dict[str, Any]]:
    """Rows of an ``episodes.csv``: numbers as float/int, empty cells as None.

    A file that is not as :func:`write_episodes` writes it is **refused, never repaired**: the
    ``ValueError`` names the file, the line (1 is the header) and what is wrong: columns added,
    removed, renamed or reordered; a row cut short (a truncated last line, also one without its
    line end, as a power loss or a full disk leaves it); a cell that does not parse; an agent and
    episode seen twice. Nothing is dropped or rewritten, so no finished result is lost silently:
    fix or delete the line named (a deleted row's episode runs again), or evaluate into another folder.
    """
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            text = fh.read()
        return _episode_rows(text)
    except ValueError as err:  # UnicodeDecodeError is one too
        raise ValueError(
            f"{path} is damaged, {err}; evaluate refuses to continue from it: fix or delete that line "
            "(a deleted row's episode runs again) or choose another --out"
        ) from None


@dataclass
class EpisodeFailure:
    """An episode that failed on its own input (a bad map file, an agent that breaks there) or whose
    worker died :data:`agents.parallel.processes.MAX_ATTEMPTS` times; the other episodes went on."""

    agent: str
    episode: int
    error: str

    def __str__(self) -> str:
        return f"{self.agent} episode {self.episode}: {self.error}"


class EpisodesFailed(RuntimeError):
    """Raised by :func:`evaluate` at the end of a run in which some episodes failed; ``rows`` are
    all the rows written (as :func:`evaluate` returns them), ``failures`` the episodes missing."""

    def __init__(self, rows: list[dict[str, Any]], failures: list[EpisodeFailure]) -> None:
        listing = "\n".join(f"  {f}" for f in failures)
        super().__init__(f"{len(failures)} episode(s) failed (a rerun tries them again):\n{listing}")
        self.rows = rows
        self.failures = failures


def _check_settings(run: Path, settings: dict[str, Any]) -> None:
    """Refuse a results folder made with other settings; keep the record of an earlier model."""
    settings_path = run / "run.json"
    saved = json.loads(settings_path.read_text()).get("settings", {}) if settings_path.is_file() else {}
    same = comparable({k: v for k, v in saved.items() if k not in MODEL_KEYS}) == comparable(
        {k: v for k, v in settings.items() if k not in MODEL_KEYS}
    )
    # A model counts only where both runs used it: a rerun without the ppo agent may continue a folder with ppo rows.
    other_model = any(settings.get(k) and saved.get(k) and settings[k] != saved[k] for k in MODEL_KEYS)
    if saved and (not same or other_model):
        raise ValueError(f"{run} holds results of other settings {saved}; use another --out or the same settings")
    for key in MODEL_KEYS:
        if saved.get(key) and not settings.get(key):
            settings[key] = saved[key]  # keep the record of the model behind earlier rows


def _models(agents: list[str], ppo_model: str | Path, views_model: str | Path) -> dict[str, str | None]:
    """The model folders of an :class:`agents.parallel.spec.EvalSpec` (None: the shipped one) and the
    fingerprints of those an agent of the run uses (None for the others)."""
    used = set(agents)
    out: dict[str, str | None] = {}
    for key, folder, shipped, users in (
        ("ppo", ppo_model, SHIPPED_PPO, PPO_AGENTS),
        ("views", views_model, SHIPPED_VIEWS, VIEWS_AGENTS),
    ):
        resolved = Path(folder).resolve()
        out[f"{key}_model"] = None if resolved == Path(shipped).resolve() else str(resolved)
        out[f"{key}_fingerprint"] = model_fingerprint(folder) if users & used else None
    return out


def _mixed_model_settings(agents: list[str]) -> dict[str, str]:
    """The ``run.json`` settings of the mixed-source models the run's agents use, by fingerprint."""
    return {
        f"{name.replace('-', '_')}_model": model_fingerprint(folder)
        for name, folder in MIXED_MODELS.items()
        if name in agents
    }


def _model_settings(models: dict[str, str | None]) -> dict[str, str]:
    """The ``run.json`` settings of the models the run uses: ``ppo_model``/``views_model`` by fingerprint."""
    recorded = {"ppo_model": models["ppo_fingerprint"], "views_model": models["views_fingerprint"]}
    return {key: fingerprint for key, fingerprint in recorded.items() if fingerprint is not None}


def _outcomes(state: Any, todo: list[tuple[str, int]], backend: str, workers: int | None, ray_address: str | None,
              log: Callable[[str], None] | None) -> Iterator[Any]:  # fmt: skip
    """The finished episodes of ``todo``, in the order they finish, from the chosen backend."""
    if backend == "ray":
        from agents.parallel.ray_tasks import run_on_ray  # Ray is an optional extra

        return run_on_ray(state.spec, todo, workers, ray_address, log)
    if workers is None or workers == 1 or len(todo) <= 1:
        return (state.outcome(name, i, where="this process") for name, i in todo)
    return run_in_processes(state.spec, todo, workers, log)


def evaluate(
    config: EvalConfig | str | Path,
    /,
    *,
    progress: bool = True,
    log: Callable[[str], None] | None = lambda message: print(message, file=sys.stderr),
    **settings: Any,
) -> list[dict[str, Any]]:
    """Run every agent on the same seeded episodes of ``config`` (:class:`agents.evaluation.config.EvalConfig`);
    write the results into its folder.

    ``evaluate(EvalConfig(out="results/x", episodes=5))`` and the keyword form
    ``evaluate("results/x", episodes=5)`` are the same call: a path and keywords are read into an
    :class:`~agents.evaluation.config.EvalConfig` (a misspelt keyword is refused with the closest
    field), and keywords given beside a config replace its fields. ``run.json`` records the
    config's fields under ``"config"``, so :meth:`~agents.evaluation.config.EvalConfig.from_run`
    reads a results folder back.

    The results do not depend on the backend or the number of workers: the same rows (apart from
    ``wall_time_s`` and ``decision_ms``), traces and frames. Rows are written as episodes finish,
    in any order, and ``episodes.csv`` is sorted (agents in the given order, then episodes) at the end.

    :param config: the evaluation's settings, or its results folder (with the settings as keywords).
    :param progress: a progress bar.
    :param log: where to say which maps are read and how, and which workers died (None: nowhere).
    :return: every row of ``episodes.csv`` (old and new), as read back from it.
    :raises EpisodesFailed: after the run, when some episodes failed (the others are written).
    """
    if settings.get("agents", ()) is None:
        settings.pop("agents")  # None: the default comparison, as before the config
    if isinstance(config, EvalConfig):
        cfg = config.replace(**settings) if settings else config
    else:
        cfg = EvalConfig.from_dict({"out": config, **settings})
    return _evaluate(cfg, progress, log)


def _evaluate(cfg: EvalConfig, progress: bool, log: Callable[[str], None] | None) -> list[dict[str, Any]]:
    """:func:`evaluate` of a checked config."""
    agents, episodes, seed, env_id = list(cfg.agents), cfg.episodes, cfg.seed, cfg.env_id
    backend, workers, ray_address = cfg.backend, cfg.workers, cfg.ray_address
    kwargs = cfg.env_settings()
    run = cfg.out
    settings: dict[str, Any] = {"env_id": env_id, "env_kwargs": describe_settings(kwargs), "seed": seed}
    if cfg.robots is not None:  # a team's episodes must not mix with another team size's
        settings["robots"] = cfg.robots
    models = _models(agents, cfg.ppo_model, cfg.views_model)
    spec = EvalSpec(
        env_id,
        kwargs,
        tuple(agents),
        seed,
        **models,
        record=settings["env_kwargs"],
        threads=max(1, (os.cpu_count() or 1) // (workers or 1)) if backend == "local" else 1,
        robots=cfg.robots,
    )
    state = WorkerState(spec, check_files=False)  # bad settings fail here, before any file
    settings.update(_model_settings(models))  # finished episodes of another model must not be mixed in
    settings.update(_mixed_model_settings(agents))
    _check_settings(run, settings)
    base = state.base
    maps = describe_map_source(base.config, state.folder, base.episodes.sources)
    if log is not None:
        log(f"maps: {maps}")
    record = {"settings": settings, "agents": agents, "episodes": episodes, "command": cfg.command, "maps": maps,
              "config": cfg.record()}  # fmt: skip
    record["map_geometry"] = map_geometry(base)  # the maps' source, shape, resolution and origin as fields
    sources = {name: source for name in agents if (source := own_agent_source(name)) is not None}
    if sources:  # an agent of your own: its import path and, for a file of the working tree, its hash
        record["agent_sources"] = sources
    try:  # every agent now, so that one that cannot act in this env fails before any file is written
        for name in agents:
            state.agent(name)
    except BaseException:
        state.close()
        raise

    csv_path = run / "episodes.csv"
    rows = read_episodes(csv_path) if csv_path.is_file() else []
    done = {
        (r["agent"], r["episode"])
        for r in rows
        if (run / "traces" / agent_file_name(r["agent"]) / f"{r['episode']}.npz").is_file()
    }
    rows = [r for r in rows if (r["agent"], r["episode"]) in done]
    todo = [(a, i) for a in agents for i in range(episodes) if (a, i) not in done]
    bar = progress_bar(
        len(agents) * episodes, "evaluating", "episode", initial=len(agents) * episodes - len(todo), enabled=progress
    )
    failures: list[EpisodeFailure] = []
    recorded = False
    writer = _RowWriter(csv_path, rows)
    outcomes = _outcomes(state, todo, backend, workers, ray_address, log)
    try:
        for outcome in outcomes:
            if outcome.result is None:
                failures.append(EpisodeFailure(outcome.agent, outcome.episode, outcome.error))
                bar.set_postfix_str(f"{len(failures)} failed")
                bar.update(1)
                continue
            with deferred():  # a trace and its row are saved whole, or a rerun repeats the episode
                if not recorded:  # the settings go in with the first result, never into a folder without one
                    run.mkdir(parents=True, exist_ok=True)
                    write_text_atomic(run / "run.json", json.dumps(record, indent=2) + "\n")
                    recorded = True
                save_result(run, outcome.result)
                rows.append(outcome.result.row)
                writer.maybe_write()
            bar.update(1)
    finally:
        close = getattr(outcomes, "close", None)
        if close is not None:
            close()  # stops the workers, whatever ended the loop
        with deferred():
            writer.write()  # the rows not yet in the file (a stop, an error)
        bar.close()
        state.close()
    order = {name: k for k, name in enumerate(agents)}
    rows.sort(key=lambda r: (order.get(r["agent"], len(order)), r["agent"], r["episode"]))
    if recorded or rows:
        write_episodes(csv_path, rows)
        rows = read_episodes(csv_path)  # as stored: a resumed run's old and new rows alike (6 digits)
    if failures:
        failures.sort(key=lambda f: (order[f.agent], f.episode))
        raise EpisodesFailed(rows, failures)
    return rows


class _RowWriter:
    """Rewrites ``episodes.csv`` (atomically) with the rows so far: at once for the first row,
    then at most every :attr:`every` seconds and never more than 5 % of the time, so that a run of
    thousands of episodes on a cluster does not spend its head's time rewriting a large file."""

    every = 1.0

    def __init__(self, path: Path, rows: list[dict[str, Any]]) -> None:
        self.path, self.rows = path, rows
        self.written = len(rows)
        self.last, self.cost = -math.inf, 0.0

    def maybe_write(self) -> None:
        if time.monotonic() - self.last >= max(self.every, 20 * self.cost):
            self.write()

    def write(self) -> None:
        if len(self.rows) == self.written:
            return
        t0 = time.monotonic()
        write_episodes(self.path, self.rows)
        self.last = time.monotonic()
        self.cost, self.written = self.last - t0, len(self.rows)


def save_result(run: Path, result: EpisodeResult) -> None:
    """An episode's trace, and for episode 0 its final frame, into the results folder."""
    name, i = result.row["agent"], result.row["episode"]
    trace_dir = run / "traces" / agent_file_name(name)
    trace_dir.mkdir(parents=True, exist_ok=True)
    trace: dict[str, Any] = result.trace  # (numpy's stubs would read a key as savez's allow_pickle)
    write_atomic(trace_dir / f"{i}.npz", lambda tmp: np.savez(tmp, **trace))
    if i == 0 and result.frame is not None:
        write_atomic(run / f"final_map_{agent_file_name(name)}.png", Image.fromarray(result.frame).save)
