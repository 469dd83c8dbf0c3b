"""Frontier detection and grouping, target choice, the path follower, blacklisting and the done signal."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.planning.frontier import FrontierAgent
from envs import ActiveMappingEnv, GridMap
from envs.navigation.driver import Belief
from envs.navigation.frontiers import frontier_regions, frontier_targets
from envs.navigation.gridplan import dijkstra


def belief_from(prob: np.ndarray, cell: tuple[int, int], free_below: float = 0.05) -> Belief:
    free = prob < free_below
    occupied = prob > 0.5
    unknown = ~free & ~occupied
    dist, parent = dijkstra(free, cell)
    return Belief(prob, free, occupied, unknown, free, dist * 0.1, parent, cell, (0.0, 0.0, 0.0))


def test_frontier_cells_are_free_cells_beside_unknown_and_are_grouped():
    prob = np.full((10, 12), 0.01)
    prob[:, 8:] = 0.1  # unknown on the east
    prob[0:3, 0:3] = 0.1  # an unknown pocket in the south-west corner
    prob[5, :8] = 0.99  # a wall that splits the east frontier in two
    regions = frontier_regions(belief_from(prob, (8, 1)))
    # East frontier: column 7, rows 0-4 and 6-9 (the wall cell itself is not free); the pocket's rim.
    labels = regions.labels
    assert set(np.unique(labels)) == {0, 1, 2, 3}
    east_south = labels[0, 7]
    east_north = labels[9, 7]
    pocket = labels[3, 0]
    assert len({east_south, east_north, pocket}) == 3 and 0 not in {east_south, east_north, pocket}
    assert (labels[0:5, 7] == east_south).all() and (labels[6:10, 7] == east_north).all()
    assert labels[5, 7] == 0 and labels[4, 8] == 0  # a wall cell, an unknown cell
    assert (labels[3, 0:4] == pocket).all() and (labels[0:3, 3] == pocket).all()
    sizes = dict(zip(range(1, 4), regions.sizes))
    assert sizes[east_south] == 5 and sizes[east_north] == 4 and sizes[pocket] == 7
    # min_cells drops the small regions.
    assert frontier_regions(belief_from(prob, (8, 1)), min_cells=6).sizes.tolist() == [7]


def test_targets_are_the_nearest_reachable_cells_of_each_region():
    prob = np.full((10, 12), 0.01)
    prob[:, 10:] = 0.1
    prob[:, 5] = 0.99
    prob[8, 5] = 0.01  # a door in the wall
    belief = belief_from(prob, (1, 1))
    regions = frontier_regions(belief)
    cells, dist = frontier_targets(belief, regions, belief.passable, reach_cells=0.0)
    assert regions.sizes.tolist() == [10]
    assert tuple(cells[0]) in {(r, 9) for r in range(10)}
    # The path goes through the door at row 8: the nearest frontier cell is in row 8 or 9.
    assert cells[0][0] >= 7 and dist[0] == pytest.approx(belief.dist_m[tuple(cells[0])])
    # Nothing allowed: no target.
    cells, dist = frontier_targets(belief, regions, np.zeros_like(belief.passable), reach_cells=2.0)
    assert (cells == -1).all() and np.isinf(dist).all()


def corridor_env(continuous: bool = False, **kw) -> ActiveMappingEnv:
    occ = np.zeros((30, 60), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 30] = True
    occ[20:25, 30] = False  # a door half a room away from the start
    return ActiveMappingEnv(
        map_source=GridMap(occ, 0.1, start_pose=(1.05, 0.55, 0.0)), continuous=continuous, max_steps=300, **kw
    )


@pytest.mark.parametrize("continuous", [False, True])
def test_the_frontier_agent_explores_both_rooms_without_collisions_and_says_when_done(continuous):
    env = corridor_env(continuous)
    agent = FrontierAgent(env)
    agent.reset(seed=0)
    obs, info = env.reset(seed=0)
    went_east = False
    while True:
        obs, _, terminated, truncated, info = env.step(agent.act(obs, info))
        went_east |= env.pose[0] > 3.1
        if terminated or truncated:
            break
    assert terminated and info["coverage"] >= env.config.coverage_goal
    assert went_east and info["collisions"] == 0
    # Keep acting on the explored map: nothing is left, so the agent says it is done.
    for _ in range(100):
        action = agent.act(obs, info)
        if agent.done:
            break
        obs, *_, info = env.step(action)
    assert agent.done
    np.testing.assert_array_equal(action, [-1.0, 1.0] if continuous else 1)  # it turns in place


def test_a_goal_behind_an_unseen_wall_is_blacklisted_and_the_agent_moves_on():
    env = corridor_env()
    agent = FrontierAgent(env, options=None)
    agent.reset(seed=0)
    obs, info = env.reset(seed=0)
    for _ in range(5):
        obs, *_, info = env.step(agent.act(obs, info))
    assert agent.goal is not None
    goal = agent.goal.cell
    # Make the goal unreachable in the agent's eyes: a believed wall all around it.
    r, c = goal
    obs = {k: v.copy() for k, v in obs.items()}
    obs["map"][0, max(r - 3, 0) : r + 4, max(c - 3, 0) : c + 4] = 0.999
    agent.act(obs, info)
    assert agent.blacklist and agent.goal is not None and agent.goal.cell != goal


def test_the_action_conversion_reaches_a_goal_in_open_space():
    occ = np.zeros((40, 40), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    for continuous in (False, True):
        env = ActiveMappingEnv(map_source=GridMap(occ, 0.1, start_pose=(0.55, 0.55, math.pi)), continuous=continuous)
        agent = FrontierAgent(env)
        agent.reset(seed=1)
        obs, info = env.reset(seed=1)
        from envs.navigation.driver import Goal

        belief = agent.read_belief(obs)
        reach = np.where(belief.passable & np.isfinite(belief.dist_m), belief.dist_m, -1.0)
        target = tuple(int(v) for v in np.unravel_index(np.argmax(reach), reach.shape))
        assert reach[target] > 1.2
        agent.goal = Goal(cell=target, best_dist_m=float(reach[target]))
        agent.goal_is_useful = lambda belief, goal: True  # keep the goal whatever the frontier does
        start_goal = agent.goal
        for _ in range(80):
            obs, *_, info = env.step(agent.act(obs, info))
            if agent.goal is not start_goal:
                break
        gx, gy = agent.cell_centre(target)
        assert math.hypot(env.pose[0] - gx, env.pose[1] - gy) <= agent.options.goal_tolerance_m + 0.2
        assert info["collisions"] == 0


def test_explore_lite_prefers_big_frontiers():
    env = corridor_env()
    assert FrontierAgent.explore_lite(env).size_weight == 1.0
    with pytest.raises(ValueError, match="size_weight must be"):
        FrontierAgent(env, size_weight=-1.0)
    with pytest.raises(TypeError, match="env must be an envs.ActiveMappingEnv"):
        FrontierAgent(object())


def test_a_start_exactly_one_radius_from_a_wall_does_not_freeze_the_agent():
    # The env allows it; the float32 pose of the observation puts the robot 1e-7 m into the wall.
    import gymnasium as gym

    from agents.rollout import run_episode

    env = gym.make("exactmap/ExploreHall-v0")
    row = run_episode(env, FrontierAgent(env), seed=2).row
    assert row["coverage"] > 0.9 and row["collisions"] == 0
