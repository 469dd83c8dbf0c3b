"""The team env (envs.multi): PettingZoo's own API and seed tests pass in both forms, one robot is the
single env bit for bit, the shared belief is every robot's scan fused in robot order by the exact
update (an oracle replays them), robots never overlap and a blocked robot stays, starts are drawn
apart and reachable or given, and bad input is refused by name with nothing changed."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import envs  # noqa: F401
from envs import GridMap
from envs.multi import TeamEgocentricCrop, TeamEnv, env, parallel_env
from envs.render import HEADER_PX, default_cell_px
from envs.wrappers import ObservationCrop
from ism import OccupancyGrid, update_scan

SMALL = {"max_steps": 60}


def random_actions(team: TeamEnv, rng: np.random.Generator) -> dict:
    return {agent: int(rng.integers(3)) for agent in team.agents}


def corridor_map() -> GridMap:
    """Explore-v0's 64 x 64 cells of 10 cm, solid but for a corridor 1 m wide and 6.2 m long."""
    occupied = np.ones((64, 64), dtype=bool)
    occupied[1:11, 1:63] = False
    return GridMap(occupied, 0.1, name="corridor")


@pytest.mark.filterwarnings("ignore:.*unknown reset option")  # parallel_api_test resets with {"options": 1}
def test_pettingzoo_parallel_api_and_seed_tests_pass():
    parallel_api_test(parallel_env(3, **SMALL), num_cycles=80)
    parallel_seed_test(lambda: parallel_env(2, **SMALL), num_cycles=80)


@pytest.mark.filterwarnings("ignore:.*unknown reset option")
def test_pettingzoo_aec_api_test_passes_on_the_converted_env():
    api_test(env(2, **SMALL), num_cycles=80)


@pytest.mark.parametrize("continuous", [False, True])
def test_one_robot_is_the_single_env_bit_for_bit(continuous):
    team = parallel_env(1, continuous=continuous, max_steps=150)
    single = gym.make("exactmap/Explore-v0", continuous=continuous, max_steps=150).unwrapped
    rng = np.random.default_rng(1)
    for seed in (3, None, 11):
        (obs_t, info_t), (obs_s, info_s) = team.reset(seed=seed), single.reset(seed=seed)
        for key in ("map", "pose"):
            np.testing.assert_array_equal(obs_t["robot_0"][key], obs_s[key])
        assert {k: info_t["robot_0"][k] for k in info_s} == info_s
        while True:
            action = rng.uniform(-1, 1, 2).astype(np.float32) if continuous else int(rng.integers(3))
            obs_t, rew_t, term_t, trunc_t, info_t = team.step({"robot_0": action})
            obs_s, rew_s, term_s, trunc_s, info_s = single.step(action)
            for key in ("map", "pose"):
                np.testing.assert_array_equal(obs_t["robot_0"][key], obs_s[key])
            assert (rew_t["robot_0"], term_t["robot_0"], trunc_t["robot_0"]) == (rew_s, term_s, trunc_s)
            assert {k: info_t["robot_0"][k] for k in info_s} == info_s
            assert info_t["robot_0"]["overlap"] == 0.0
            if term_s or trunc_s:
                assert team.agents == []
                break
        np.testing.assert_array_equal(team.grid.prob, single.grid.prob)


def test_the_shared_belief_is_every_scan_fused_in_robot_order():
    team = parallel_env(3, max_steps=40)
    team.reset(seed=5)
    cfg = team.sim.config
    oracle = OccupancyGrid(team.map.shape, team.map.resolution_m, team.map.origin_m, prior=cfg.prior)
    rng = np.random.default_rng(0)
    # Replay the reset's scans and every step's, robot by robot, through the public update.
    team2 = parallel_env(3, max_steps=40)
    team2.reset(seed=5)
    poses, readings = [team2.poses.copy()], [team2.robot_readings_m.copy()]
    while team2.agents:
        team2.step(random_actions(team2, rng))
        poses.append(team2.poses.copy())
        readings.append(team2.robot_readings_m.copy())
    for pose, reading in zip(poses, readings, strict=True):
        for r in range(3):
            update_scan(oracle, tuple(pose[r]), team2.sim.angles_rad, reading[r], cfg.sensor, cfg.ism)
    np.testing.assert_allclose(team2.grid.prob, oracle.prob, rtol=0, atol=1e-12)
    # What the robots' scans updated, together, is what the belief has observed.
    np.testing.assert_array_equal(team2.observed_by.any(axis=0), team2.sim.state.observed[0])
    del team


def test_robots_never_overlap_and_the_team_sums_its_robots():
    team = parallel_env(4, max_steps=300)
    team.reset(seed=2)
    radius = team.sim.config.robot_radius_m
    rng = np.random.default_rng(4)
    while team.agents:
        _, rewards, _, _, infos = team.step(random_actions(team, rng))
        gaps = np.hypot(*(team.poses[:, None, :2] - team.poses[None, :, :2]).transpose(2, 0, 1))
        assert np.all(gaps[~np.eye(4, dtype=bool)] >= 2.0 * radius - 1e-12)
        info = infos["robot_0"]
        assert info["collisions"] == team.robot_collisions.sum()
        assert math.isclose(info["path_length_m"], team.robot_path_length_m.sum(), rel_tol=1e-12)
        removed = sum(infos[a]["robot_entropy_removed_bits"] for a in infos)
        assert math.isclose(info["entropy_removed_bits"], removed, rel_tol=1e-12, abs_tol=1e-12)
        for agent, reward in rewards.items():
            penalty = team.sim.config.collision_penalty * infos[agent]["collided"]
            assert math.isclose(reward, team.sim.config.reward_scale * removed - penalty, abs_tol=1e-12)
    assert 0.0 < info["overlap"] < 1.0
    assert info["steps"] == 300


def test_individual_rewards_are_each_robots_own_scan():
    team = parallel_env(2, reward="individual", max_steps=30)
    team.reset(seed=8)
    rng = np.random.default_rng(2)
    _, rewards, _, _, infos = team.step(random_actions(team, rng))
    cfg = team.sim.config
    for agent in team.agents:
        own = infos[agent]
        expected = cfg.reward_scale * own["robot_entropy_removed_bits"] - cfg.collision_penalty * own["collided"]
        assert rewards[agent] == pytest.approx(expected, abs=1e-15)
    assert rewards["robot_0"] != rewards["robot_1"]


def test_a_robot_blocked_by_a_teammate_stays_and_counts_a_collision():
    team = parallel_env(2, max_steps=20)
    corridor = corridor_map()
    # Face to face in the corridor, half a step more than a body apart: robot 0's step forward
    # would bring them into contact.
    radius = team.sim.config.robot_radius_m
    step = team.sim.config.step_m
    gap = 2.0 * radius + 0.5 * step  # the next forward step would overlap them
    starts = [(2.0, 0.6, 0.0), (2.0 + gap, 0.6, math.pi)]
    team.reset(seed=0, options={"map": corridor, "start_poses": starts})
    _, _, _, _, infos = team.step({"robot_0": 0, "robot_1": 1})  # 0 forward, 1 turns
    assert tuple(team.poses[0]) == starts[0]  # stayed, heading too
    assert infos["robot_0"]["collided"] and infos["robot_0"]["blocked_by_teammate"]
    assert infos["robot_0"]["robot_collisions"] == 1
    assert not infos["robot_1"]["collided"] and team.poses[1, 2] != math.pi
    assert team.robot_path_length_m[0] == 0.0
    # Once robot 1 has turned round (six turns of 30 degrees) and driven off, robot 0's step is free.
    for turn in (1, 2, 1, 2, 1):
        team.step({"robot_0": turn, "robot_1": 1})
    team.step({"robot_0": 2, "robot_1": 0})
    _, _, _, _, infos = team.step({"robot_0": 0, "robot_1": 0})
    assert not infos["robot_0"]["collided"] and team.robot_path_length_m[0] == pytest.approx(step)


def test_drawn_starts_are_distinct_reachable_and_a_body_apart():
    for seed in range(5):
        team = parallel_env(4)
        team.reset(seed=seed)
        radius = team.sim.config.robot_radius_m
        xy = team.poses[:, :2]
        gaps = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))[~np.eye(4, dtype=bool)]
        assert gaps.min() >= 4.0 * radius - 1e-9
        reached = team.sim.state.regions[0].lattice[1::2, 1::2]
        for x, y in xy[1:]:
            row, col = (
                int((y - team.map.origin_m[1]) / team.map.resolution_m),
                int((x - team.map.origin_m[0]) / team.map.resolution_m),
            )
            assert reached[row, col]


def test_given_starts_are_used_and_bad_ones_refused_with_nothing_changed():
    team = parallel_env(2)
    corridor = corridor_map()
    good = [(1.0, 0.6, 0.0), (4.0, 0.6, math.pi)]
    team.reset(seed=1, options={"map": corridor, "start_poses": good})
    np.testing.assert_array_equal(team.poses, np.array(good))
    before = (team.poses.copy(), team.grid.prob.copy(), team.sim.generator(0).bit_generator.state)
    bad = {
        "overlaps robot 0": [(1.0, 0.6, 0.0), (1.1, 0.6, 0.0)],
        "into an obstacle": [(1.0, 0.6, 0.0), (4.0, 0.05, 0.0)],
        "one start per robot": [(1.0, 0.6, 0.0)],
    }
    for message, starts in bad.items():
        with pytest.raises(ValueError, match=message):
            team.reset(options={"map": corridor, "start_poses": starts})
        np.testing.assert_array_equal(team.poses, before[0])
        np.testing.assert_array_equal(team.grid.prob, before[1])
        assert team.sim.generator(0).bit_generator.state == before[2]
    walled = corridor.occupied.copy()
    walled[:, 30] = True  # a wall across: the far end cannot be reached
    split = GridMap(walled, 0.1, name="split")
    with pytest.raises(ValueError, match="cannot be reached from robot 0"):
        team.reset(options={"map": split, "start_poses": good})


def test_more_robots_than_the_map_holds_are_refused_at_reset_with_nothing_changed():
    team = parallel_env(30)
    with pytest.raises(ValueError, match="n_robots=30 do not fit map 'corridor'"):
        team.reset(seed=0, options={"map": corridor_map()})
    assert team.agents == [] and team.grid is None


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"n_robots": 0}, "n_robots"), ({"n_robots": 2.5}, "n_robots"), ({"reward": "greedy"}, "reward")],
)
def test_bad_settings_are_refused_by_name(kwargs, message):
    with pytest.raises((ValueError, TypeError), match=message):
        TeamEnv(**kwargs)


def test_bad_actions_are_refused_before_any_robot_moves():
    team = parallel_env(2, max_steps=5)
    with pytest.raises(RuntimeError, match="reset"):
        team.step({"robot_0": 0, "robot_1": 0})
    team.reset(seed=0)
    poses, steps = team.poses.copy(), team.sim.state.steps[0]
    for actions, message in [
        ({"robot_0": 0}, "missing \\['robot_1'\\]"),
        ({"robot_0": 0, "robot_1": 0, "robot_2": 0}, "agent must be one of"),
        ({"robot_0": 0, "robot_1": 3}, "actions\\['robot_1'\\] must be 0"),
        ({"robot_0": 0, "robot_1": 1.5}, "must be an integer"),
        ([0, 1], "must be a dict"),
    ]:
        with pytest.raises((ValueError, TypeError), match=message):
            team.step(actions)
        np.testing.assert_array_equal(team.poses, poses)
        assert team.sim.state.steps[0] == steps
    while team.agents:
        team.step({a: 1 for a in team.agents})
    with pytest.raises(RuntimeError, match="episode is over"):
        team.step({"robot_0": 1, "robot_1": 1})


def test_unknown_reset_options_are_named_in_a_warning():
    team = parallel_env(2)
    with pytest.warns(UserWarning, match="ignoring unknown reset option\\(s\\) \\['start_pose'\\]"):
        team.reset(seed=0, options={"start_pose": (1.0, 1.0)})


def test_seeded_runs_are_reproducible():
    runs = []
    for _ in range(2):
        team = parallel_env(3, max_steps=50)
        team.reset(seed=9)
        rng = np.random.default_rng(3)
        while team.agents:
            team.step(random_actions(team, rng))
        runs.append((team.poses.copy(), team.grid.prob.copy()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def run_to_end(team: TeamEnv, seed: int, actions_seed: int = 0) -> dict:
    obs, _ = team.reset(seed=seed)
    rng = np.random.default_rng(actions_seed)
    while team.agents:
        obs, *_ = team.step(random_actions(team, rng))
    return obs


def test_own_maps_in_unlimited_range_are_the_shared_map_in_each_robots_order():
    team = parallel_env(3, comm_range_m=math.inf, max_steps=60)
    obs = run_to_end(team, seed=4)
    # Robot 0 fuses its own scan first, then robot 1's and 2's: the shared map's order.
    np.testing.assert_allclose(team.own_grids[0].prob, team.grid.prob, rtol=0, atol=1e-12)
    assert np.all(team.heard == len(team.scan_logs[0])) and len(team.scan_logs[0]) == 61
    assert np.all(obs["robot_1"]["teammates_known"] == 1.0)
    np.testing.assert_array_equal(obs["robot_2"]["map"][0], team.own_grids[2].prob.astype(np.float32))
    # Any other order: the same scans, fused as robot 1 heard them, replayed through update_scan.
    cfg, angles = team.sim.config, team.sim.angles_rad
    oracle = OccupancyGrid(team.map.shape, team.map.resolution_m, team.map.origin_m, prior=cfg.prior)
    for t in range(61):
        for q in (1, 0, 2):
            pose, readings = team.scan_logs[q][t]
            update_scan(oracle, pose, angles, readings, cfg.sensor, cfg.ism)
    np.testing.assert_allclose(team.own_grids[1].prob, oracle.prob, rtol=0, atol=1e-12)


def test_own_maps_hold_only_the_scans_of_teammates_met_and_poses_as_last_seen():
    team = parallel_env(3, comm_range_m=1.0, max_steps=80)
    obs = run_to_end(team, seed=0)
    gaps = np.hypot(*(team.poses[:, None, :2] - team.poses[None, :, :2]).transpose(2, 0, 1))
    steps = team.sim.state.steps[0]
    for r in range(3):
        assert team.heard[r, r] == len(team.scan_logs[r])
        others = [q for q in range(3) if q != r]
        for j, q in enumerate(others):
            met = team.met[r, q]
            assert (gaps[r, q] <= 1.0) == (met == steps) == (obs[f"robot_{r}"]["teammates_known"][j] == 1.0)
            # What r has of q: q's scans up to their last meeting (one a step, and the reset's).
            assert team.heard[r, q] == (0 if met < 0 else met + 1)
            if met < 0:
                assert np.all(obs[f"robot_{r}"]["teammates"][j] == 0.0)
    # Out of range all along: each map is its robot's own scans alone.
    never = parallel_env(2, comm_range_m=0.0, max_steps=30)
    run_to_end(never, seed=3)
    cfg, angles = never.sim.config, never.sim.angles_rad
    for r in range(2):
        alone = OccupancyGrid(never.map.shape, never.map.resolution_m, never.map.origin_m, prior=cfg.prior)
        for pose, readings in never.scan_logs[r]:
            update_scan(alone, pose, angles, readings, cfg.sensor, cfg.ism)
        np.testing.assert_array_equal(never.own_grids[r].prob, alone.prob)
    assert never.heard[0, 1] == never.heard[1, 0] == 0


@pytest.mark.filterwarnings("ignore:.*unknown reset option")
def test_pettingzoo_parallel_api_test_passes_with_own_maps():
    parallel_api_test(parallel_env(3, comm_range_m=1.5, **SMALL), num_cycles=80)


@pytest.mark.parametrize("bad", [-1.0, math.nan, "far", -math.inf])
def test_a_comm_range_that_is_not_one_is_refused_by_name(bad):
    with pytest.raises((ValueError, TypeError), match="comm_range_m"):
        TeamEnv(comm_range_m=bad)


@pytest.mark.parametrize("overview", [0, 4])
def test_the_crop_per_robot_is_the_single_envs_crop_for_one_robot(overview):
    team = TeamEgocentricCrop(parallel_env(1, max_steps=40), size=36, overview=overview)
    single = envs.EgocentricCrop(gym.make("exactmap/Explore-v0", max_steps=40), size=36, overview=overview)
    crops_t, _ = team.reset(seed=6)
    crop_s, _ = single.reset(seed=6)
    np.testing.assert_array_equal(crops_t["robot_0"], crop_s)
    rng = np.random.default_rng(5)
    for _ in range(40):
        action = int(rng.integers(3))
        crops_t, *_ = team.step({"robot_0": action})
        crop_s, *_ = single.step(action)
        np.testing.assert_array_equal(crops_t["robot_0"], crop_s)


def test_an_agents_own_crop_on_a_robots_seat_is_the_wrapped_teams_crop():
    # SB3Agent crops for itself (envs.wrappers.ObservationCrop): on each robot's seat, the team wrapper's crop
    raw = parallel_env(2, **SMALL)
    team = TeamEgocentricCrop(parallel_env(2, **SMALL), size=36, overview=2)
    own = {a: ObservationCrop(raw.seat(a), size=36, overview=2) for a in raw.possible_agents}
    obs, _ = raw.reset(seed=3)
    crops, _ = team.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(30):
        for agent in raw.possible_agents:
            np.testing.assert_array_equal(own[agent].observation(obs[agent]), crops[agent])
        actions = {agent: int(rng.integers(3)) for agent in raw.possible_agents}
        obs, *_ = raw.step(actions)
        crops, *_ = team.step(actions)


def test_each_robot_gets_its_own_crop_and_trail_and_the_wrapped_env_passes_the_api_test():
    team = TeamEgocentricCrop(parallel_env(2, comm_range_m=0.0, **SMALL), size=36, keep_pose=True)
    obs, _ = team.reset(seed=1)
    assert set(obs["robot_0"]) == {"image", "pose", "teammates", "teammates_known"}
    assert team.observation_space("robot_1").contains(obs["robot_1"])
    assert not np.array_equal(obs["robot_0"]["image"], obs["robot_1"]["image"])
    for _ in range(5):
        obs, *_ = team.step({"robot_0": 0, "robot_1": 0})
    assert team.observation_space("robot_0") is team.observation_space("robot_0")
    with pytest.raises(ValueError, match="agent must be one of"):
        team.observation_space("robot_7")
    with pytest.raises(TypeError, match="TeamEnv"):
        TeamEgocentricCrop(gym.make("exactmap/Explore-v0"))
    with pytest.warns(UserWarning, match="unknown reset option"):
        parallel_api_test(TeamEgocentricCrop(parallel_env(2, **SMALL), size=36), num_cycles=40)


def test_a_team_frame_draws_every_robot_on_the_shared_belief():
    single = gym.make("exactmap/Explore-v0", render_mode="rgb_array").unwrapped
    alone = parallel_env(1, render_mode="rgb_array")
    with pytest.raises(RuntimeError, match="reset"):
        alone.render()
    single.reset(seed=2)
    alone.reset(seed=2)
    for _ in range(5):
        single.step(0)
        alone.step({"robot_0": 0})
    frame, mine = single.render(), alone.render()
    # One robot: the single env's panels, pixel for pixel; only the caption below them differs.
    panels = HEADER_PX + single.map_shape[0] * default_cell_px(single.map_shape)
    assert frame.shape == mine.shape
    np.testing.assert_array_equal(frame[:panels], mine[:panels])
    team = parallel_env(3, render_mode="rgb_array")
    team.reset(seed=2)
    team.step({a: 0 for a in team.agents})
    three = team.render()
    assert three.shape == frame.shape and three.dtype == np.uint8
    assert len(team.trails[2]) == 2
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env(2, render_mode="video")


def test_the_overlap_is_the_fraction_of_observed_region_cells_more_than_one_robot_saw():
    team = parallel_env(3, max_steps=120)
    team.reset(seed=7)
    rng = np.random.default_rng(1)
    overlaps = []
    while team.agents:
        _, _, _, _, infos = team.step(random_actions(team, rng))
        seen = team.observed_by[:, team.sim.state.region[0]].sum(axis=0)  # brute force, every step
        expected = np.count_nonzero(seen > 1) / np.count_nonzero(seen)
        assert infos["robot_2"]["overlap"] == pytest.approx(expected, abs=1e-15)
        overlaps.append(expected)
    assert 0.0 < overlaps[-1] < 1.0


def test_a_team_of_a_registered_id_takes_its_settings_and_its_checks(tmp_path):
    from PIL import Image

    from envs.multi import team_of

    plan = np.full((80, 80), 255, dtype=np.uint8)
    plan[[0, -1], :] = plan[:, [0, -1]] = 0
    for name in ("a.png", "b.png"):
        Image.fromarray(plan).save(tmp_path / name)
    team = team_of("exactmap/ExploreFolder-v0", 2, map_dir=str(tmp_path))
    single = gym.make("exactmap/ExploreFolder-v0", map_dir=str(tmp_path)).unwrapped
    assert team.config == single.config  # the id's budget and 4 m lidar, the folder's maps
    team.reset(seed=0)
    with pytest.raises(TypeError, match="map_dir"):
        team_of("exactmap/ExploreFolder-v0", 2)
    with pytest.raises(ValueError, match="single env"):
        team_of("exactmap/ExploreViews-v0", 2)
