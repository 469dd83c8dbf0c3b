"""Teachers for the view-level policy, and imitation of them: a rollout teacher, and the
lookahead planner's search (:func:`lookahead_values`, ``kind="lookahead"``; the last paragraph).

The information-gain planner's choice is greedy: the candidate with the best ``gain * exp(-c d)``.
The teacher improves on it by one step of policy iteration. At a decision it tries each of the
``top`` best valid slots on copies of the env (``copy.deepcopy``: the belief, the pose, the driver
and the random streams), follows the greedy choice (slot 0) after it for ``horizon`` decisions, and
scores the slot by the mean return of ``rollouts`` such rollouts under ``reward="auc"``: minus
``auc_scale`` times its part of the entropy AUC, the metric ``scripts/evaluate.py`` ranks agents
by. A rollout cut short at the horizon adds the rest of the budget held at its last entropy (the
env's own tail term), so every slot is scored over the same budget.

Rollout ``r`` of every slot draws its readings from one stream seeded by ``(noise_seed, r)``: the
slots are compared on the same sensor noise (common random numbers), and none of it is the noise
the episode itself goes on to draw. (With the episode's own stream, a teacher that acts on its
rollouts picks whichever slot met the luckiest readings: on 10 Explore-v0 episodes it beat the
greedy choice by 12 %, against 6 % with independent noise. One rollout's return varies by 0.3-0.8
between noise draws, as much as the differences between slots, hence the mean over several.)
With ``noise="none"`` the copies read the true ranges instead (:meth:`ism.BeamModel.noiseless`,
through :meth:`envs.ActiveMappingEnv.simulate_with`; the belief is still updated with the env's
sensor model): one deterministic rollout per slot, a quarter of the cost, scores exact for a world
without noise. The episode the teacher drives stays noisy either way.

By the policy-improvement theorem, choosing the best-scored slot does at least as well as the
greedy choice in expectation, as far as the scores are right. The teacher costs ``top x
rollouts`` rollouts per decision, far too slow to act with; the learned agent imitates it.
:func:`collect_teacher_episode` drives one episode, the teacher choosing its first ``decisions``
decisions (where most of what it gains is gained) and the greedy choice the rest, and records the
view observation, the mask and every tried slot's score at each of the teacher's decisions;
:func:`fit_to_teacher` fits a :class:`agents.rl.views_agent.ViewPolicy` to the teacher's soft choice
(``softmax(score / tau)`` over the tried slots) by cross-entropy, and its value head to the best score.

The lookahead teacher (:func:`lookahead_values`) runs the lookahead planner's beam search
(:class:`envs.navigation.lookahead.SequenceSearch`) over the env's own slots at every decision: a
slot's score is the best sequence's that starts with it, as a fraction of the best slot's, and
the teacher goes to the best. It needs no copies of the env and never reads the true map, so it
costs a search per decision; the fit leaves the value head to PPO (its scores are not returns).
"""

from __future__ import annotations

import copy
import multiprocessing
import os
import zipfile
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import gymnasium as gym
import numba
import numpy as np
import torch
from torch.nn import functional as F

import envs  # noqa: F401  (registers the ids)
from agents.common.configs import check_count
from agents.common.files import write_atomic
from agents.common.interrupt import deferred
from agents.common.progress import progress_bar
from agents.rl.config import NOISE_KINDS, TEACHER_KINDS, check_noise
from envs.navigation.candidates import FEATURES
from envs.navigation.lookahead import SequenceSearch

__all__ = [
    "NOISE_KINDS",
    "LOOKAHEAD_TEACHER_DEFAULTS",
    "TEACHER_DEFAULTS",
    "TEACHER_KINDS",
    "check_count",
    "check_noise",
    "check_teacher",
    "collect_teacher_episode",
    "collect_teacher_episodes",
    "fit_to_teacher",
    "gain_over_greedy",
    "lookahead_values",
    "merge_decisions",
    "rollout_values",
    "teacher_seeds",
]

#: The teacher's and the fit's settings and their defaults (docs: view-agent.md).
TEACHER_DEFAULTS: dict[str, Any] = {
    "top": 6,  # slots tried per decision, best utility first
    "horizon": 20,  # greedy decisions after the tried one before the tail is held
    "rollouts": 4,  # rollouts per slot, each on its own noise (shared by the slots)
    "noise": "sampled",  # the rollouts' readings: "sampled" from the env's sensor, or "none" (the true ranges)
    "decisions": 4,  # the teacher's decisions per episode (the first ones); greedy after them
    "tau": 0.25,  # temperature of the soft target, in units of the return (auc_scale x AUC)
    "learning_rate": 1e-3,  # of the fit (PPO's own after it is untouched)
}

#: The lookahead teacher's settings: the search's (:class:`envs.navigation.lookahead.SequenceSearch`,
#: the lookahead planner's defaults), the decisions it makes (every one), and the fit's temperature
#: in its units, a fraction of the best sequence's score.
LOOKAHEAD_TEACHER_DEFAULTS: dict[str, Any] = {
    "depth": 2,
    "branch": 4,
    "beam": 4,
    "budget": 600,
    "decisions": 10**6,
    "tau": 0.05,
    "learning_rate": 1e-3,
}


def check_teacher(kind: Any, name: str = "kind") -> str:
    """``kind`` if it is one of :data:`TEACHER_KINDS`, else a ValueError naming ``name``."""
    if kind not in TEACHER_KINDS:
        raise ValueError(f"{name} must be one of {list(TEACHER_KINDS)}, got {kind!r}")
    return str(kind)


def _check_auc_env(env: gym.Env) -> Any:
    view = env.unwrapped
    if getattr(view, "reward", None) != "auc":
        raise ValueError("the teacher needs a view env made with reward='auc' (its return is the AUC it compares)")
    return view


def _greedy_return(env: gym.Env, horizon: int) -> float:
    """The return of up to ``horizon`` greedy view-steps, plus the held tail if the episode goes on."""
    total = 0.0
    for _ in range(horizon):
        _, reward, terminated, truncated, info = env.step(0)
        total += float(reward)
        if terminated or truncated:
            return total
    view: Any = env.unwrapped  # an envs.views.ExploreViewsEnv
    return total + view.tail_return()


def rollout_values(
    env: gym.Env,
    noise_seed: int | tuple[int, ...] = 0,
    top: int = TEACHER_DEFAULTS["top"],
    horizon: int = TEACHER_DEFAULTS["horizon"],
    rollouts: int = TEACHER_DEFAULTS["rollouts"],
    noise: str = TEACHER_DEFAULTS["noise"],
) -> np.ndarray:
    """The teacher's score of each of the ``top`` first valid slots (NaN for the others); the env is untouched.

    :param env: a view env (``reward="auc"``) after ``reset`` or a ``step`` that did not end the episode.
    :param noise_seed: seeds the readings' streams: rollout ``r`` of every slot uses ``(*noise_seed, r)``.
    :param top: slots tried, in slot order (best utility first).
    :param horizon: greedy view-steps after the tried one.
    :param rollouts: rollouts per slot; the score is their mean return.
    :param noise: ``"sampled"``: the rollouts draw their readings from the env's sensor; ``"none"``:
        every reading is the true range (:meth:`ism.BeamModel.noiseless`, the belief still updated
        with the env's sensor model), so a rollout is deterministic, ``rollouts`` must be 1 and
        ``noise_seed`` is not used.
    """
    view = _check_auc_env(env)
    top, horizon = check_count(top, "top", 1), check_count(horizon, "horizon", 0)
    rollouts = check_count(rollouts, "rollouts", 1)
    check_noise(noise, rollouts)
    entropy = tuple(np.atleast_1d(np.asarray(noise_seed, dtype=np.int64)).tolist())
    values = np.full(view.action_space.n, np.nan)
    for slot in np.flatnonzero(view.action_masks())[:top]:
        returns = []
        for r in range(rollouts):
            trial = copy.deepcopy(env)
            copied: Any = trial.unwrapped  # an envs.views.ExploreViewsEnv
            if noise == "none":
                copied.base.simulate_with(copied.base.config.sim.noiseless())
            else:
                copied.base.np_random = np.random.default_rng([*entropy, r])
            _, reward, terminated, truncated, _ = trial.step(int(slot))
            returns.append(float(reward) + (0.0 if terminated or truncated else _greedy_return(trial, horizon)))
            trial.close()
        values[slot] = float(np.mean(returns))
    return values


def lookahead_values(env: gym.Env, search: SequenceSearch) -> tuple[np.ndarray, int]:
    """The lookahead teacher at the view env's waiting decision: each valid slot's best sequence
    score as a fraction of the best one's (NaN for the slots the search did not expand), and the
    slot it chooses, the first view of its best sequence. The env is untouched.

    The search runs over the env's own slots with the driver's utilities and the information-gain
    planner's filter (views far below the best gain are not expanded), so the teacher chooses among
    what the policy can choose; with ``depth=1`` its choice is the information-gain planner's among them.
    """
    view: Any = env.unwrapped  # an envs.views.ExploreViewsEnv
    driver = view.driver
    cands = driver.decision
    values = np.full(driver.n_candidates, np.nan)
    if cands.spin:
        values[0] = 1.0
        return values, 0
    slots = np.flatnonzero(cands.valid)
    belief = driver.last_belief
    path_m = cands.path_m[slots]
    utility = driver.utilities(cands.gains[slots], path_m)
    found = search.run(driver, belief, cands.cells[slots], cands.headings[slots], utility, path_m)
    values[slots] = found.first_scores / np.nanmax(found.first_scores)
    return values, int(slots[found.first])


def collect_teacher_episode(
    env_id: str,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    top: int = TEACHER_DEFAULTS["top"],
    horizon: int = TEACHER_DEFAULTS["horizon"],
    rollouts: int = TEACHER_DEFAULTS["rollouts"],
    decisions: int = TEACHER_DEFAULTS["decisions"],
    noise: str = TEACHER_DEFAULTS["noise"],
    kind: str = "rollout",
    search: SequenceSearch | None = None,
) -> dict[str, np.ndarray]:
    """One episode of a view id reset with ``seed``, its first ``decisions`` decisions the
    teacher's, the rest greedy. The teacher ``kind`` is ``"rollout"`` (:func:`rollout_values`, noise
    seeded by ``(seed, decision)``, on a view env of ``reward="auc"``; the episode itself draws its
    readings from the env's sensor whatever the rollouts' ``noise``) or ``"lookahead"``
    (:func:`lookahead_values` with ``search``, the lookahead planner's defaults when None; ``top``,
    ``horizon``, ``rollouts`` and ``noise`` are not used).

    Returns arrays with one row per teacher's decision: ``obs/<key>`` (the view observation),
    ``mask`` (valid slots), ``values`` (the scores, NaN where untried), ``action`` (the teacher's
    slot) and ``seed``. A decision with one valid slot (or, for the lookahead, one slot expanded) is
    not recorded: there is nothing to learn from it.
    """
    decisions = check_count(decisions, "decisions", 1)
    check_noise(noise, check_count(rollouts, "rollouts", 1))
    check_teacher(kind)
    search = search if search is not None else SequenceSearch()
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        obs, _ = env.reset(seed=seed)
        view: Any = env.unwrapped  # an envs.views.ExploreViewsEnv
        if kind == "rollout":
            _check_auc_env(env)
        rows: dict[str, list[np.ndarray]] = {f"obs/{key}": [] for key in obs}
        rows.update(mask=[], values=[], action=[])
        done, decision = False, 0
        while not done:
            mask = view.action_masks()
            slot = 0
            if decision < decisions and mask.sum() > 1:
                if kind == "rollout":
                    values = rollout_values(env, (seed, decision), top, horizon, rollouts, noise)
                    slot = int(np.nanargmax(values))
                else:
                    values, slot = lookahead_values(env, search)
                if kind == "lookahead" and np.isfinite(values).sum() < 2:  # one slot expanded: nothing to learn
                    obs, _, terminated, truncated, _ = env.step(slot)
                    done, decision = terminated or truncated, decision + 1
                    continue
                for key, value in obs.items():
                    rows[f"obs/{key}"].append(value)
                rows["mask"].append(mask)
                rows["values"].append(values)
                rows["action"].append(np.asarray(slot, np.int64))
            obs, _, terminated, truncated, _ = env.step(slot)
            done, decision = terminated or truncated, decision + 1
    finally:
        env.close()
    space = env.observation_space
    out = {
        key: np.stack(value) if value else np.zeros((0, *_row_shape(space, key)), _row_dtype(space, key))
        for key, value in rows.items()
    }
    out["seed"] = np.full(len(out["action"]), seed, np.int64)
    return out


def _row_shape(space: Any, key: str) -> tuple[int, ...]:
    if key.startswith("obs/"):
        return tuple(space[key[4:]].shape)
    return () if key == "action" else (space["candidates"].shape[0] // len(FEATURES),)


def _row_dtype(space: Any, key: str) -> Any:
    if key.startswith("obs/"):
        return space[key[4:]].dtype
    return {"mask": bool, "values": np.float64, "action": np.int64}[key]


def merge_decisions(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The decisions of several episodes, concatenated key by key."""
    if not parts:
        raise ValueError("merge_decisions needs at least one episode's decisions")
    return {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}


#: The weight of the value head's squared error in the fit. The returns are tens of units (``auc_scale``
#: times an AUC), so at SB3's usual 0.5 the value's gradient swamps the policy's in the features the
#: two heads share (the fit's policy loss stalled at its start value for 50 epochs).
VALUE_COEF = 0.01


def _soft_targets(values: np.ndarray, tau: float) -> np.ndarray:
    tried = np.isfinite(values)
    shifted = np.where(tried, values - np.nanmax(values, axis=1, keepdims=True), -np.inf)
    weights = np.exp(shifted / tau)
    return weights / weights.sum(axis=1, keepdims=True)


def gain_over_greedy(values: np.ndarray, choice: np.ndarray) -> float:
    """Mean, over decisions, of the teacher's score of ``choice`` less slot 0's (an untried slot,
    slot 0 among them, counts as the worst tried one: the lookahead teacher need not expand the
    greedy slot): what a policy making those choices gains over the greedy one, by the teacher's
    reckoning (return units per decision)."""
    scored = np.where(np.isfinite(values), values, np.nanmin(values, axis=1, keepdims=True))
    return float(np.mean(scored[np.arange(len(choice)), choice] - scored[:, 0]))


def _subset(data: dict[str, np.ndarray], rows: np.ndarray) -> dict[str, np.ndarray]:
    return {key: value[rows] for key, value in data.items()}


def fit_to_teacher(
    model: Any,
    data: dict[str, np.ndarray],
    epochs: int = 100,
    batch_size: int = 64,
    tau: float = TEACHER_DEFAULTS["tau"],
    seed: int = 0,
    holdout: int = 4,
    learning_rate: float = TEACHER_DEFAULTS["learning_rate"],
    on_epoch: Callable[[int, dict[str, float]], None] | None = None,
    value_coef: float = VALUE_COEF,
) -> dict[str, float]:
    """Fit ``model.policy`` (a masked view policy) to the teacher's decisions in ``data``.

    The action head is fitted by cross-entropy to ``softmax(values / tau)`` over the tried slots (an
    untried valid slot has target 0), the value head by squared error to the best value (the
    teacher's estimate of the return to go), with the policy's own optimiser at ``learning_rate``
    (set back to what it was afterwards); ``value_coef`` weighs the value head's error (0 leaves the
    value head to PPO: the lookahead teacher's scores are not returns). The decisions of
    every ``holdout``-th episode (by seed; 0: none) are held out: after each epoch the policy's
    choices there are scored by :func:`gain_over_greedy`, and the weights of the best epoch are
    kept (with nothing held out, the last). Small data is easily learnt by heart here: the
    training decisions' gain keeps rising long after the held-out one has peaked.

    :return: the kept epoch's figures: ``epoch``, ``policy_loss``, ``value_loss``, ``agreement``
        (share of training decisions where the policy's most likely slot is the teacher's),
        ``train_gain`` and ``holdout_gain`` (:func:`gain_over_greedy` of its choices; NaN with
        nothing held out), ``teacher_gain`` (the teacher's own on the held-out decisions) and the
        counts ``decisions`` and ``held_out``.
    """
    n_all = len(data["action"])
    if n_all == 0:
        raise ValueError("fit_to_teacher needs at least one decision")
    if not np.isfinite(tau) or tau <= 0:
        raise ValueError(f"tau must be a positive number, got {tau!r}")
    epochs, holdout = check_count(epochs, "epochs", 1), check_count(holdout, "holdout", 0)
    if not np.isfinite(learning_rate) or learning_rate <= 0:
        raise ValueError(f"learning_rate must be a positive number, got {learning_rate!r}")
    if not np.isfinite(value_coef) or value_coef < 0:
        raise ValueError(f"value_coef must be a number >= 0, got {value_coef!r}")
    seeds = np.unique(data["seed"])
    held = np.isin(data["seed"], seeds[::holdout]) if holdout and len(seeds) >= 2 else np.zeros(n_all, bool)
    train, val = _subset(data, np.flatnonzero(~held)), _subset(data, np.flatnonzero(held))
    policy = model.policy
    targets = torch.as_tensor(_soft_targets(train["values"], tau), dtype=torch.float32)
    best_value = torch.as_tensor(np.nanmax(train["values"], axis=1), dtype=torch.float32)
    obs_keys = [key[4:] for key in data if key.startswith("obs/")]
    rng = np.random.default_rng(seed)
    n = len(train["action"])
    kept: dict[str, float] = {}
    kept_state: dict[str, torch.Tensor] | None = None
    rates = [group["lr"] for group in policy.optimizer.param_groups]
    for group in policy.optimizer.param_groups:
        group["lr"] = learning_rate
    for epoch in range(epochs):
        policy.set_training_mode(True)
        order = rng.permutation(n)
        sums = np.zeros(3)
        for start in range(0, n, batch_size):
            idx = order[start : start + batch_size]
            obs, _ = policy.obs_to_tensor({key: train[f"obs/{key}"][idx] for key in obs_keys})
            dist = policy.get_distribution(obs, action_masks=train["mask"][idx])
            logits = dist.distribution.logits
            log_probs = torch.where(torch.as_tensor(train["mask"][idx]), logits, torch.zeros_like(logits))
            policy_loss = -(targets[idx] * log_probs).sum(dim=1).mean()
            value_loss = F.mse_loss(policy.predict_values(obs).flatten(), best_value[idx])
            loss = policy_loss + value_coef * value_loss
            policy.optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), 0.5)
            policy.optimizer.step()
            agree = (logits.argmax(dim=1).numpy() == train["action"][idx]).sum()
            sums += (policy_loss.item() * len(idx), value_loss.item() * len(idx), agree)
        stats = {
            "epoch": float(epoch + 1),
            "policy_loss": sums[0] / n,
            "value_loss": sums[1] / n,
            "agreement": sums[2] / n,
            "train_gain": gain_over_greedy(train["values"], _choices(policy, train, obs_keys)),
            "holdout_gain": gain_over_greedy(val["values"], _choices(policy, val, obs_keys)) if held.any() else np.nan,
        }
        if on_epoch is not None:
            on_epoch(epoch, stats)
        if not held.any() or not kept or stats["holdout_gain"] > kept["holdout_gain"]:
            kept = stats
            kept_state = copy.deepcopy(policy.state_dict()) if held.any() else None
    for group, rate in zip(policy.optimizer.param_groups, rates, strict=True):
        group["lr"] = rate
    if kept_state is not None:
        policy.load_state_dict(kept_state)
    policy.set_training_mode(False)
    teacher = gain_over_greedy(val["values"], val["action"]) if held.any() else np.nan
    return {**kept, "teacher_gain": teacher, "decisions": float(n_all), "held_out": float(held.sum())}


def _choices(policy: Any, data: dict[str, np.ndarray], obs_keys: list[str]) -> np.ndarray:
    """The policy's most likely valid slot at each decision."""
    if len(data["action"]) == 0:
        return np.zeros(0, np.int64)
    policy.set_training_mode(False)
    with torch.no_grad():
        obs, _ = policy.obs_to_tensor({key: data[f"obs/{key}"] for key in obs_keys})
        logits = policy.get_distribution(obs, action_masks=data["mask"]).distribution.logits
    policy.set_training_mode(True)
    return logits.argmax(dim=1).numpy()


def _collect_worker_init() -> None:
    """A collecting process runs one torch and one numba thread (the workers share the CPUs)."""
    torch.set_num_threads(1)
    numba.set_num_threads(1)


def teacher_seeds(seed: int, episodes: int) -> list[int]:
    """The reset seeds of a run's teacher episodes: ``seed + 100_000 + i``, apart from the
    training envs' (``seed + i``), the evaluation callback's (``seed + 10_000``) and
    ``scripts/evaluate.py``'s default episodes (0, 1, ...)."""
    return [seed + 100_000 + i for i in range(episodes)]


def collect_teacher_episodes(
    folder: str | Path,
    env_id: str,
    seeds: list[int],
    env_kwargs: dict[str, Any] | None = None,
    top: int = TEACHER_DEFAULTS["top"],
    horizon: int = TEACHER_DEFAULTS["horizon"],
    rollouts: int = TEACHER_DEFAULTS["rollouts"],
    decisions: int = TEACHER_DEFAULTS["decisions"],
    noise: str = TEACHER_DEFAULTS["noise"],
    workers: int = 1,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    kind: str = "rollout",
    search: SequenceSearch | None = None,
) -> dict[str, np.ndarray]:
    """The teacher's decisions of one episode per seed (:func:`collect_teacher_episode`, the teacher
    ``kind`` with ``search``), each saved to ``folder/episode_<seed>.npz``
    as it finishes (atomically) and read back from there when present, so an interrupted
    collection continues where it stopped (a file there that is not a teacher episode is set
    aside as ``.damaged``, said to ``log``, and its episode run again). ``workers`` > 1 runs the
    episodes in that many local processes (spawned, one thread each)."""
    workers = check_count(workers, "workers", 1)
    check_noise(noise, check_count(rollouts, "rollouts", 1))
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    path = {seed: out / f"episode_{seed}.npz" for seed in seeds}
    saved = {seed: _read_episode(path[seed], log) for seed in seeds if path[seed].is_file()}
    todo = [seed for seed in seeds if saved.get(seed) is None]
    check_teacher(kind)
    settings = (top, horizon, rollouts, decisions, noise, kind, search)
    bar = progress_bar(len(seeds), "teacher episodes", "episode", len(seeds) - len(todo), progress)

    def save(seed: int, episode: dict[str, Any]) -> None:  # Any: numpy's stubs read a key as allow_pickle
        with deferred():
            write_atomic(path[seed], lambda tmp: np.savez_compressed(tmp, **episode))
        saved[seed] = episode
        bar.update(1)

    try:
        if workers == 1 or len(todo) <= 1:
            for seed in todo:
                save(seed, collect_teacher_episode(env_id, seed, env_kwargs, *settings))
        else:
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(workers, mp_context=context, initializer=_collect_worker_init) as pool:
                futures = {pool.submit(collect_teacher_episode, env_id, s, env_kwargs, *settings): s for s in todo}
                for future in as_completed(futures):
                    save(futures[future], future.result())
    finally:
        bar.close()
    return merge_decisions([episode for seed in seeds if (episode := saved[seed]) is not None])


#: The arrays of a saved teacher episode.
_EPISODE_KEYS = {"obs/crop", "obs/overview", "obs/candidates", "mask", "values", "action", "seed"}


def _read_episode(path: Path, log: Callable[[str], None] | None) -> dict[str, np.ndarray] | None:
    """A saved teacher episode, or None (after setting it aside as ``<name>.damaged``) when it is
    not one: cut short, not an archive, or without the arrays of one, of unequal lengths."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            episode = {key: archive[key] for key in archive.files}
        lengths = {len(value) for value in episode.values()}
        if set(episode) != _EPISODE_KEYS or len(lengths) != 1:
            raise ValueError(f"arrays {sorted(episode)} of lengths {sorted(lengths)}")
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        aside = path.with_name(path.name + ".damaged")
        os.replace(path, aside)
        if log is not None:
            log(f"{path} is not a teacher episode ({type(err).__name__}: {err}); set aside as {aside.name}, run again")
        return None
    return episode
