"""One seeded episode of an agent in an env, measured: what every evaluation worker runs.

Per episode (the columns of ``episodes.csv``, :data:`COLUMNS`), as :func:`run_episode` measures it:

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

"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, cast

import gymnasium as gym
import numpy as np

from agents.base import Agent
from envs.unwrapped import base_env

__all__ = [
    "CALIBRATION_BINS",
    "COLUMNS",
    "Curves",
    "EpisodeResult",
    "calibration_counts",
    "measure_episode",
    "run_episode",
]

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


#: Bins of the predicted probability in an episode's calibration counts.
CALIBRATION_BINS = 10
#: A cell has moved off the prior when its belief differs from it by more than this.
OFF_PRIOR = 1e-9


def calibration_counts(prob: np.ndarray, truth: np.ndarray, region: np.ndarray, prior: float) -> np.ndarray:
    """An episode's final belief against the truth (:mod:`agents.evaluation.calibration`): float64
    ``(2, 3, CALIBRATION_BINS)``, for the region (0) and outside it (1), per bin of the predicted
    probability, the cells moved off ``prior``, how many are truly occupied, and their predictions' sum."""
    p = np.asarray(prob, dtype=np.float64).ravel()
    t = np.asarray(truth, dtype=bool).ravel()
    inside = np.asarray(region, dtype=bool).ravel()
    moved = np.abs(p - prior) > OFF_PRIOR
    b = np.minimum((p * CALIBRATION_BINS).astype(np.int64), CALIBRATION_BINS - 1)
    out = np.zeros((2, 3, CALIBRATION_BINS))
    for k, where in enumerate((moved & inside, moved & ~inside)):
        out[k, 0] = np.bincount(b[where], minlength=CALIBRATION_BINS)
        out[k, 1] = np.bincount(b[where], weights=t[where].astype(np.float64), minlength=CALIBRATION_BINS)
        out[k, 2] = np.bincount(b[where], weights=p[where], minlength=CALIBRATION_BINS)
    return out


@dataclass
class EpisodeResult:
    """One episode: its row of ``episodes.csv``, its curves, and the final frame."""

    row: dict[str, Any]
    trace: dict[str, np.ndarray]
    frame: np.ndarray | None


def run_episode(
    env: gym.Env,
    agent: Agent,
    seed: int,
    options: dict | None = None,
    env_id: str = "",
    episode: int = 0,
    render: bool = True,
) -> EpisodeResult:
    """Run one seeded episode of ``agent`` in ``env`` and measure it (module docstring); ``render``:
    keep the final frame when the env renders ``rgb_array`` (5 ms of a 150 ms episode here)."""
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
    rgb = render and getattr(env, "render_mode", None) == "rgb_array"
    frame = cast(np.ndarray, env.render()) if rgb else None
    row, trace = measure_episode(Curves(entropy, coverage, path, prior_h), info, budget, bool(terminated), wall, think)
    row = {"agent": agent.name, "env_id": env_id, "map_name": info["map_name"], "episode": episode, "seed": seed, **row}
    trace["xy_m"] = np.asarray(xy, dtype=np.float32)
    assert base.grid is not None  # the episode ran
    trace["calibration"] = calibration_counts(base.grid.prob, base.map.occupied, base.region.region, base.config.prior)
    return EpisodeResult(row, trace, frame)


@dataclass
class Curves:
    """What an episode's measures are computed from: the region's entropy, the coverage and the
    path length after the reset and after every step, and the region's prior entropy."""

    entropy: list[float]
    coverage: list[float]
    path: list[float]
    prior_entropy_bits: float


def measure_episode(
    curves: Curves, info: dict[str, Any], budget: int, terminated: bool, wall_s: float, think_s: float
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The measured columns of an episode's row (:data:`COLUMNS` from ``steps`` on) and its curves,
    from its ``curves`` and last ``info`` (the module's docstring): a single robot's episode and a
    team's (:mod:`agents.team_rollout`) are measured alike."""
    entropy, coverage, path, prior_h = curves.entropy, curves.coverage, curves.path, curves.prior_entropy_bits
    steps = info["steps"]
    if not terminated:
        budget = steps  # truncated: by the env at max_steps, or earlier by an outer TimeLimit
    held = np.concatenate([entropy, np.full(budget + 1 - len(entropy), entropy[-1])]) if steps < budget else entropy
    auc = float(np.trapezoid(np.asarray(held, dtype=np.float64)) / (budget * prior_h)) if prior_h > 0 else 0.0
    cov = np.asarray(coverage)
    hit = np.flatnonzero(cov >= 0.9)
    row = {
        "steps": steps,
        "terminated": terminated,
        "final_entropy_bits": float(info["region_entropy_bits"]),
        "entropy_auc": auc,
        "coverage": float(info["coverage"]),
        "t90_steps": int(hit[0]) if hit.size else None,
        "t90_path_m": float(path[hit[0]]) if hit.size else None,
        "path_length_m": float(info["path_length_m"]),
        "brier": float(info["brier"]),
        "log_loss_bits": float(info["log_loss_bits"]),
        "collisions": int(info["collisions"]),
        "wall_time_s": wall_s,
        "decision_ms": 1e3 * think_s / max(steps, 1),
    }
    trace = {
        "region_entropy_bits": np.asarray(entropy),
        "coverage": cov,
        "path_length_m": np.asarray(path),
        "prior_entropy_bits": np.asarray(prior_h, dtype=np.float64),
    }
    return row, trace
