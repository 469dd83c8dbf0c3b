"""``vec="subproc"``: SB3's SubprocVecEnv of single envs, one process each, gives the episodes of
the DummyVecEnv, for the cropped envs of ppo and dqn and for the view env of maskable-ppo (whose
masks MaskablePPO reads across the processes); train() runs on it."""

from __future__ import annotations

import numpy as np
import pytest
from sb3_contrib.common.maskable.utils import get_action_masks

from agents.rl.sb3 import make_training_vec_env
from agents.rl.training import train
from agents.rl.views_agent import make_views_vec_env
from tests.agents.test_views_training import short_run

SHORT = {"max_steps": 30}
TINY_VIEWS = {"map_kwargs": {"shape": (32, 32)}, "max_steps": 60}


def assert_same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    else:
        np.testing.assert_array_equal(a, b)


@pytest.mark.slow
def test_subproc_crop_envs_give_the_dummy_episodes():
    made = [
        make_training_vec_env("exactmap/Explore-v0", 2, seed=5, env_kwargs=SHORT, vec=v) for v in ("dummy", "subproc")
    ]
    try:
        assert_same(made[0].reset(), made[1].reset())
        rng = np.random.default_rng(0)
        dones = 0
        for _ in range(70):
            actions = rng.integers(0, 3, size=2)
            (oa, ra, da, _), (ob, rb, db, _) = (venv.step(actions) for venv in made)
            assert_same(oa, ob)
            np.testing.assert_array_equal(ra, rb.astype(ra.dtype))  # DummyVecEnv keeps float32 rewards
            np.testing.assert_array_equal(da, db)
            dones += int(da.sum())
        assert dones >= 2  # through autoresets
    finally:
        for venv in made:
            venv.close()


@pytest.mark.slow
def test_subproc_view_envs_give_the_dummy_episodes_and_masks():
    made = [
        make_views_vec_env("exactmap/ExploreViews-v0", 2, seed=1, env_kwargs=TINY_VIEWS, subproc=s)
        for s in (False, True)
    ]
    try:
        assert_same(made[0].reset(), made[1].reset())
        for _ in range(12):
            masks = [get_action_masks(venv) for venv in made]
            np.testing.assert_array_equal(masks[0], masks[1])
            actions = np.array([int(np.flatnonzero(row)[-1]) for row in masks[0]])
            (oa, ra, da, _), (ob, rb, db, _) = (venv.step(actions) for venv in made)
            assert_same(oa, ob)
            np.testing.assert_array_equal(ra, rb.astype(ra.dtype))  # DummyVecEnv keeps float32 rewards
            np.testing.assert_array_equal(da, db)
    finally:
        for venv in made:
            venv.close()


@pytest.mark.slow
def test_train_runs_the_view_agent_on_processes(tmp_path):
    import json

    run = tmp_path / "run"
    train(run, total_steps=16, vec="subproc", **short_run(TINY_VIEWS))
    assert json.loads((run / "config.json").read_text())["vec"] == "subproc"
    assert (run / "model.zip").is_file()


@pytest.mark.slow
def test_the_benchmarks_view_figure_steps_both_ways():
    from agents.benchmark.views import time_view_decisions

    for n_envs, subproc in ((1, False), (2, True)):
        rate = time_view_decisions(n_envs, subproc, 4, "exactmap/ExploreViews-v0")
        assert np.isfinite(rate) and rate > 0
