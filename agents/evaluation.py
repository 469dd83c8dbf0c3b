"""The evaluation harness: the same seeded episodes for every agent, the same metrics, resumable results.

Episode ``i`` of a run with seed ``S`` resets the env with ``seed = S + i`` (and, on a map folder,
``options={"map_index": i % len(folder)}``), so every agent meets the same map, start pose and
sensor-noise stream; the agent is reset with the same seed. Each episode runs until the env
terminates (coverage or entropy goal) or truncates (its ``max_steps`` budget).

Per episode (the columns of ``episodes.csv``, :data:`COLUMNS`):

- ``final_entropy_bits``: entropy of the reachable region at the end;
- ``entropy_auc``: the area under the region-entropy curve over the step budget, as a fraction of
  the prior entropy times the budget (after an early termination the final value is held to the
  budget, so a fast explorer is not charged for steps it did not need); 0 is best, 1 is no progress;
- ``coverage``: explored fraction of the reachable free cells at the end (held likewise);
- ``t90_steps`` / ``t90_path_m``: steps and path length until coverage first reached 0.9 (empty
  if never);
- ``brier`` and ``log_loss_bits``: the belief against the ground truth (region mean, observed cells
  for the log-loss);
- ``collisions``, ``path_length_m``, ``steps``, ``terminated``, ``wall_time_s`` and
  ``decision_ms`` (mean time of one ``act`` call).

Each finished episode is appended to ``episodes.csv`` (the file is rewritten atomically) with its
curves in ``traces/<agent>/<episode>.npz``; a rerun of the same command skips what is there.
``run.json`` (the settings, :mod:`agents.records`) is written with the first finished episode, so
a run refused before it (bad settings, a model that does not fit the env) leaves the folder as it was.
"""

from __future__ import annotations

import csv
import hashlib
import json
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from PIL import Image
from tqdm import tqdm

import envs  # noqa: F401  (registers the ids)
from agents.base import Agent, RandomAgent, base_env
from agents.files import write_atomic, write_csv_atomic, write_text_atomic
from agents.frontier import FrontierAgent
from agents.infogain import InfoGainAgent
from agents.records import comparable, describe_settings
from agents.sb3 import SB3Agent
from envs.mapfiles import describe_map_source

__all__ = [
    "AGENTS",
    "COLUMNS",
    "SHIPPED_PPO",
    "EpisodeResult",
    "evaluate",
    "make_agent",
    "model_fingerprint",
    "read_episodes",
    "run_episode",
]

#: The trained PPO model shipped with the package (trained on ``exactmap/Explore-v0``).
SHIPPED_PPO = Path(__file__).resolve().parent / "models" / "ppo-explore-v0"

COLUMNS = [
    "agent",
    "env_id",
    "map_name",
    "episode",
    "seed",
    "steps",
    "terminated",
    "final_entropy_bits",
    "entropy_auc",
    "coverage",
    "t90_steps",
    "t90_path_m",
    "path_length_m",
    "brier",
    "log_loss_bits",
    "collisions",
    "wall_time_s",
    "decision_ms",
]

#: Agent name -> factory ``(env, ppo_model_dir) -> Agent``.
AGENTS: dict[str, Callable[[gym.Env, Path], Agent]] = {
    "random": lambda env, _: RandomAgent(env),
    "frontier": lambda env, _: FrontierAgent(env),
    "explore-lite": lambda env, _: FrontierAgent.explore_lite(env),
    "infogain": lambda env, _: InfoGainAgent(env),
    "infogain-exact": lambda env, _: InfoGainAgent(env, method="exact", name="infogain-exact"),
    "ppo": lambda env, model: SB3Agent.load(model, env),
}


def model_fingerprint(run_dir: str | Path) -> str:
    """``sha256:<16 hex digits>`` of a run folder's ``model.zip``: the same model wherever it lies."""
    path = Path(run_dir) / "model.zip"
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: --ppo-model must be a run folder of scripts/train.py")
    return "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def make_agent(name: str, env: gym.Env, ppo_model: str | Path = SHIPPED_PPO) -> Agent:
    """The agent called ``name`` (a key of :data:`AGENTS`) for ``env``."""
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; choose from {sorted(AGENTS)}")
    agent = AGENTS[name](env, Path(ppo_model))
    agent.name = name
    return agent


@dataclass
class EpisodeResult:
    """One episode: its row of ``episodes.csv``, its curves, and the final frame."""

    row: dict[str, Any]
    trace: dict[str, np.ndarray]
    frame: np.ndarray | None


def run_episode(
    env: gym.Env, agent: Agent, seed: int, options: dict | None = None, env_id: str = "", episode: int = 0
) -> EpisodeResult:
    """Run one seeded episode of ``agent`` in ``env`` and measure it (module docstring)."""
    base = base_env(env)
    budget = base.config.max_steps
    agent.reset(seed=seed)
    t_start = time.perf_counter()
    obs, info = env.reset(seed=seed, options=options)
    prior_h = base.prior_region_entropy_bits
    entropy = [info["region_entropy_bits"]]
    coverage = [info["coverage"]]
    path = [info["path_length_m"]]
    xy = [obs["pose"][:2].copy()]
    think = 0.0
    terminated = False
    while True:
        t0 = time.perf_counter()
        action = agent.act(obs, info)
        think += time.perf_counter() - t0
        obs, _, terminated, truncated, info = env.step(action)
        entropy.append(info["region_entropy_bits"])
        coverage.append(info["coverage"])
        path.append(info["path_length_m"])
        xy.append(obs["pose"][:2].copy())
        if terminated or truncated:
            break
    wall = time.perf_counter() - t_start
    steps = info["steps"]
    if not terminated:
        budget = steps  # truncated: by the env at max_steps, or earlier by an outer TimeLimit
    held = np.concatenate([entropy, np.full(budget + 1 - len(entropy), entropy[-1])]) if steps < budget else entropy
    auc = float(np.trapezoid(np.asarray(held, dtype=np.float64)) / (budget * prior_h)) if prior_h > 0 else 0.0
    cov = np.asarray(coverage)
    hit = np.flatnonzero(cov >= 0.9)
    frame = env.render() if getattr(env, "render_mode", None) == "rgb_array" else None
    row = {
        "agent": agent.name,
        "env_id": env_id,
        "map_name": info["map_name"],
        "episode": episode,
        "seed": seed,
        "steps": steps,
        "terminated": bool(terminated),
        "final_entropy_bits": float(info["region_entropy_bits"]),
        "entropy_auc": auc,
        "coverage": float(info["coverage"]),
        "t90_steps": int(hit[0]) if hit.size else None,
        "t90_path_m": float(path[hit[0]]) if hit.size else None,
        "path_length_m": float(info["path_length_m"]),
        "brier": float(info["brier"]),
        "log_loss_bits": float(info["log_loss_bits"]),
        "collisions": int(info["collisions"]),
        "wall_time_s": wall,
        "decision_ms": 1e3 * think / max(steps, 1),
    }
    trace = {
        "region_entropy_bits": np.asarray(entropy),
        "coverage": cov,
        "path_length_m": np.asarray(path),
        "xy_m": np.asarray(xy, dtype=np.float32),
        "prior_entropy_bits": np.float64(prior_h),
    }
    return EpisodeResult(row, trace, frame)


def write_episodes(path: Path, rows: Iterable[dict[str, Any]]) -> None:
    """``episodes.csv`` with :data:`COLUMNS`, written atomically (floats with 6 significant digits)."""
    write_csv_atomic(path, COLUMNS, rows)


def read_episodes(path: str | Path) -> list[dict[str, Any]]:
    """Rows of an ``episodes.csv``: numbers as float/int, empty cells as None."""
    ints = {"episode", "seed", "steps", "collisions", "t90_steps"}
    out = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            row: dict[str, Any] = {}
            for k, v in r.items():
                if k in ("agent", "env_id", "map_name"):
                    row[k] = v
                elif k == "terminated":
                    row[k] = v == "True"
                elif v == "":
                    row[k] = None
                else:
                    row[k] = int(float(v)) if k in ints else float(v)
            out.append(row)
    return out


def evaluate(
    out: str | Path,
    env_id: str = "exactmap/Explore-v0",
    agents: list[str] | None = None,
    episodes: int = 20,
    seed: int = 0,
    map_dir: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    ppo_model: str | Path = SHIPPED_PPO,
    progress: bool = True,
    command: str | None = None,
    map_path: str | None = None,
    log: Callable[[str], None] | None = lambda message: print(message, file=sys.stderr),
) -> list[dict[str, Any]]:
    """Run every agent on the same ``episodes`` seeded episodes; write the results into ``out``.

    :param out: the results folder; a rerun with the same settings continues it.
    :param env_id: a registered id.
    :param agents: names from :data:`AGENTS` (default: random, frontier, infogain, ppo).
    :param episodes: episodes per agent.
    :param seed: episode ``i`` uses seed ``seed + i``.
    :param map_dir: a folder of map images or of ROS map files (sets the env's ``map_dir``;
        episode ``i`` takes map ``i % len(folder)``).
    :param env_kwargs: more settings for ``gymnasium.make``; any of them may hold a map (a
        ``GridMap`` ``map_source``, ``map_path``, ``map_dir``), recorded by its hash (:mod:`agents.records`).
    :param ppo_model: a run folder of ``scripts/train.py`` for the ``ppo`` agent.
    :param map_path: one map file, a ROS ``map_server`` YAML or an image (sets the env's
        ``map_path``; an image needs ``env_kwargs={"map_kwargs": {"pixel_m": ...}}``).
    :param log: where to say which maps are read and how (None: nowhere).
    :return: every row of ``episodes.csv`` (old and new).
    """
    agents = list(agents or ["random", "frontier", "infogain", "ppo"])
    bad = [a for a in agents if a not in AGENTS]
    if bad or not agents or len(set(agents)) != len(agents):
        raise ValueError(f"agents must be distinct names from {sorted(AGENTS)}, got {agents}")
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    kwargs = dict(env_kwargs or {})
    for key, value in (("map_dir", map_dir), ("map_path", map_path)):
        if value is not None:
            kwargs[key] = str(value)
    env = gym.make(env_id, render_mode="rgb_array", **kwargs)  # bad settings fail here, before any file
    run = Path(out)
    settings = {"env_id": env_id, "env_kwargs": describe_settings(kwargs), "seed": seed}
    if "ppo" in agents:  # finished ppo episodes of another model must not be mixed in
        settings["ppo_model"] = model_fingerprint(ppo_model)
    settings_path = run / "run.json"
    saved = json.loads(settings_path.read_text()).get("settings", {}) if settings_path.is_file() else {}
    same = comparable({k: v for k, v in saved.items() if k != "ppo_model"}) == comparable(
        {k: v for k, v in settings.items() if k != "ppo_model"}
    )
    model, saved_model = settings.get("ppo_model"), saved.get("ppo_model")
    if saved and (not same or (model and saved_model and model != saved_model)):
        raise ValueError(f"{run} holds results of other settings {saved}; use another --out or the same settings")
    if saved_model and not model:
        settings["ppo_model"] = saved_model  # keep the record of the model behind earlier ppo rows
    base = base_env(env)
    maps = describe_map_source(base.config, base.folder)
    if log is not None:
        log(f"maps: {maps}")
    record = {"settings": settings, "agents": agents, "episodes": episodes, "command": command, "maps": maps}
    try:  # every agent now, so that one that cannot act in this env fails before any file is written
        built = {name: make_agent(name, env, ppo_model) for name in agents}
    except BaseException:
        env.close()
        raise

    csv_path = run / "episodes.csv"
    rows = read_episodes(csv_path) if csv_path.is_file() else []
    done = {(r["agent"], r["episode"]) for r in rows if (run / "traces" / r["agent"] / f"{r['episode']}.npz").is_file()}
    rows = [r for r in rows if (r["agent"], r["episode"]) in done]
    todo = [(a, i) for a in agents for i in range(episodes) if (a, i) not in done]
    n_maps = len(base.folder) if base.folder is not None else 0
    bar = tqdm(
        total=len(agents) * episodes,
        initial=len(agents) * episodes - len(todo),
        unit="episode",
        desc="evaluating",
        disable=not progress,
        dynamic_ncols=True,
    )
    recorded = False
    try:
        for name, i in todo:
            bar.set_postfix_str(name)
            options = {"map_index": i % n_maps} if n_maps else None
            result = run_episode(env, built[name], seed + i, options, env_id, i)
            if not recorded:  # the settings go in with the first result, never into a folder without one
                run.mkdir(parents=True, exist_ok=True)
                write_text_atomic(settings_path, json.dumps(record, indent=2) + "\n")
                recorded = True
            trace_dir = run / "traces" / name
            trace_dir.mkdir(parents=True, exist_ok=True)
            write_atomic(trace_dir / f"{i}.npz", lambda tmp, t=result.trace: np.savez(tmp, **t))
            if i == 0 and result.frame is not None:
                frame = Image.fromarray(result.frame)
                write_atomic(run / f"final_map_{name}.png", frame.save)
            rows.append(result.row)
            write_episodes(csv_path, rows)
            bar.update(1)
    finally:
        bar.close()
        env.close()
    return rows


def read_trace(out: str | Path, agent: str, episode: int) -> dict[str, np.ndarray]:
    """The curves of one episode (``region_entropy_bits``, ``coverage``, ``path_length_m`` per step)."""
    with np.load(Path(out) / "traces" / agent / f"{episode}.npz", allow_pickle=False) as data:
        return {k: data[k] for k in data.files}
