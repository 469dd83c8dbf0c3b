"""The view agent's lookahead teacher (agents.rl.views_teacher.lookahead_values): the lookahead
planner's search over the view env's own slots. Its choice is what exhaustive enumeration of the
slots' pairs finds, depth 1 is the information-gain planner's choice among the slots, it leaves the
env as it was, its episodes record what it chose, and scripts/train.py fits to it."""

from __future__ import annotations

import itertools
import json
import math

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from agents.rl.training import latest_checkpoint, train
from agents.rl.views_teacher import collect_teacher_episode, lookahead_values
from envs.navigation.gridplan import dijkstra
from envs.navigation.lookahead import SequenceSearch, scan_into
from tests.agents.test_views_training import short_run

TINY = {"map_kwargs": {"shape": (40, 40)}, "max_steps": 120}


def views_env(**extra):
    return gym.make("exactmap/ExploreViews-v0", **{**TINY, **extra})


def at_a_decision(seed: int, steps: int = 1):
    """A view env after its reset and ``steps`` greedy view-steps, at a decision of several valid slots."""
    env = views_env()
    env.reset(seed=seed)
    for _ in range(steps):
        env.step(0)
    assert env.unwrapped.action_masks().sum() > 2
    return env


def brute_force_first(env) -> tuple[int, float]:
    """The first slot of the best ordered pair of the slots, by enumeration (the search's score)."""
    driver = env.unwrapped.driver
    cands, belief = driver.decision, driver.last_belief
    slots = np.flatnonzero(cands.valid)
    cells, headings, path_m = cands.cells[slots], cands.headings[slots], cands.path_m[slots]
    utility = driver.utilities(cands.gains[slots], path_m)
    root = driver._load(belief).copy()
    np.clip(root.prob, root.p_min, root.p_max, out=root.prob)
    best, first = -math.inf, None
    for i, j in itertools.permutations(range(len(slots)), 2):
        if not np.isfinite(utility[i]):
            continue
        after = root.copy()
        scan_into(driver, after, cells[i], float(headings[i]))
        gain = driver.gains_on(after, cells[j : j + 1])[0][0]
        leg = dijkstra(belief.passable, (int(cells[i, 0]), int(cells[i, 1])))[0][cells[j, 0], cells[j, 1]]
        if not np.isfinite(leg) or gain < driver.min_gain_bits:
            continue
        score = utility[i] + gain * math.exp(-driver.cost_per_m * (path_m[i] + leg * driver.resolution_m))
        if score > best:
            best, first = score, int(slots[i])
    assert first is not None
    return first, best


@pytest.mark.parametrize("seed", [0, 3])
def test_the_choice_is_the_first_view_of_the_best_pair_of_slots(seed):
    env = at_a_decision(seed)
    search = SequenceSearch(depth=2, branch=16, beam=16, budget=10**6)
    values, slot = lookahead_values(env, search)
    first, _ = brute_force_first(env)
    assert slot == first
    assert values[slot] == 1.0 and np.nanmax(values) == 1.0
    valid = env.unwrapped.action_masks()
    assert np.all(np.isnan(values[~valid]))  # only valid slots are scored
    assert np.all(values[np.isfinite(values)] > 0)


def test_depth_one_is_the_information_gain_planners_choice_among_the_slots():
    for seed in (1, 2, 5):
        env = at_a_decision(seed)
        values, slot = lookahead_values(env, SequenceSearch(depth=1))
        driver = env.unwrapped.driver
        cands = driver.decision
        slots = np.flatnonzero(cands.valid)
        utility = driver.utilities(cands.gains[slots], cands.path_m[slots])
        assert slot == slots[int(np.argmax(utility))]
        np.testing.assert_array_equal(values[slots], np.where(np.isfinite(utility), utility, np.nan) / utility.max())


def test_the_env_is_untouched_and_goes_on_as_one_that_was_not_asked():
    asked, alone = at_a_decision(4), at_a_decision(4)
    lookahead_values(asked, SequenceSearch(depth=3, budget=200))
    for _ in range(4):
        (obs_a, r_a, *_), (obs_b, r_b, *_) = asked.step(0), alone.step(0)
        assert r_a == r_b
        for key in obs_a:
            np.testing.assert_array_equal(obs_a[key], obs_b[key])
    np.testing.assert_array_equal(asked.unwrapped.base.grid.prob, alone.unwrapped.base.grid.prob)


def test_an_episode_records_every_decision_it_made_with_several_slots_expanded():
    ep = collect_teacher_episode("exactmap/ExploreViews-v0", 7, TINY, kind="lookahead")
    n = len(ep["action"])
    assert n >= 2 and all(len(value) == n for value in ep.values())
    scored = np.isfinite(ep["values"])
    assert np.all(scored.sum(axis=1) >= 2) and np.all(scored <= ep["mask"])
    assert np.all(ep["values"][np.arange(n), ep["action"]] == 1.0)
    again = collect_teacher_episode("exactmap/ExploreViews-v0", 7, TINY, kind="lookahead")
    for key in ep:
        np.testing.assert_array_equal(ep[key], again[key])  # seeded: the same episode


def test_train_fits_to_the_lookahead_teacher_without_the_auc_reward_and_resumes_ppo_after_it(tmp_path):
    run = tmp_path / "run"
    common = short_run(TINY, teacher_episodes=2, teacher_epochs=2, teacher="lookahead")
    train(run, total_steps=0, **common)
    teacher = json.loads((run / "config.json").read_text())["teacher"]
    assert teacher["kind"] == "lookahead" and teacher["depth"] == 2 and teacher["episodes"] == 2
    assert "noise" not in teacher  # the rollouts' setting: the search has none
    fit = json.loads((run / "teacher" / "fit.json").read_text())
    assert fit["decisions"] >= 2
    # PPO on from the fit: the fit-alone run (steps 0) resumes from its step-0 checkpoint.
    train(run, total_steps=16, resume=True, **common)
    assert latest_checkpoint(run)[1] == 16


@pytest.mark.parametrize(("kwargs", "name"), [({"teacher": "oracle"}, "teacher"), ({"kind": "oracle"}, "kind")])
def test_a_teacher_that_is_not_one_is_refused_by_name(tmp_path, kwargs, name):
    if "teacher" in kwargs:
        with pytest.raises(ValueError, match=name):
            train(tmp_path / "run", total_steps=16, **short_run(TINY, teacher_episodes=2, **kwargs))
        assert not (tmp_path / "run").exists()
    else:
        with pytest.raises(ValueError, match=name):
            collect_teacher_episode("exactmap/ExploreViews-v0", 0, TINY, **kwargs)
