"""The 3-D envs' evaluation (``scripts/evaluate.py --env exactmap/Explore3D-v0``): the same seeded
episodes for every agent, measured, tabled and plotted as the 2-D harness does.

Episode ``i`` resets the env with seed ``seed + i`` and the agent with the same seed; it runs
until the env terminates (the coverage goal) or truncates. Each row holds
:data:`agents.rollout.COLUMNS`, measured by :func:`agents.rollout.measure_episode` from the env's
info (the region's entropy, coverage, Brier score and log-loss over voxels); ``episodes.csv``,
the traces and the report (:func:`agents.evaluation.report.write_report`) are the 2-D harness's,
and a rerun into the same folder skips the episodes it holds. Episode 0's final map of each agent
is also written as ``final_map_<agent>.ply`` (a point cloud) and ``final_map_<agent>.html`` (an
interactive view, with the ``html`` extra). The agents are :data:`AGENTS3D`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np

import envs
from agents.common.progress import progress_bar
from agents.evaluation.runner import read_episodes, save_result, write_episodes
from agents.planning.frontier3d import Frontier3DAgent
from agents.planning.infogain3d import InfoGain3DAgent
from agents.registry import SHIPPED_PPO3D, agent_file_name
from agents.rollout import Curves, EpisodeResult, measure_episode
from envs.render3d import write_voxel_html, write_voxel_ply

__all__ = [
    "AGENTS3D",
    "PPO3D_ENV_ID",
    "Random3DAgent",
    "default_agents3d",
    "evaluate3d",
    "make_agent3d",
    "run_episode3d",
]


class Random3DAgent:
    """Uniform random actions from the agent's own seeded generator.

    :param env: a 3-D env (:mod:`envs.explore3d`).
    """

    name = "random"

    def __init__(self, env: gym.Env) -> None:
        self.action_space = env.action_space
        self.rng = np.random.default_rng()

    def reset(self, seed: int | None = None) -> None:
        """Reseed the agent's generator."""
        self.rng = np.random.default_rng(seed)

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any] | None = None) -> Any:
        """A uniformly drawn action."""
        space = self.action_space
        if isinstance(space, gym.spaces.Discrete):
            return int(self.rng.integers(space.n))
        box = space
        return self.rng.uniform(box.low, box.high).astype(np.float32)  # type: ignore[attr-defined]


def _ppo3d(env: gym.Env, ppo_model: str | Path | None = None) -> Any:
    from agents.rl.sb3 import SB3Agent3D  # deferred: the learning stack loads only for this agent

    return SB3Agent3D.load(SHIPPED_PPO3D if ppo_model is None else ppo_model, env)


#: The id the shipped 3-D PPO model was trained on.
PPO3D_ENV_ID = "exactmap/Explore3D-v0"

#: The agents of the 3-D envs: name -> factory ``env -> agent`` (``ppo``: the shipped 3-D model,
#: or the run folder of ``ppo_model``).
AGENTS3D: dict[str, Callable[..., Any]] = {
    "random": Random3DAgent,
    "frontier3d": Frontier3DAgent,
    "infogain3d": InfoGain3DAgent,
    "ppo": _ppo3d,
}


def default_agents3d(env_id: str) -> tuple[str, ...]:
    """The agents a 3-D evaluation runs by default: all of :data:`AGENTS3D`, ``ppo`` only on the id
    its shipped model was trained on (``exactmap/Explore3D-v0``; give another id a model with
    ``ppo_model``, ``--ppo-model``)."""
    return tuple(a for a in AGENTS3D if a != "ppo" or env_id == PPO3D_ENV_ID)


def make_agent3d(name: str, env: gym.Env, ppo_model: str | Path | None = None) -> Any:
    """The 3-D agent ``name`` (:data:`AGENTS3D`) for ``env``; ``ppo`` loads ``ppo_model`` (a run
    folder of ``scripts/train.py`` on a 3-D id; None: the shipped model of ``Explore3D-v0``)."""
    if name not in AGENTS3D:
        raise ValueError(f"agents for the 3-D envs are {sorted(AGENTS3D)}, got {name!r}")
    return _ppo3d(env, ppo_model) if name == "ppo" else AGENTS3D[name](env)


def run_episode3d(env: gym.Env, agent: Any, seed: int, env_id: str = "", episode: int = 0) -> EpisodeResult:
    """One seeded episode of ``agent`` in the 3-D env ``env``, measured (the module's docstring)."""
    base: Any = env.unwrapped
    agent.reset(seed=seed)
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    curves = Curves([info["region_entropy_bits"]], [info["coverage"]], [info["path_length_m"]], 0.0)
    curves.prior_entropy_bits = float(base.prior_region_entropy_bits)
    think = 0.0
    terminated = truncated = False
    while not (terminated or truncated):
        t1 = time.perf_counter()
        action = agent.act(obs, info)
        think += time.perf_counter() - t1
        obs, _, terminated, truncated, info = env.step(action)
        curves.entropy.append(info["region_entropy_bits"])
        curves.coverage.append(info["coverage"])
        curves.path.append(info["path_length_m"])
    wall = time.perf_counter() - t0
    frame = cast(np.ndarray, env.render()) if getattr(env, "render_mode", None) == "rgb_array" else None
    row, trace = measure_episode(curves, info, base.config.max_steps, bool(terminated), wall, think)
    row = {"agent": agent.name, "env_id": env_id, "map_name": base.world.name, "episode": episode, "seed": seed, **row}
    return EpisodeResult(row, trace, frame)


def _save_views(run: Path, name: str, env: gym.Env) -> None:
    """Episode 0's final map as a point cloud (PLY) and, with plotly installed, an HTML view."""
    base: Any = env.unwrapped
    stem = run / f"final_map_{agent_file_name(name)}"
    write_voxel_ply(stem.with_suffix(".ply"), base.grid)
    try:
        write_voxel_html(stem.with_suffix(".html"), base.grid, path_xyz=np.asarray(base.trail),
                         title=f"{name}, episode 0")  # fmt: skip
    except ImportError:
        pass  # the HTML view is the html extra's; the PNG and the PLY are written anyway


def evaluate3d(
    out: str | Path,
    env_id: str = "exactmap/Explore3D-v0",
    agents: tuple[str, ...] | None = None,
    episodes: int = 20,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    progress: bool = True,
    ppo_model: str | Path | None = None,
) -> list[dict[str, Any]]:
    """Evaluate ``agents`` on ``episodes`` seeded episodes of the 3-D env ``env_id`` into ``out``;
    return the rows (the module's docstring); ``ppo_model`` as :func:`make_agent3d` takes it. Bad
    settings are refused before any file is written."""
    if env_id not in envs.ENV3D_IDS:
        raise ValueError(f"env_id must be one of the 3-D ids {envs.ENV3D_IDS}, got {env_id!r}")
    agents = default_agents3d(env_id) if agents is None else tuple(agents)
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    env = gym.make(env_id, render_mode="rgb_array", **(env_kwargs or {}))
    made = {name: make_agent3d(name, env, ppo_model) for name in agents}
    for name, agent in made.items():
        agent.name = name
    run = Path(out)
    csv_path = run / "episodes.csv"
    rows = read_episodes(csv_path) if csv_path.is_file() else []
    done = {(r["agent"], r["episode"]) for r in rows}
    todo = [(a, i) for a in agents for i in range(episodes) if (a, i) not in done]
    run.mkdir(parents=True, exist_ok=True)
    bar = progress_bar(len(agents) * episodes, "evaluating", "episode", len(agents) * episodes - len(todo), progress)
    try:
        for name, i in todo:
            result = run_episode3d(env, made[name], seed + i, env_id, i)
            if i != 0:
                result = EpisodeResult(result.row, result.trace, None)
            else:
                _save_views(run, name, env)
            save_result(run, result)
            rows.append(result.row)
            write_episodes(csv_path, rows)
            bar.update(1)
    finally:
        bar.close()
        env.close()
    order = list(agents)
    return sorted(rows, key=lambda r: (order.index(r["agent"]) if r["agent"] in order else 99, r["episode"]))
