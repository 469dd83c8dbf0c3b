"""The team planners (agents.planning.team): one robot plans as the single planner does, step for
step; a coordinated planner discounts what its teammates' goals will cover; a teammate is kept
clear of in planning but not remembered as a wall."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from agents.planning.frontier import FrontierAgent
from agents.planning.infogain import InfoGainAgent
from agents.planning.team import (
    TEAM_PLANNERS,
    CoordinatedFrontierAgent,
    CoordinatedInfoGainAgent,
    TeamPlanner,
    make_team_planner,
)
from envs import GridMap
from envs.multi import parallel_env
from envs.navigation.driver import Goal
from envs.unwrapped import base_env

TWO_ROOMS = np.ones((64, 64), dtype=bool)
TWO_ROOMS[2:30, 2:20] = False
TWO_ROOMS[2:30, 44:62] = False
TWO_ROOMS[14:20, 20:44] = False  # a corridor 0.6 m wide: room for one body, not two


@pytest.mark.parametrize(("name", "single"), [("frontier", FrontierAgent), ("infogain", InfoGainAgent)])
def test_one_robot_plans_as_the_single_planner_step_for_step(name, single):
    team = parallel_env(1, max_steps=120)
    planner = make_team_planner(name, team)
    env = gym.make("exactmap/Explore-v0", max_steps=120).unwrapped
    alone = single(env)
    obs_t, infos = team.reset(seed=3)
    obs_s, info = env.reset(seed=3)
    planner.reset(seed=3)
    alone.reset(seed=3)
    while team.agents:
        action = planner.act(obs_t, infos)["robot_0"]
        assert action == alone.act(obs_s, info)
        obs_t, _, _, _, infos = team.step({"robot_0": action})
        obs_s, _, terminated, truncated, info = env.step(action)
    assert terminated or truncated


@pytest.mark.parametrize("name", sorted(TEAM_PLANNERS))
def test_every_team_planner_explores_a_map_with_two_robots_without_collisions(name):
    team = parallel_env(2, max_steps=300)
    planner = make_team_planner(name, team)
    obs, infos = team.reset(seed=1)
    planner.reset(seed=1)
    while team.agents:
        obs, _, _, _, infos = team.step(planner.act(obs, infos))
    info = infos["robot_0"]
    assert info["coverage"] >= 0.9 and info["collisions"] == 0
    assert all(info["robot_path_length_m"] > 0.0 for info in infos.values())


def test_seeded_team_planners_repeat_their_episodes():
    runs = []
    for _ in range(2):
        team = parallel_env(2, max_steps=100)
        planner = make_team_planner("infogain-coord", team)
        obs, infos = team.reset(seed=4)
        planner.reset(seed=4)
        while team.agents:
            obs, _, _, _, infos = team.step(planner.act(obs, infos))
        runs.append(team.poses.copy())
    np.testing.assert_array_equal(runs[0], runs[1])


def test_the_coordinated_frontier_cost_rises_by_burgards_discount_near_a_teammates_goal():
    team = parallel_env(2)
    obs, infos = team.reset(seed=0)
    goals: list = []
    plain = FrontierAgent(team.seat("robot_1"))
    coord = CoordinatedFrontierAgent(team.seat("robot_1"), lambda: goals)
    belief = coord.read_belief(obs["robot_1"])
    allowed = np.ones(belief.prob.shape, dtype=bool)
    cells, base, _ = plain.target_costs(belief, allowed)
    np.testing.assert_array_equal(coord.target_costs(belief, allowed)[1], base)  # no teammate goal: none
    reachable = np.isfinite(base)
    assert reachable.sum() >= 2
    first = int(np.flatnonzero(reachable)[0])
    goals.append(((int(cells[first, 0]), int(cells[first, 1])), None))
    _, cost, _ = coord.target_costs(belief, allowed)
    d_m = np.hypot(*(cells - cells[first]).T) * coord.resolution_m
    z_max = team.sim.config.sensor.z_max_m
    lost = z_max * np.clip(1.0 - d_m / z_max, 0.0, None)
    np.testing.assert_allclose(cost[reachable] - base[reachable], lost[reachable], rtol=1e-12, atol=1e-12)
    assert np.all(np.isinf(cost[~reachable]))
    assert cost[first] - base[first] == pytest.approx(z_max)  # the teammate's own target: all its utility lost


def test_the_coordinated_gains_are_those_left_after_a_teammates_expected_scan():
    team = parallel_env(2)
    obs, _ = team.reset(seed=0)
    goals: list = []
    coord = CoordinatedInfoGainAgent(team.seat("robot_1"), lambda: goals)
    coord.reset(seed=0)  # the sampled candidates
    belief = coord.read_belief(obs["robot_1"])
    cells = coord.candidates(belief, np.isfinite(belief.dist_m))
    alone, _ = coord.view_gains(belief, cells)
    best = int(np.argmax(alone))
    goals.append(((int(cells[best, 0]), int(cells[best, 1])), None))
    shared, _ = coord.view_gains(belief, cells)
    # The teammate's expected scan from that very view takes most of what it promised, and some
    # of what the views near it did (the map it implies is not the truth: a part is left).
    assert shared[best] < 0.5 * alone[best]
    near = np.hypot(*(cells - cells[best]).T) * coord.resolution_m < 1.0
    assert shared[near].sum() < 0.75 * alone[near].sum()


def test_a_teammate_is_kept_clear_of_but_not_remembered_as_a_wall():
    corridor = GridMap(TWO_ROOMS, 0.1, name="two rooms")
    team = parallel_env(2)
    obs, infos = team.reset(seed=0, options={"map": corridor, "start_poses": [(2.6, 1.7, 0.0), (3.4, 1.7, math.pi)]})
    planner = FrontierAgent(team.seat("robot_0"))
    seen = planner.read_belief(obs["robot_0"])
    blind = planner.read_belief({k: v for k, v in obs["robot_0"].items() if k not in ("teammates", "teammates_known")})
    teammate = planner.disk_cells(3.4, 1.7, 2.0 * planner.radius_m)
    assert blind.passable[teammate].any() and not seen.passable[teammate].any()
    # A move a teammate stopped is passed on as no collision: no bump is remembered.
    team_planner = TeamPlanner(team, lambda seat, _: FrontierAgent(seat), "frontier")
    infos["robot_0"] = {**infos["robot_0"], "collided": True, "blocked_by_teammate": True}
    team_planner.act(obs, infos)
    assert not team_planner.planners[0].bumped.any()


def test_team_planners_refuse_what_they_cannot_use():
    with pytest.raises(ValueError, match="name must be one of"):
        make_team_planner("greedy", parallel_env(2))
    with pytest.raises(TypeError, match="TeamEnv"):
        make_team_planner("frontier", gym.make("exactmap/Explore-v0"))
    with pytest.raises(TypeError, match="ActiveMappingEnv"):  # what the learned agents build on
        base_env(parallel_env(2).seat("robot_0"))


@pytest.mark.parametrize("name", sorted(TEAM_PLANNERS))
def test_two_robots_facing_each_other_in_a_one_body_corridor_do_not_deadlock(name):
    # Rooms at both ends of a corridor 0.6 m wide (a body is 0.3 m, so they cannot pass), a
    # short sensor so that the rooms must be driven into; each robot faces the other.
    corridor = GridMap(TWO_ROOMS, 0.1, name="two rooms")
    for starts in ([(2.6, 1.7, 0.0), (3.4, 1.7, math.pi)], [(3.4, 1.7, math.pi), (2.6, 1.7, 0.0)]):
        team = parallel_env(2, max_steps=400, sensor={"preset": "lidar", "max_range_m": 1.5})
        planner = make_team_planner(name, team)
        obs, infos = team.reset(seed=0, options={"map": corridor, "start_poses": starts})
        planner.reset(seed=0)
        while team.agents:
            obs, _, terminated, _, infos = team.step(planner.act(obs, infos))
        assert terminated["robot_0"]  # the coverage goal, well inside the budget
        assert infos["robot_0"]["steps"] < 100 and infos["robot_0"]["collisions"] == 0


class GoTo(FrontierAgent):
    """A planner bound for one cell, whatever else there is to see."""

    def __init__(self, env, cell):
        super().__init__(env)
        self.cell = cell

    def choose_goal(self, belief, allowed):
        return Goal(cell=self.cell) if allowed[self.cell] else None

    def goal_is_useful(self, belief, goal):
        return True


def test_two_robots_bound_past_each_other_in_a_one_body_corridor_get_through():
    # Robot 0 (on the left) is bound for the right room, robot 1 (on the right) for the left one:
    # without a rule each finds no way round the other and waits for ever; robot 1 makes way.
    corridor = GridMap(TWO_ROOMS, 0.1, name="two rooms")
    team = parallel_env(2, max_steps=300, coverage_goal=1.0, entropy_goal_fraction=0.0)
    targets = {0: (16, 55), 1: (16, 8)}
    planner = TeamPlanner(team, lambda seat, _: GoTo(seat, targets[seat.robot]), "goto")
    obs, infos = team.reset(seed=0, options={"map": corridor, "start_poses": [(2.6, 1.7, 0.0), (3.4, 1.7, math.pi)]})
    planner.reset(seed=0)
    furthest = [team.poses[0, 0], team.poses[1, 0]]
    while team.agents:
        obs, _, _, _, infos = team.step(planner.act(obs, infos))
        furthest = [max(furthest[0], team.poses[0, 0]), min(furthest[1], team.poses[1, 0])]
    assert furthest[0] > 4.4 and furthest[1] < 2.0  # each in the room it was bound for
    assert infos["robot_0"]["collisions"] == 0


def test_the_robot_of_the_lower_number_waits_and_the_other_makes_way():
    corridor = GridMap(TWO_ROOMS, 0.1, name="two rooms")
    team = parallel_env(2)
    obs, _ = team.reset(seed=0, options={"map": corridor, "start_poses": [(2.6, 1.7, 0.0), (3.4, 1.7, math.pi)]})
    first = GoTo(team.seat("robot_0"), (16, 55))
    second = GoTo(team.seat("robot_1"), (16, 8))
    known = np.where(TWO_ROOMS, 0.99, 0.01)[None].astype(np.float32)  # both rooms seen: only the teammate blocks
    first.act({**obs["robot_0"], "map": known})
    second.act({**obs["robot_1"], "map": known})
    assert first.goal is None and first.done  # it waits
    assert second.goal is not None and second.goal.cell[1] > 34  # away from robot 0, to the right
