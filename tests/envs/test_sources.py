"""map_sources: several map sources by weight, and maps of several shapes in one native batch."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding
from scipy import stats

import envs
from envs import EgocentricCrop, EgocentricCropVector, EnvConfig, GridMap, save_image_map
from envs.generators import rooms_map
from envs.invariants import batch_violations, running_sum_violations
from envs.sources import MapSources
from tests.envs.test_vector import assert_info_equal, assert_obs_equal

ENV_ID = "exactmap/Explore-v0"
N = 4


@pytest.fixture(scope="module")
def three_sizes(tmp_path_factory) -> str:
    """A folder of plans of three sizes, as images of 10 cm pixels."""
    folder = tmp_path_factory.mktemp("sizes")
    for k, shape in enumerate([(32, 40), (48, 64), (24, 24)]):
        save_image_map(rooms_map(np.random.default_rng(k), shape=shape), folder / f"plan{k}.png")
    return str(folder)


def mixed_sources(folder: str) -> list[dict]:
    """Generators of two shapes and resolutions, and a folder of three sizes."""
    return [
        {"map_source": "rooms", "map_kwargs": {"shape": (40, 56)}},
        {"map_source": "maze", "map_kwargs": {"shape": (30, 30), "resolution_m": 0.15}, "weight": 2},
        {"map_dir": folder, "map_dir_kwargs": {"pixel_m": 0.1, "resolution_m": 0.1, "marker_rgb": None}},
    ]


def test_one_source_equals_the_plain_settings_bit_for_bit():
    """One generator as map_sources: no source is drawn, the maps fill the canvas, nothing differs."""
    plain = gym.make_vec(ENV_ID, num_envs=3, max_steps=10)
    mixed = gym.make_vec(ENV_ID, num_envs=3, max_steps=10, map_sources=[{"map_source": "rooms"}])
    assert plain.single_observation_space == mixed.single_observation_space
    a, b = plain.reset(seed=5), mixed.reset(seed=5)
    assert_obs_equal(a[0], b[0])
    plain.action_space.seed(1)
    for _ in range(25):
        actions = plain.action_space.sample()
        a, b = plain.step(actions), mixed.step(actions)
        assert_obs_equal(a[0], b[0])
        for x, y in zip(a[1:4], b[1:4]):
            assert np.array_equal(x, y)


def test_every_slot_of_a_mixed_batch_equals_a_single_env_across_autoresets(three_sizes):
    settings = {"map_sources": mixed_sources(three_sizes), "max_steps": 15}
    venv = gym.make_vec(ENV_ID, num_envs=N, **settings)
    singles = [gym.make(ENV_ID, **settings) for _ in range(N)]
    obs, info = venv.reset(seed=7)
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=7 + i)
        assert_obs_equal({k: v[i] for k, v in obs.items()}, o)
        assert_info_equal(info, i, inf)
    venv.action_space.seed(2)
    shapes, ends = set(), 0
    for _ in range(60):
        actions = venv.action_space.sample()
        obs, rewards, terminated, truncated, info = venv.step(actions)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(actions[i])
            assert (rewards[i], terminated[i], truncated[i]) == (r, te, tr)
            if te or tr:
                ends += 1
                assert_obs_equal(info["final_obs"][i], o)
                o, inf = env.reset()
            assert_obs_equal({k: v[i] for k, v in obs.items()}, o)
            assert_info_equal(info, i, inf)
            shapes.add(env.unwrapped.map.shape)
        assert not batch_violations(venv.unwrapped.state, 0.15)
    assert ends >= N and len(shapes) >= 3


def _synced_single(batch, gen: np.random.Generator):
    """A single env on the map a slot draws from ``gen`` next (its own map, no canvas), its
    generator left where the slot's is after the draws."""
    grid_map, start, _ = batch.unwrapped.sim.episodes.draw(gen, {})
    env = gym.make(ENV_ID, map_source=grid_map, max_steps=15)
    env.unwrapped.np_random = gen
    obs, _ = env.reset(options={"map": grid_map, "start_pose": start})
    return env, obs


def test_a_slot_of_a_mixed_batch_computes_what_a_single_env_on_its_own_map_computes(three_sizes):
    """Inside the canvas, each slot's belief, rewards and metrics are those of an env made for its
    map alone (that map's shape, origin, resolution; nothing padded), episode after episode."""
    venv = gym.make_vec(ENV_ID, num_envs=N, map_sources=mixed_sources(three_sizes), max_steps=15)
    seed = 21
    singles = [_synced_single(venv, seeding.np_random(seed + i)[0]) for i in range(N)]
    obs, _ = venv.reset(seed=seed)
    venv.action_space.seed(4)
    resolutions = set()

    def check(i: int, single_obs: dict) -> None:
        env = singles[i][0].unwrapped
        frame = venv.get_attr("frame")[i]
        assert (frame.rows, frame.cols) == env.map.shape
        assert np.array_equal(obs["map"][i, 0][frame.window], single_obs["map"][0])
        assert np.array_equal(obs["pose"][i], single_obs["pose"])
        outside = np.ones(obs["map"].shape[2:], bool)
        outside[frame.window] = False
        assert np.all(obs["map"][i, 0][outside] == np.float32(1.0 - 1e-4))
        assert np.array_equal(venv.get_attr("grid")[i].prob, env.grid.prob)
        resolutions.add(env.resolution_m)

    for i in range(N):
        check(i, singles[i][1])
    for _ in range(50):
        actions = venv.action_space.sample()
        obs, rewards, terminated, truncated, info = venv.step(actions)
        for i in range(N):
            env = singles[i][0]
            o, r, te, tr, inf = env.step(actions[i])
            assert (rewards[i], terminated[i], truncated[i]) == (r, te, tr)
            if te or tr:
                assert inf["coverage"] == info["final_info"]["coverage"][i]
                env.close()
                singles[i] = _synced_single(venv, env.unwrapped.np_random)
                o = singles[i][1]
            else:
                assert inf["region_entropy_bits"] == info["region_entropy_bits"][i]
            check(i, o)
    assert resolutions == {0.1, 0.15}


def test_a_folder_of_three_sizes_in_one_batch(three_sizes):
    venv = gym.make_vec(
        ENV_ID,
        num_envs=6,
        max_steps=8,
        map_sources=[{"map_dir": three_sizes, "map_dir_kwargs": {"pixel_m": 0.1, "marker_rgb": None}}],
    )
    assert venv.single_observation_space["map"].shape == (1, 48, 64)
    venv.reset(seed=0)
    venv.action_space.seed(0)
    shapes = set()
    for _ in range(40):
        venv.step(venv.action_space.sample())
        shapes |= {m.shape for m in venv.get_attr("map")}
        assert not batch_violations(venv.unwrapped.state, 0.15)
    assert shapes == {(32, 40), (48, 64), (24, 24)}
    for i in range(6):
        assert not running_sum_violations(venv.unwrapped.state, i, 0.05)


def test_weights_are_respected_over_many_resets():
    sources = MapSources(
        [
            {"map_source": "rooms", "map_kwargs": {"shape": (32, 32)}},
            {"map_source": "maze", "map_kwargs": {"shape": (32, 32)}, "weight": 2.0},
            {"map_source": "hall", "map_kwargs": {"shape": (32, 32)}, "weight": 3.0},
        ]
    )
    assert np.allclose(sources.probabilities, [1 / 6, 2 / 6, 3 / 6])
    rng = np.random.default_rng(0)
    counts = np.bincount([sources.pick(rng)[0] for _ in range(3000)], minlength=3)
    assert stats.chisquare(counts, 3000 * sources.probabilities).pvalue > 1e-3
    # Through the env's resets: the map names say which source each episode came from.
    env = gym.make(ENV_ID, map_sources=sources.specs)
    names = [env.reset(seed=s)[1]["map_name"] for s in range(300)]
    counts = np.array([names.count(n) for n in ("rooms", "maze", "hall")])
    assert counts.sum() == 300
    assert stats.chisquare(counts, 300 * sources.probabilities).pvalue > 1e-3


def test_the_crops_read_each_slot_s_own_map(three_sizes):
    settings = {"map_sources": mixed_sources(three_sizes), "max_steps": 10}
    crop = {"size": 36, "overview": 3, "outside": 0.5}
    venv = EgocentricCropVector(gym.make_vec(ENV_ID, num_envs=N, **settings), **crop)
    singles = [EgocentricCrop(gym.make(ENV_ID, **settings), **crop) for _ in range(N)]
    images, _ = venv.reset(seed=3)
    for i, env in enumerate(singles):
        assert np.array_equal(images[i], env.reset(seed=3 + i)[0])
    venv.action_space.seed(5)
    for _ in range(30):
        actions = venv.action_space.sample()
        images, _, terminated, truncated, info = venv.step(actions)
        for i, env in enumerate(singles):
            image, _, te, tr, _ = env.step(actions[i])
            if te or tr:
                assert np.array_equal(info["final_obs"][i], image)
                image, _ = env.reset()
            assert np.array_equal(images[i], image)
    # And each is the crop of an env made for that map alone: "outside" is shown beyond it, not the canvas.
    base = singles[0].unwrapped
    alone = EgocentricCrop(gym.make(ENV_ID, map_source=base.map), **crop)
    alone.reset(options={"map": base.map, "start_pose": base.pose})
    mixed_obs = base.sim.observation(0)
    own_obs = {"map": mixed_obs["map"][:, base.frame.window[0], base.frame.window[1]], "pose": mixed_obs["pose"]}
    singles[0].clear_trail()
    alone.clear_trail()
    assert np.array_equal(alone.observation(own_obs), singles[0].observation(mixed_obs))


def test_planners_act_on_each_episode_s_own_map(three_sizes):
    from agents.registry import make_agent
    from agents.rollout import run_episode

    env = gym.make(ENV_ID, map_sources=mixed_sources(three_sizes), max_steps=60)
    for name in ("frontier", "infogain"):
        agent = make_agent(name, env)
        shapes = set()
        for seed in range(4):
            result = run_episode(env, agent, seed=seed, render=False)
            assert result.row["collisions"] == 0 and result.row["coverage"] > 0.2
            shapes.add(env.unwrapped.map.shape)
            assert agent.shape == env.unwrapped.map.shape
        assert len(shapes) >= 2


def test_the_ppo_guard_reads_the_episode_s_own_map(three_sizes):
    from agents.rl.sb3 import believed_blocked

    env = gym.make(ENV_ID, map_sources=mixed_sources(three_sizes), max_steps=40)
    rng = np.random.default_rng(0)
    blocked = []
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        base = env.unwrapped
        alone = gym.make(ENV_ID, map_source=base.map)
        alone.reset(options={"map": base.map, "start_pose": base.pose})
        for _ in range(40):
            own = {"map": obs["map"][:, base.frame.window[0], base.frame.window[1]], "pose": obs["pose"]}
            assert believed_blocked(env, obs) == believed_blocked(alone, own)
            blocked.append(believed_blocked(env, obs))
            obs, _, te, tr, _ = env.step(int(rng.integers(3)))
            if te or tr:
                break
    assert any(blocked) and not all(blocked)


def test_the_view_env_takes_map_sources(three_sizes):
    env = gym.make("exactmap/ExploreViews-v0", map_sources=mixed_sources(three_sizes), max_steps=40)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        assert env.observation_space.contains(obs)
        done = False
        while not done:
            valid = np.flatnonzero(env.unwrapped.action_masks())
            obs, _, te, tr, _ = env.step(int(valid[0]))
            done = te or tr


def test_ros_maps_of_two_resolutions_and_origins_mix(tmp_path):
    for k, (res, origin) in enumerate([(0.05, (-2.0, -1.0)), (0.1, (3.0, 4.0))]):
        m = rooms_map(np.random.default_rng(k), shape=(40, 30 + 10 * k), resolution_m=res)
        save_image_map(m, tmp_path / f"m{k}.pgm")
        (tmp_path / f"m{k}.yaml").write_text(
            f"image: m{k}.pgm\nresolution: {res}\norigin: [{origin[0]}, {origin[1]}, 0.0]\n"
            "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
        )
    with pytest.raises(ValueError, match="share one resolution"):
        gym.make(ENV_ID, map_dir=str(tmp_path))
    env = gym.make(ENV_ID, map_sources=[{"map_dir": str(tmp_path)}])
    seen = {}
    for seed in range(12):
        env.reset(seed=seed)
        seen[env.unwrapped.map.name] = (env.unwrapped.grid.resolution_m, env.unwrapped.grid.origin_m)
    assert seen == {"m0": (0.05, (-2.0, -1.0)), "m1": (0.1, (3.0, 4.0))}
    assert env.observation_space["map"].shape == (1, 40, 40)


@pytest.mark.parametrize(
    ("settings", "error", "match"),
    [
        ({"map_sources": []}, ValueError, "at least one source"),
        ({"map_sources": {"map_source": "rooms"}}, TypeError, "list of dicts"),
        ({"map_sources": ["rooms"]}, TypeError, r"map_sources\[0\] must be a dict"),
        ({"map_sources": [{"map_sorce": "rooms"}]}, TypeError, "did you mean 'map_source'"),
        ({"map_sources": [{"weight": 2}]}, ValueError, "must name one source"),
        ({"map_sources": [{"map_source": "rooms", "map_path": "x.yaml"}]}, ValueError, "must name one source"),
        ({"map_sources": [{"map_source": "rooms", "weight": 0}]}, ValueError, r"map_sources\[0\].weight"),
        ({"map_sources": [{"map_source": "rooms", "weight": float("nan")}]}, ValueError, "weight"),
        ({"map_sources": [{"map_source": "cave"}]}, ValueError, r"map_sources\[0\].map_source must be one of"),
        ({"map_sources": [{"map_source": "rooms", "map_kwargs": {"shap": 3}}]}, TypeError, "did you mean 'shape'"),
        ({"map_sources": [{"map_dir": "x", "map_dir_kwargs": {"pad": False}}]}, TypeError, "map_dir_kwargs"),
        ({"map_sources": [{"map_source": "rooms"}], "map_source": "maze"}, ValueError, "replaces the other map"),
        ({"map_dir": "x", "map_dir_kwargs": {"pad": False}}, TypeError, "map_dir_kwargs"),
    ],
)
def test_bad_map_sources_are_refused_by_name(settings, error, match):
    with pytest.raises(error, match=match):
        EnvConfig(**settings)


def test_a_reset_map_must_fit_the_canvas_and_a_refused_reset_changes_nothing():
    env = gym.make(ENV_ID, map_sources=[{"map_source": "rooms", "map_kwargs": {"shape": (32, 32)}}])
    env.reset(seed=0)
    before = env.unwrapped.grid.prob.copy()
    big = GridMap(np.zeros((40, 20), dtype=bool), 0.1)
    with pytest.raises(ValueError, match="fit the canvas"):
        env.reset(options={"map": big})
    assert np.array_equal(env.unwrapped.grid.prob, before)
    small = GridMap(np.zeros((10, 20), dtype=bool), 0.2, (5.0, 5.0))
    obs, _ = env.reset(options={"map": small, "start_pose": (7.0, 6.0, 0.0)})
    assert env.unwrapped.frame == envs.MapFrame(11, 6, 10, 20, (5.0, 5.0), 0.2)
    assert obs["map"].shape == (1, 32, 32)
