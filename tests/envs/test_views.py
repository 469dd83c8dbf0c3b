"""The decision-level env exactmap/ExploreViews-v0 (envs.views): checkers, masks, the view-step ledger,
determinism, pickling, bad input, and the agent seeing exactly what the env shows."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import envs
from agents.rl.views_agent import ViewAgent, make_views_model, make_views_vec_env
from envs.navigation.candidates import FEATURES
from envs.views import ExploreViewsEnv

SMALL = {"map_kwargs": {"shape": (32, 32)}, "max_steps": 150}


def first_valid(env: gym.Env) -> int:
    return int(np.flatnonzero(env.unwrapped.action_masks())[0])


def test_ids_are_registered_apart_from_the_base_ids():
    assert envs.VIEW_ENV_IDS == ["exactmap/ExploreViews-v0", "exactmap/ExploreViewsFolder-v0"]
    assert not set(envs.VIEW_ENV_IDS) & set(envs.ENV_IDS)
    env = gym.make("exactmap/ExploreViews-v0")
    assert isinstance(env.unwrapped, ExploreViewsEnv)
    assert env.action_space == gym.spaces.Discrete(16)
    assert env.observation_space["candidates"].shape == (16 * len(FEATURES),)


def test_checkers_pass_without_warnings():
    env = gym.make("exactmap/ExploreViews-v0", render_mode="rgb_array", **SMALL)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
        sb3_check_env(env.unwrapped, warn=True)
    assert [str(w.message) for w in caught] == []


def test_masks_never_expose_a_padded_slot():
    # Many slots: at the start, fewer reachable places than slots (padding); views must promise 60
    # bits, so the map runs out of them before the coverage goal (the spin).
    env = gym.make("exactmap/ExploreViews-v0", n_candidates=24, min_gain_bits=60.0, max_steps=150)
    saw_padding = saw_spin = False
    for seed in range(2):
        obs, _ = env.reset(seed=seed)
        while True:
            mask = env.unwrapped.action_masks()
            cands = env.unwrapped.driver.current
            real = cands.cells[:, 0] >= 0
            assert mask.any()
            if cands.spin:
                saw_spin = True
                assert mask.tolist() == [True] + [False] * 23
            else:
                assert not (mask & ~real).any()
                assert (cands.gains[mask] >= 60.0).all()
            saw_padding |= not real.all()
            table = obs["candidates"].reshape(24, len(FEATURES))
            np.testing.assert_array_equal(table[:, -1], mask.astype(np.float32))
            assert not table[~real & ~mask].any()  # padded rows are zeros
            obs, _, terminated, truncated, _ = env.step(int(np.flatnonzero(mask)[-1]))
            if terminated or truncated:
                break
    assert saw_padding and saw_spin


def test_a_view_step_is_the_low_level_steps_it_drove():
    env = ExploreViewsEnv(**SMALL)
    base = env.base
    driven: list[tuple] = []
    real_step = base.step

    def recording_step(action):
        out = real_step(action)
        driven.append((action, out[1], out[4]["path_length_m"]))
        return out

    base.step = recording_step
    env.reset(seed=5)
    replay = gym.make("exactmap/Explore-v0", **SMALL).unwrapped
    replay.reset(seed=5)
    for _ in range(6):
        driven.clear()
        path0 = base.path_length_m
        _, reward, terminated, truncated, info = env.step(first_valid(env))
        assert info["view_steps"] == len(driven) >= 1
        low = [replay.step(action) for action, _, _ in driven]
        assert [r for _, r, *_ in low] == [r for _, r, _ in driven]
        np.testing.assert_array_equal(replay.grid.prob, base.grid.prob)  # the same final belief
        metres = base.path_length_m - path0
        assert info["view_path_m"] == pytest.approx(metres)
        assert info["base_reward"] == pytest.approx(sum(r for _, r, _ in driven))
        assert reward == pytest.approx(sum(r for _, r, _ in driven) - env.cost_per_m * metres)
        assert info["steps"] == replay.steps
        if terminated or truncated:
            break


def test_an_invalid_slot_is_a_penalised_no_op_that_counts_in_the_budget():
    env = ExploreViewsEnv(n_candidates=24, invalid_penalty=0.3, **SMALL)
    obs, _ = env.reset(seed=1)
    bad = int(np.flatnonzero(~env.action_masks())[0])
    prob = env.base.grid.prob.copy()
    obs2, reward, terminated, truncated, info = env.step(bad)
    assert reward == -0.3 and info["invalid_action"] and info["view_steps"] == 0 and not terminated
    assert env.base.steps == 0
    np.testing.assert_array_equal(env.base.grid.prob, prob)
    for key in obs:
        np.testing.assert_array_equal(obs2[key], obs[key])
    for _ in range(SMALL["max_steps"] - 2):
        assert not env.step(bad)[3]
    assert env.step(bad)[3]  # the 150th invalid choice ends the budget


def test_same_seed_same_episode_and_copies_step_alike():
    a, b = ExploreViewsEnv(**SMALL), ExploreViewsEnv(**SMALL)
    obs_a, _ = a.reset(seed=3)
    obs_b, _ = b.reset(seed=3)
    for _ in range(3):
        slot = first_valid(a)
        out_a, out_b = a.step(slot), b.step(slot)
        for key in obs_a:
            np.testing.assert_array_equal(out_a[0][key], out_b[0][key])
        assert out_a[1] == out_b[1]
    c = pickle.loads(pickle.dumps(a))
    for _ in range(3):
        slot = first_valid(a)
        out_a, out_c = a.step(slot), c.step(slot)
        for key in out_a[0]:
            np.testing.assert_array_equal(out_a[0][key], out_c[0][key])
        assert out_a[1:4] == out_c[1:4]
    a.reset()  # unseeded: continues deterministically from the seeded one
    b.reset()
    np.testing.assert_array_equal(a.base.map.occupied, b.base.map.occupied)


def test_bad_input_is_refused_naming_it():
    env = ExploreViewsEnv(**SMALL)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"slot in \[0, 16\)"):
        env.step(16)
    with pytest.raises(TypeError, match="integer slot"):
        env.step(1.0)
    with pytest.raises(TypeError, match="integer slot"):
        env.step(True)
    with pytest.raises(ValueError, match="base_id must be a registered id"):
        ExploreViewsEnv(base_id="exactmap/Nope-v0")
    with pytest.raises(ValueError, match="mix_with must be a dict with a 'base_id'"):
        ExploreViewsEnv(mix_with={"map_dir": "x"})
    with pytest.raises(ValueError, match="cost_per_m"):
        ExploreViewsEnv(cost_per_m=-1.0)
    with pytest.raises(ValueError, match="overview_size must be at least 8"):
        ExploreViewsEnv(overview_size=4)
    with pytest.raises(TypeError, match="ExploreViewsFolder-v0 needs map_dir"):
        gym.make("exactmap/ExploreViewsFolder-v0")
    with pytest.raises(TypeError, match="max_step"):  # a misspelt base setting: the base env's own refusal
        ExploreViewsEnv(max_step=10)
    with pytest.raises(ValueError, match=r"reward must be one of \['entropy', 'auc'\]"):
        ExploreViewsEnv(reward="coverage")
    with pytest.raises(ValueError, match="auc_scale"):
        ExploreViewsEnv(reward="auc", auc_scale=0.0)


def record_entropies(env: ExploreViewsEnv, info: dict) -> list[float]:
    """The region entropy after the reset (``info``) and after every later low-level step, as the harness sees them."""
    entropy = [info["region_entropy_bits"]]
    step = env.base.step

    def recording(action):
        out = step(action)
        entropy.append(out[4]["region_entropy_bits"])
        return out

    env.base.step = recording
    return entropy


def harness_auc_return(entropy: list[float], budget: int, prior: float, scale: float) -> float:
    """``-scale`` times agents.evaluation.runner's AUC of ``entropy`` held to the budget, plus the reset's constant."""
    held = np.concatenate([entropy, np.full(budget + 1 - len(entropy), entropy[-1])])
    auc = np.trapezoid(held) / (budget * prior)  # agents.evaluation.runner's formula
    return -scale * auc + scale * entropy[0] / (2 * budget * prior)


@pytest.mark.parametrize("ends", ["terminated", "truncated"])
def test_the_auc_reward_sums_to_the_harness_auc(ends):
    """With reward="auc" an episode's return is -auc_scale times the AUC that agents.evaluation.runner
    computes from the low-level region entropies, plus the constant of the reset's entropy; invalid
    no-ops on the way hold the entropy for their step."""
    settings = dict(SMALL, max_steps=400) if ends == "terminated" else {"max_steps": 12}
    env = ExploreViewsEnv(reward="auc", auc_scale=7.0, n_candidates=24, **settings)
    _, info = env.reset(seed=1)  # a seed whose first decision has padded slots
    entropy = record_entropies(env, info)
    total, invalid, done = 0.0, 0, False
    for _ in range(200):
        padded = np.flatnonzero(~env.action_masks())
        if invalid == 0 and padded.size:  # one invalid no-op: the entropy held for one step, and its penalty
            reward = env.step(int(padded[0]))[1]
            entropy.append(entropy[-1])
            total += reward + env.invalid_penalty
            invalid += 1
            continue
        _, reward, terminated, truncated, _ = env.step(first_valid(env))
        total += reward
        if terminated or truncated:
            done = True
            break
    assert done and invalid == 1 and (terminated if ends == "terminated" else truncated and not terminated)
    expected = harness_auc_return(entropy, settings["max_steps"], env.base.prior_region_entropy_bits, 7.0)
    np.testing.assert_allclose(total, expected, rtol=1e-12)


def test_the_tail_return_completes_a_cut_episode_as_if_its_entropy_held():
    env = ExploreViewsEnv(reward="auc", auc_scale=7.0, max_steps=400)
    with pytest.raises(RuntimeError, match="call reset"):
        env.tail_return()
    _, info = env.reset(seed=2)
    entropy = record_entropies(env, info)
    total = sum(env.step(first_valid(env))[1] for _ in range(3))
    assert env.base.steps < 400  # cut short, not ended
    expected = harness_auc_return(entropy, 400, env.base.prior_region_entropy_bits, 7.0)
    np.testing.assert_allclose(total + env.tail_return(), expected, rtol=1e-12)


def test_two_map_sources_alternate_by_seed(dungeon_dir):
    env = ExploreViewsEnv(mix_with={"base_id": "exactmap/ExploreFolder-v0", "map_dir": str(dungeon_dir)})
    obs, _ = env.reset(seed=1)
    assert env.base.map_shape == (240, 320) and env.observation_space.contains(obs)
    env.step(first_valid(env))
    obs, _ = env.reset()
    assert env.base.map_shape == (64, 64) and env.observation_space.contains(obs)
    env.reset(seed=4)
    assert env.base.map_shape == (64, 64)
    # Both sources are named (train.py's "maps:" line), the second with its share.
    first, second = env.describe_maps().split("\n")
    assert first.startswith("the 'rooms' generator")
    assert second.startswith("  and one episode in 2: ") and str(dungeon_dir) in second
    assert ExploreViewsEnv().describe_maps() == first


def test_mix_every_gives_the_second_source_one_reset_in_k(dungeon_dir):
    env = ExploreViewsEnv(
        mix_with={"base_id": "exactmap/ExploreFolder-v0", "map_dir": str(dungeon_dir)}, mix_every=3, max_steps=5
    )
    shapes = []
    for seed in range(6):
        env.reset(seed=seed)
        shapes.append(env.base.map_shape)
    assert shapes == [(64, 64), (64, 64), (240, 320)] * 2
    env.reset(seed=10)
    assert [env.reset()[1] is not None and env.base.map_shape for _ in range(3)] == [(240, 320), (64, 64), (64, 64)]
    # A seed of the first source gives the episode of the plain base id, view for view.
    plain = ExploreViewsEnv(max_steps=5)
    for a, b in zip(env.reset(seed=4), plain.reset(seed=4), strict=True):
        if isinstance(a, dict) and "crop" in a:
            for key in a:
                np.testing.assert_array_equal(a[key], b[key])
    np.testing.assert_array_equal(env.action_masks(), plain.action_masks())
    assert env.step(0)[1] == plain.step(0)[1]
    for bad in (1, 0, -2):
        with pytest.raises(ValueError, match="mix_every must be"):
            ExploreViewsEnv(mix_every=bad)
    with pytest.raises(TypeError, match="mix_every"):
        ExploreViewsEnv(mix_every=2.5)


def test_the_agent_sees_and_does_what_the_env_shows():
    """Same seed: the agent's decisions on the base env are the env's, observation for observation."""
    settings = {"max_steps": 150}
    venv = make_views_vec_env("exactmap/ExploreViews-v0", 1, 0, settings)
    agent = ViewAgent(gym.make("exactmap/Explore-v0", **settings), make_views_model(venv, seed=0, n_steps=8))
    env = ExploreViewsEnv(**settings)
    shown = []
    obs, _ = env.reset(seed=7)
    while True:
        shown.append(obs)
        obs, _, terminated, truncated, _ = env.step(agent.choose_slot(obs, env.action_masks()))
        if terminated or truncated:
            break
    seen = []
    choose = agent.choose_slot
    agent.choose_slot = lambda view_obs, mask: seen.append(view_obs) or choose(view_obs, mask)
    base = agent.env
    agent.reset(seed=7)
    obs, info = base.reset(seed=7)
    while True:
        obs, _, terminated, truncated, info = base.step(agent.act(obs, info))
        if terminated or truncated:
            break
    assert len(seen) == len(shown) > 3
    for a, b in zip(seen, shown):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    assert base.steps == env.base.steps
    np.testing.assert_array_equal(base.grid.prob, env.base.grid.prob)


@pytest.mark.parametrize("base_id", ["exactmap/ExploreKinect-v0", "exactmap/ExploreContinuous-v0"])
def test_other_bases_a_narrow_camera_and_continuous_actions(base_id):
    env = ExploreViewsEnv(base_id=base_id, max_steps=60)
    obs, _ = env.reset(seed=2)
    assert env.base.config.sensor.fov_rad < 6.0 or env.base.config.continuous
    for _ in range(3):
        obs, _, terminated, truncated, info = env.step(first_valid(env))
        assert env.observation_space.contains(obs) and info["view_steps"] >= 1
        if terminated or truncated:
            break
    if not env.driver.full_view:  # a camera's views have headings: the features say where they face
        table = obs["candidates"].reshape(16, len(FEATURES))
        valid = table[:, -1] == 1
        assert np.allclose(table[valid, 5] ** 2 + table[valid, 6] ** 2, 1.0, atol=1e-5)
