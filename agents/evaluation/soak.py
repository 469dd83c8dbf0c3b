"""The soak: run an env for a long time and check its invariants at every step (:mod:`envs.invariants`).

Three runs per id, each of ``steps`` env steps (for the vector env, slot steps):

- ``random``: the single env (``gymnasium.make``) under uniform random actions;
- ``planner``: the single env driven by a planning agent (the frontier agent by default); its
  episodes that are truncated while the agent is not ``done`` and its livelock-guard stalls are
  counted too (not violations: a step budget can run out in the middle of exploring);
- ``vector``: the native vector env (``gymnasium.make_vec``) under random actions, every slot
  checked.

At every step: the belief (finite, within the clamps, the observation its float32 copy), the
robot (its disk overlaps no obstacle), the info (documented values finite); every
``check_every`` steps (1,000) the running entropy and region metrics against a full
recomputation (1e-9 relative); at every episode end the ledger (rewards equal the entropy removed
times ``reward_scale`` minus the collision penalties). The resident memory is sampled after a
warm-up (``warmup_steps``: compilation and caches) and every ``rss_every`` steps (10,000).
"""

from __future__ import annotations

import math
import resource
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from agents.registry import make_agent
from envs.core.state import EpisodeState
from envs.core.step import INFO_COLUMNS
from envs.env import ActiveMappingEnv
from envs.invariants import EpisodeLedger, batch_violations, info_violations, running_sum_violations, slot_violations
from envs.vector import ActiveMappingVectorEnv
from ism._checks import check_positive_int

__all__ = ["MODES", "SoakResult", "rss_mb", "soak"]

#: The runs of a soak.
MODES = ("random", "planner", "vector")
#: How many violations a result describes in full (the rest are counted).
FIRST_VIOLATIONS = 5


def rss_mb() -> float:
    """The process's resident memory in MB (``/proc/self/status``; elsewhere the peak from ``getrusage``)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KB on Linux, bytes on macOS
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


@dataclass
class SoakResult:
    """One run of :func:`soak` (what the JSON report holds per id and mode)."""

    env_id: str
    mode: str
    steps: int = 0
    episodes: int = 0
    violations: int = 0
    first_violations: list[str] = field(default_factory=list)
    rss_start_mb: float = math.nan
    rss_end_mb: float = math.nan
    rss_growth_mb: float = math.nan
    rss_samples_mb: list[float] = field(default_factory=list)
    seconds: float = 0.0
    steps_per_s: float = 0.0
    agent: str | None = None
    livelocks: int = 0
    unfinished_episodes: int = 0

    def flag(self, step: int, problems: list[str]) -> None:
        """Count ``problems`` found at ``step`` and keep the first few."""
        for p in problems:
            self.violations += 1
            if len(self.first_violations) < FIRST_VIOLATIONS:
                self.first_violations.append(f"step {step}: {p}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class _Clock:
    """Samples the memory and reports progress."""

    def __init__(self, result: SoakResult, warmup_steps: int, rss_every: int, progress: Callable[[int], None]):
        self.result, self.warmup, self.every, self.progress = result, warmup_steps, rss_every, progress
        self.t0 = time.perf_counter()

    def tick(self, done: int, n: int = 1) -> None:
        r = self.result
        before = done - n
        if before < self.warmup <= done:
            r.rss_start_mb = rss_mb()
            r.rss_samples_mb.append(r.rss_start_mb)
        elif done > self.warmup and (done - self.warmup) // self.every != (before - self.warmup) // self.every:
            r.rss_samples_mb.append(rss_mb())
        self.progress(n)

    def finish(self) -> SoakResult:
        r = self.result
        r.seconds = time.perf_counter() - self.t0
        r.steps_per_s = r.steps / r.seconds if r.seconds > 0 else math.nan
        r.rss_end_mb = rss_mb()
        if math.isnan(r.rss_start_mb):  # shorter than the warm-up
            r.rss_start_mb = r.rss_samples_mb[0] if r.rss_samples_mb else r.rss_end_mb
        r.rss_samples_mb.append(r.rss_end_mb)
        r.rss_growth_mb = r.rss_end_mb - r.rss_start_mb
        return r


def _single_run(
    env: gym.Env, result: SoakResult, steps: int, seed: int, agent_name: str | None, clock: _Clock, check_every: int
) -> None:
    base: ActiveMappingEnv = env.unwrapped  # type: ignore[assignment]
    cfg = base.config
    ledger = EpisodeLedger(cfg.reward_scale, cfg.collision_penalty)
    agent = make_agent(agent_name, env) if agent_name else None
    action_rng = np.random.default_rng(seed)
    env.action_space.seed(seed)
    episode = 0

    def start() -> tuple[dict, dict]:
        nonlocal episode
        if agent is not None:
            agent.reset(seed=seed + episode)
        obs, info = env.reset(seed=seed + episode)
        episode += 1
        result.flag(result.steps, info_violations(info) + slot_violations(state(), 0, cfg.robot_radius_m))
        ledger.start(info["entropy_bits"])
        return obs, info

    def state() -> EpisodeState:
        assert base.state is not None  # reset built it
        return base.state

    obs, info = start()
    for _ in range(steps):
        if agent is not None:
            action = agent.act(obs, info)
        elif cfg.continuous:
            action = action_rng.uniform(-1.0, 1.0, 2).astype(np.float32)
        else:
            action = int(action_rng.integers(3))
        obs, reward, terminated, truncated, info = env.step(action)
        result.steps += 1
        ledger.add(float(reward), info)
        problems = info_violations(info) + slot_violations(state(), 0, cfg.robot_radius_m)
        if result.steps % check_every == 0:
            problems += running_sum_violations(state(), 0, cfg.free_threshold)
        if terminated or truncated:
            problems += ledger.finish(info)
            result.episodes += 1
            if agent is not None:
                result.livelocks += getattr(agent, "livelocks", 0)
                result.unfinished_episodes += int(truncated and not agent.done)
        result.flag(result.steps, problems)
        clock.tick(result.steps)
        if terminated or truncated:
            obs, info = start()


def _slot_info(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Slot ``i``'s info as the single env gives it (Python scalars)."""
    out = {}
    for key in (*INFO_COLUMNS, "map_name"):
        v = info[key][i]
        out[key] = v.item() if isinstance(v, np.generic) else v
    return out


def _vector_run(
    venv: ActiveMappingVectorEnv, result: SoakResult, steps: int, seed: int, clock: _Clock, check_every: int
) -> None:
    cfg = venv.config
    n = venv.num_envs
    ledgers = [EpisodeLedger(cfg.reward_scale, cfg.collision_penalty) for _ in range(n)]
    rng = np.random.default_rng(seed)
    _, info = venv.reset(seed=seed)
    for i in range(n):
        ledgers[i].start(float(info["entropy_bits"][i]))
    calls = math.ceil(steps / n)
    for call in range(calls):
        actions: np.ndarray = (
            rng.uniform(-1.0, 1.0, (n, 2)).astype(np.float32) if cfg.continuous else rng.integers(3, size=n)
        )
        _, rewards, terminated, truncated, info = venv.step(actions)
        result.steps += n
        st = venv.state
        ended = terminated | truncated
        final: dict[str, Any] = info.get("final_info") or {}
        for i in range(n):
            step_info = _slot_info(final, i) if ended[i] else _slot_info(info, i)
            ledgers[i].add(float(rewards[i]), step_info)
            problems = info_violations(step_info)
            if ended[i]:
                problems += ledgers[i].finish(step_info)
                result.episodes += 1
                problems += info_violations(_slot_info(info, i))  # the next episode's first info
                ledgers[i].start(float(info["entropy_bits"][i]))
            if (call + 1) % max(1, check_every // n) == 0:
                problems += running_sum_violations(st, i, cfg.free_threshold)
            result.flag(result.steps, [f"slot {i}: {p}" for p in problems])
        result.flag(result.steps, batch_violations(st, cfg.robot_radius_m))
        clock.tick(result.steps, n)


def soak(
    env_id: str,
    mode: str,
    steps: int,
    seed: int = 0,
    num_envs: int = 16,
    agent: str = "frontier",
    env_kwargs: dict[str, Any] | None = None,
    check_every: int = 1000,
    rss_every: int = 10_000,
    warmup_steps: int = 1000,
    progress: Callable[[int], None] | None = None,
) -> SoakResult:
    """Run ``env_id`` for ``steps`` steps in ``mode`` (module docstring) and report what it found.

    :param env_id: a registered id.
    :param mode: one of :data:`MODES`.
    :param steps: env steps (vector: slot steps, rounded up to whole calls).
    :param seed: episode ``k`` of the single env is reset with ``seed + k``; the vector env with ``seed``.
    :param num_envs: slots of the vector env.
    :param agent: the planner of mode ``"planner"`` (a name of :data:`agents.evaluation.runner.AGENTS`).
    :param env_kwargs: settings for ``gymnasium.make`` / ``make_vec`` (e.g. ``map_dir``).
    :param check_every: steps between full recomputations of the running sums.
    :param rss_every: steps between memory samples.
    :param warmup_steps: steps before the first memory sample (compilation, caches).
    :param progress: called with the number of steps done since its last call (a progress bar).
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    steps = check_positive_int(steps, "steps")
    for name, value in (("check_every", check_every), ("rss_every", rss_every), ("num_envs", num_envs)):
        check_positive_int(value, name)
    kwargs = dict(env_kwargs or {})
    result = SoakResult(env_id, mode, agent=agent if mode == "planner" else None)
    clock = _Clock(result, warmup_steps, rss_every, progress or (lambda n: None))
    if mode == "vector":
        venv = gym.make_vec(env_id, num_envs=num_envs, **kwargs)
        try:
            _vector_run(venv, result, steps, seed, clock, check_every)  # type: ignore[arg-type]
        finally:
            venv.close()
    else:
        env = gym.make(env_id, **kwargs)
        try:
            _single_run(env, result, steps, seed, agent if mode == "planner" else None, clock, check_every)
        finally:
            env.close()
    return clock.finish()
