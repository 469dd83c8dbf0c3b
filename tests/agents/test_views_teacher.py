"""The rollout teacher of the view agent (agents.rl.views_teacher): its values are the returns of the
rollouts it describes, it leaves the env as it was, its episodes are saved and resumed, the fit
learns a choice it is shown, and scripts/train.py runs it before PPO."""

from __future__ import annotations

import copy
import json

import gymnasium as gym
import numpy as np
import pytest
import torch

import envs  # noqa: F401
from agents.rl.training import latest_checkpoint, train
from agents.rl.views_agent import make_views_model, make_views_vec_env
from agents.rl.views_teacher import (
    collect_teacher_episode,
    collect_teacher_episodes,
    fit_to_teacher,
    gain_over_greedy,
    merge_decisions,
    rollout_values,
    teacher_seeds,
)
from tests.agents.test_views_training import FAST, short_run

TINY = {"map_kwargs": {"shape": (32, 32)}, "max_steps": 60, "reward": "auc"}


def views_env(**extra):
    return gym.make("exactmap/ExploreViews-v0", **{**TINY, **extra})


def greedy_rest(env, horizon=None):
    """The return of slot 0 from here, to the end or for ``horizon`` steps and then the held tail."""
    total, n = 0.0, 0
    while horizon is None or n < horizon:
        _, reward, terminated, truncated, info = env.step(0)
        total, n = total + reward, n + 1
        if terminated or truncated:
            return total
    view = env.unwrapped
    budget, prior = view.base.config.max_steps, view.base.prior_region_entropy_bits
    held = (budget - view.base.steps - view.invalid_actions - 0.5) * info["region_entropy_bits"]
    return total - view.auc_scale * held / (budget * prior)


def state_of(env):
    view = env.unwrapped
    return view.base.grid.prob.copy(), view.base.steps, view.driver.decision.valid.copy()


@pytest.mark.parametrize("horizon", [0, 2, 50])
def test_each_value_is_the_mean_return_of_its_slot_then_greedy_and_the_env_is_untouched(horizon):
    env = views_env()
    env.reset(seed=4)
    env.step(0)
    before = state_of(env)
    values = rollout_values(env, (4, 1), top=3, horizon=horizon, rollouts=2)
    after = state_of(env)
    assert all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))
    tried = np.flatnonzero(np.isfinite(values))
    assert list(tried) == list(np.flatnonzero(env.unwrapped.action_masks())[:3])
    for slot in tried:
        returns = []
        for r in range(2):
            trial = copy.deepcopy(env)
            trial.unwrapped.base.np_random = np.random.default_rng([4, 1, r])  # the documented stream
            _, reward, terminated, truncated, _ = trial.step(int(slot))
            returns.append(reward + (0.0 if terminated or truncated else greedy_rest(trial, horizon)))
        assert values[slot] == pytest.approx(np.mean(returns), rel=1e-12, abs=1e-12)


def test_to_the_end_slot_zero_is_worth_the_greedy_episode_return_on_the_same_noise():
    env = views_env()
    env.reset(seed=9)
    value = rollout_values(env, 77, top=1, horizon=1000, rollouts=1)[0]
    fresh = views_env()
    fresh.reset(seed=9)
    fresh.unwrapped.base.np_random = np.random.default_rng([77, 0])
    assert value == pytest.approx(greedy_rest(fresh), rel=1e-12)
    own = views_env()
    own.reset(seed=9)
    assert greedy_rest(own) != pytest.approx(value, rel=1e-9)  # the episode's own noise is not what was scored


def test_noise_free_values_are_the_returns_of_noise_free_copies_and_do_not_depend_on_the_seed():
    env = views_env()
    env.reset(seed=4)
    env.step(0)
    before = state_of(env)
    values = rollout_values(env, (4, 1), top=3, horizon=2, rollouts=1, noise="none")
    assert all(np.array_equal(a, b) for a, b in zip(before, state_of(env), strict=True))
    assert env.unwrapped.base.config.sim == env.unwrapped.base.config.sensor  # the env itself stays noisy
    assert np.array_equal(rollout_values(env, 99, top=3, horizon=2, rollouts=1, noise="none"), values, equal_nan=True)
    sampled = rollout_values(env, (4, 1), top=3, horizon=2, rollouts=1)
    tried = np.flatnonzero(np.isfinite(values))
    assert len(tried) >= 2 and not np.allclose(values[tried], sampled[tried], rtol=1e-9)
    for slot in tried:
        trial = copy.deepcopy(env)
        base = trial.unwrapped.base
        base.simulate_with(base.config.sensor.noiseless())
        _, reward, terminated, truncated, _ = trial.step(int(slot))
        expected = reward + (0.0 if terminated or truncated else greedy_rest(trial, 2))
        assert values[slot] == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_noise_free_rollouts_are_one_per_slot(tmp_path):
    with pytest.raises(ValueError, match="rollouts must be 1"):
        collect_teacher_episodes(tmp_path / "t", "exactmap/ExploreViews-v0", [1], TINY, noise="none")
    assert not (tmp_path / "t").exists()  # refused before the folder is made
    env = views_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="rollouts must be 1"):
        rollout_values(env, rollouts=2, noise="none")
    with pytest.raises(ValueError, match="noise must be one of"):
        rollout_values(env, rollouts=1, noise="gaussian")
    with pytest.raises(ValueError, match="rollouts must be 1"):
        collect_teacher_episode("exactmap/ExploreViews-v0", 5, TINY, rollouts=4, noise="none")


def test_the_teacher_needs_the_auc_reward_and_sane_settings():
    env = views_env(reward="entropy")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="reward='auc'"):
        rollout_values(env)
    env = views_env()
    env.reset(seed=0)
    for kwargs, name in (
        ({"top": 0}, "top"),
        ({"horizon": -1}, "horizon"),
        ({"top": 1.5}, "top"),
        ({"rollouts": 0}, "rollouts"),
    ):
        with pytest.raises(ValueError, match=name):
            rollout_values(env, **kwargs)


def test_an_episode_records_the_teachers_choices_with_their_values(tmp_path):
    decisions = collect_teacher_episode("exactmap/ExploreViews-v0", 5, TINY, top=2, horizon=1, rollouts=1, decisions=3)
    n = len(decisions["action"])
    assert 1 <= n <= 3
    assert decisions["obs/candidates"].shape == (n, 16 * 9) and decisions["mask"].shape == (n, 16)
    assert np.array_equal(decisions["action"], np.nanargmax(decisions["values"], axis=1))
    assert (decisions["mask"].sum(axis=1) > 1).all()  # a forced choice teaches nothing and is left out
    tried = np.isfinite(decisions["values"])
    assert (tried.sum(axis=1) <= 2).all() and not (tried & ~decisions["mask"]).any()
    assert (decisions["seed"] == 5).all()


def test_saved_episodes_are_read_back_not_run_again(tmp_path, monkeypatch):
    seeds = teacher_seeds(0, 2)
    assert seeds == [100_000, 100_001]
    first = collect_teacher_episodes(
        tmp_path, "exactmap/ExploreViews-v0", seeds, TINY, top=2, horizon=1, rollouts=1, decisions=2, progress=False
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode_100000.npz", "episode_100001.npz"]

    def refuse(*args, **kwargs):
        raise AssertionError("a saved episode was run again")

    monkeypatch.setattr("agents.rl.views_teacher.collect_teacher_episode", refuse)
    again = collect_teacher_episodes(
        tmp_path, "exactmap/ExploreViews-v0", seeds, TINY, top=2, horizon=1, rollouts=1, decisions=2, progress=False
    )
    assert first.keys() == again.keys()
    for key in first:
        np.testing.assert_array_equal(first[key], again[key])  # NaN where untried, in both
    with pytest.raises(ValueError, match="workers"):
        collect_teacher_episodes(tmp_path, "exactmap/ExploreViews-v0", seeds, TINY, workers=0)


@pytest.fixture(scope="module")
def leftmost_decisions():
    """Real decisions labelled with values that favour the candidate furthest to the left."""
    decisions = merge_decisions(
        [
            collect_teacher_episode("exactmap/ExploreViews-v0", s, TINY, top=1, horizon=0, rollouts=1, decisions=99)
            for s in range(8)
        ]
    )
    rows = decisions["obs/candidates"].reshape(len(decisions["action"]), 16, 9)
    left = np.where(decisions["mask"], rows[..., 1], -np.inf)
    decisions["values"] = np.where(decisions["mask"], 10.0 * left, np.nan)
    decisions["action"] = np.argmax(left, axis=1)
    return decisions


def fresh_model():
    venv = make_views_vec_env("exactmap/ExploreViews-v0", 1, 0, TINY)
    return make_views_model(venv, seed=0, **FAST)


@pytest.mark.slow
def test_the_fit_learns_a_choice_it_is_shown(leftmost_decisions):
    model = fresh_model()
    start = fit_to_teacher(model, leftmost_decisions, epochs=1, tau=0.05, holdout=0)
    end = fit_to_teacher(model, leftmost_decisions, epochs=150, tau=0.05, holdout=0)
    assert end["agreement"] >= 0.9 > start["agreement"]
    assert end["policy_loss"] < start["policy_loss"]
    assert end["train_gain"] > start["train_gain"] and np.isnan(end["holdout_gain"])
    assert [g["lr"] for g in model.policy.optimizer.param_groups] == [3e-4]  # PPO's rate, as before the fit
    for bad, name in (
        ({"tau": 0.0}, "tau"),
        ({"epochs": 0}, "epochs"),
        ({"holdout": -1}, "holdout"),
        ({"learning_rate": 0.0}, "learning_rate"),
    ):
        with pytest.raises(ValueError, match=name):
            fit_to_teacher(model, leftmost_decisions, **bad)


def test_the_fit_keeps_the_epoch_best_on_the_held_out_episodes(leftmost_decisions):
    model = fresh_model()
    seen = []
    kept = fit_to_teacher(model, leftmost_decisions, epochs=12, tau=0.05, on_epoch=lambda e, s: seen.append(s))
    assert len(seen) == 12 and kept["holdout_gain"] == max(s["holdout_gain"] for s in seen)
    held = np.isin(leftmost_decisions["seed"], [0, 4])  # every 4th of the seeds 0..7
    assert kept["held_out"] == held.sum() > 0
    val = {key: value[held] for key, value in leftmost_decisions.items()}
    obs, _ = model.policy.obs_to_tensor({key[4:]: val[key] for key in val if key.startswith("obs/")})
    with torch.no_grad():
        logits = model.policy.get_distribution(obs, action_masks=val["mask"]).distribution.logits
    assert gain_over_greedy(val["values"], logits.argmax(dim=1).numpy()) == pytest.approx(kept["holdout_gain"])
    assert kept["teacher_gain"] == pytest.approx(gain_over_greedy(val["values"], val["action"]))


def test_gain_over_greedy_counts_an_untried_slot_as_the_worst_tried():
    values = np.array([[1.0, 3.0, np.nan], [2.0, 0.5, np.nan]])
    assert gain_over_greedy(values, np.array([1, 2])) == pytest.approx((2.0 + (0.5 - 2.0)) / 2)
    assert gain_over_greedy(values, np.array([0, 0])) == 0.0
    # The lookahead teacher may leave the greedy slot 0 unexpanded: it counts as the worst tried too.
    lookahead = np.array([[np.nan, 1.0, 0.8], [1.0, 0.9, np.nan]])
    assert gain_over_greedy(lookahead, np.array([1, 0])) == pytest.approx((1.0 - 0.8) / 2)
    assert gain_over_greedy(lookahead, np.array([0, 0])) == 0.0


@pytest.mark.slow
def test_train_fits_to_the_teacher_before_ppo_and_resumes_after_it(tmp_path):
    run = tmp_path / "run"
    common = short_run(TINY, teacher_episodes=2, teacher_epochs=2)
    train(run, total_steps=16, **common)
    config = json.loads((run / "config.json").read_text())
    assert config["teacher"]["episodes"] == 2 and config["teacher"]["epochs"] == 2
    assert sorted(p.name for p in (run / "teacher").iterdir()) == [
        "episode_100000.npz",
        "episode_100001.npz",
        "fit.csv",
        "fit.json",
    ]
    assert (run / "checkpoints" / "model_0_steps.zip").is_file()
    fit = json.loads((run / "teacher" / "fit.json").read_text())
    assert fit["decisions"] >= 1 and 1 <= fit["epoch"] <= 2
    assert config["teacher"]["noise"] == "sampled" and config["teacher"]["rollouts"] == 4
    del config["teacher"]["noise"]  # a run of a release before the setting resumes as sampled
    (run / "config.json").write_text(json.dumps(config))
    train(run, total_steps=32, resume=True, **common)
    assert latest_checkpoint(run)[1] == 32
    with pytest.raises(ValueError, match="config differs"):
        train(run, total_steps=48, resume=True, **{**common, "teacher_episodes": 3})


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"teacher_episodes": 2, "env_kwargs": {**TINY, "reward": "entropy"}}, "reward='auc'"),
        ({"teacher_episodes": 2, "algo": "ppo", "env_id": "exactmap/Explore-v0"}, "maskable-ppo"),
        ({"teacher_episodes": -1}, "teacher_episodes"),
        ({"teacher_episodes": 2, "teacher_workers": 0}, "teacher_workers"),
        ({"teacher_episodes": 2, "teacher_epochs": 0}, "teacher_epochs"),
        ({"teacher_episodes": 2, "teacher_noise": "gaussian"}, "teacher_noise"),
    ],
)
def test_train_refuses_teacher_settings_it_cannot_use(tmp_path, kwargs, message):
    settings = {"env_id": "exactmap/ExploreViews-v0", "algo": "maskable-ppo", "env_kwargs": TINY, **kwargs}
    with pytest.raises(ValueError, match=message):
        train(tmp_path / "run", total_steps=16, progress=False, log=None, **settings)
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_train_py_fits_to_the_teacher_alone_with_zero_steps_and_plots_the_fit(tmp_path, capsys):
    from tests.agents.test_views_training import train_main

    run = tmp_path / "run"
    argv = ["--env", "exactmap/ExploreViews-v0", "--algo", "maskable-ppo", "--env-kwargs", json.dumps(TINY)]
    argv += ["--steps", "0", "--teacher-episodes", "2", "--teacher-epochs", "3", "--out", str(run), "--no-progress"]
    assert train_main([*argv, "--teacher-noise", "none"]) == 0
    teacher = json.loads((run / "config.json").read_text())["teacher"]
    assert teacher["noise"] == "none" and teacher["rollouts"] == 1
    assert (run / "model.zip").is_file() and (run / "checkpoints" / "model_0_steps.zip").is_file()
    assert not (run / "learning_curve.csv").exists()  # no PPO, no evaluations
    fit = (run / "teacher" / "fit.csv").read_text().splitlines()
    assert fit[0].startswith("epoch,") and len(fit) == 4
    assert (run / "teacher" / "fit.png").is_file()
    assert "fit to the teacher:" in capsys.readouterr().out
    with pytest.raises(ValueError, match="total_steps"):
        train(tmp_path / "other", total_steps=0, env_id="exactmap/ExploreViews-v0", algo="maskable-ppo", log=None)


@pytest.mark.parametrize(
    "damage",
    [
        lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]),  # cut short
        lambda p: p.write_text("not an archive"),
        lambda p: np.savez(p, action=np.zeros(3, np.int64)),  # an archive, not of an episode
    ],
    ids=["cut-short", "not-an-archive", "other-arrays"],
)
def test_a_damaged_saved_episode_is_set_aside_and_run_again(tmp_path, damage):
    seeds = [100_000]
    settings = dict(top=2, horizon=1, rollouts=1, decisions=2, progress=False)
    first = collect_teacher_episodes(tmp_path, "exactmap/ExploreViews-v0", seeds, TINY, **settings)
    damage(tmp_path / "episode_100000.npz")
    said = []
    again = collect_teacher_episodes(tmp_path, "exactmap/ExploreViews-v0", seeds, TINY, log=said.append, **settings)
    assert (tmp_path / "episode_100000.npz.damaged").is_file() and (tmp_path / "episode_100000.npz").is_file()
    assert len(said) == 1 and "episode_100000.npz is not a teacher episode" in said[0]
    for key in first:
        np.testing.assert_array_equal(first[key], again[key])


@pytest.mark.slow
def test_workers_collect_the_same_episodes(tmp_path):
    seeds = [100_000, 100_001]
    settings = dict(top=2, horizon=1, rollouts=1, decisions=2, progress=False)
    alone = collect_teacher_episodes(tmp_path / "one", "exactmap/ExploreViews-v0", seeds, TINY, **settings)
    two = collect_teacher_episodes(tmp_path / "two", "exactmap/ExploreViews-v0", seeds, TINY, workers=2, **settings)
    for key in alone:
        np.testing.assert_array_equal(alone[key], two[key])
