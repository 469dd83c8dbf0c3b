"""The lookahead planner: depth 1 is the information-gain planner, the search finds what exhaustive
enumeration finds, a predicted scan counts a view's gain once, the budget bounds the work, and bad
settings are refused by name."""

from __future__ import annotations

import itertools
import math

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from agents.planning.infogain import InfoGainAgent
from agents.planning.lookahead import LookaheadAgent
from agents.registry import make_agent
from envs import ActiveMappingEnv, GridMap
from envs.navigation.gridplan import dijkstra


def two_rooms(**kw) -> ActiveMappingEnv:
    occ = np.zeros((40, 60), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 30] = True
    occ[18:23, 30] = False  # a door between the west and the east room
    occ[20, 1:20] = True  # the west room half split, open in the east
    return ActiveMappingEnv(map_source=GridMap(occ, 0.1, start_pose=(1.05, 1.05, 0.0)), **kw)


def lockstep(env_id: str, seed: int, steps: int, **lookahead) -> None:
    """The information-gain planner and a lookahead planner in two copies of one env, step by step:
    the same action every step, and the same goal at every decision."""
    env_a, env_b = gym.make(env_id), gym.make(env_id)
    greedy, ahead = InfoGainAgent(env_a), LookaheadAgent(env_b, **lookahead)
    greedy.reset(seed=seed)
    ahead.reset(seed=seed)
    (obs_a, info_a), (obs_b, info_b) = env_a.reset(seed=seed), env_b.reset(seed=seed)
    for _ in range(steps):
        a, b = greedy.act(obs_a, info_a), ahead.act(obs_b, info_b)
        assert a == b
        assert (greedy.goal is None) == (ahead.goal is None)
        if greedy.goal is not None:
            assert greedy.goal.cell == ahead.goal.cell and greedy.goal.value == ahead.goal.value
        obs_a, _, term, trunc, info_a = env_a.step(a)
        obs_b, *_, info_b = env_b.step(b)
        if term or trunc:
            break
    assert greedy.decisions == ahead.decisions > 1


@pytest.mark.parametrize("env_id", ["exactmap/Explore-v0", "exactmap/ExploreKinect-v0"])
def test_depth_one_is_the_information_gain_planner(env_id):
    lockstep(env_id, seed=3, steps=120, depth=1)


def test_a_budget_too_small_for_a_second_level_is_depth_one():
    lockstep("exactmap/Explore-v0", seed=5, steps=80, depth=3, budget=10)


def test_the_beam_search_finds_the_best_pair_exhaustive_enumeration_finds():
    env = two_rooms()
    agent = LookaheadAgent(env, depth=2, n_candidates=8, branch=8, beam=8, budget=10**6)
    agent.reset(seed=1)
    obs, info = env.reset(seed=1)
    agent.act(obs, info)  # the first decision
    belief = agent.read_belief(obs)
    # The same decision again, by brute force over every ordered pair of candidates.
    agent.reset(seed=7)
    goal = agent.choose_goal(belief, agent.allowed_targets(belief))
    cells, headings, gains = agent.last_candidates[:, :2].astype(int), agent.last_candidates[:, 2], agent.last_gains
    first_m = belief.dist_m[cells[:, 0], cells[:, 1]]
    utility = agent.utilities(gains, first_m)
    root = agent._grid.copy()
    np.clip(root.prob, root.p_min, root.p_max, out=root.prob)
    best, best_pair = -math.inf, None
    for i, j in itertools.permutations(range(len(cells)), 2):
        if not np.isfinite(utility[i]):
            continue
        after = agent._predict(root, cells[i], float(headings[i]))
        g, _ = agent.gains_on(after, cells[j : j + 1])
        leg = dijkstra(belief.passable, (int(cells[i, 0]), int(cells[i, 1])))[0][cells[j, 0], cells[j, 1]] * 0.1
        if not np.isfinite(leg) or g[0] < agent.min_gain_bits:
            continue
        score = utility[i] + g[0] * math.exp(-agent.cost_per_m * (first_m[i] + leg))
        if score > best:
            best, best_pair = score, (i, j)
    assert best_pair is not None
    assert agent.last_sequence == [tuple(cells[k]) for k in best_pair]
    assert goal is not None and goal.cell == tuple(cells[best_pair[0]])


def test_a_predicted_scan_counts_a_views_gain_once():
    env = two_rooms()
    agent = LookaheadAgent(env, n_candidates=20)
    agent.reset(seed=0)
    obs, info = env.reset(seed=0)
    belief = agent.read_belief(obs)
    cells = agent.candidates(belief, agent.allowed_targets(belief))
    gains, headings = agent.view_gains(belief, cells)
    i = int(np.argmax(gains))
    root = agent._grid.copy()
    np.clip(root.prob, root.p_min, root.p_max, out=root.prob)
    after = agent._predict(root, cells[i], float(headings[i]))
    # One scan does not resolve a cell (the model's noise is kept): each repeat of the same view is
    # worth less than the one before, and every predicted scan removes entropy.
    grid, worth = root, [float(gains[i])]
    for _ in range(3):
        nxt = agent._predict(grid, cells[i], float(headings[i]))
        assert nxt.entropy() < grid.entropy()
        grid = nxt
        worth.append(float(agent.gains_on(grid, cells[i : i + 1])[0][0]))
    assert all(b < a for a, b in zip(worth, worth[1:])), worth
    assert np.all(np.isfinite(after.prob)) and after.prob.min() >= after.p_min and after.prob.max() <= after.p_max
    # Known walls stay walls: the predicted rays stop at them.
    walls = root.prob > agent.options.occupied_threshold
    assert np.all(after.prob[walls] >= root.prob[walls] - 1e-12)


def test_route_scans_are_predicted_along_the_path_before_the_view():
    env = two_rooms()
    agent = LookaheadAgent(env, n_candidates=20, route_every_m=0.5)
    agent.reset(seed=0)
    obs, info = env.reset(seed=0)
    belief = agent.read_belief(obs)
    cells = agent.candidates(belief, agent.allowed_targets(belief))
    gains, headings = agent.view_gains(belief, cells)
    far = int(np.argmax(np.where(np.isfinite(belief.dist_m[cells[:, 0], cells[:, 1]]),
                                 belief.dist_m[cells[:, 0], cells[:, 1]], -1.0)))  # fmt: skip
    root = agent._grid.copy()
    np.clip(root.prob, root.p_min, root.p_max, out=root.prob)
    leg = agent._leg(belief.parent, belief.dist_m, cells[far])
    assert tuple(leg[0]) == belief.cell and tuple(leg[-1]) == tuple(cells[far])
    routed = agent._predict_route(root, leg, cells[far], float(headings[far]))
    # By hand: a scan every 5 cells (0.5 m) of the path, facing along it, then the view's own.
    grid = root
    for i in range(5, len(leg) - 1, 5):
        ahead = leg[min(i + 5, len(leg) - 1)] - leg[i]
        grid = agent._predict(grid, leg[i], math.atan2(float(ahead[0]), float(ahead[1])))
    grid = agent._predict(grid, cells[far], float(headings[far]))
    np.testing.assert_array_equal(routed.prob, grid.prob)
    alone = agent._predict(root, cells[far], float(headings[far]))
    assert len(leg) > 10 and routed.entropy() < alone.entropy()


def test_the_budget_bounds_the_views_scored_and_a_sequence_is_reported():
    env = two_rooms()
    for budget, route in ((50, None), (200, 1.0), (10**6, 0.5)):
        agent = LookaheadAgent(env, depth=3, n_candidates=30, budget=budget, route_every_m=route)
        agent.reset(seed=2)
        obs, info = env.reset(seed=2)
        agent.act(obs, info)
        assert agent.last_views_scored <= len(agent.last_gains) + budget
        assert 1 <= len(agent.last_sequence) <= 3
        assert agent.goal is not None and agent.goal.cell == agent.last_sequence[0]
    assert len(agent.last_sequence) == 3  # the largest budget reaches the full depth


def test_an_episode_explores_the_map():
    env = two_rooms()
    agent = make_agent("lookahead", env)
    assert isinstance(agent, LookaheadAgent) and agent.name == "lookahead"
    agent.reset(seed=0)
    obs, info = env.reset(seed=0)
    for _ in range(600):
        obs, _, terminated, truncated, info = env.step(agent.act(obs, info))
        if terminated or truncated:
            break
    assert info["coverage"] >= 0.9 and info["collisions"] == 0


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(depth=0), "depth"),
        (dict(depth=2.5), "depth"),
        (dict(budget=-1), "budget"),
        (dict(budget=0), "budget"),
        (dict(branch=0), "branch"),
        (dict(beam=-3), "beam"),
        (dict(n_candidates=0), "n_candidates"),
        (dict(route_every_m=-1.0), "route_every_m"),
        (dict(route_every_m=float("nan")), "route_every_m"),
    ],
)
def test_bad_settings_are_refused_by_name(kwargs, name):
    with pytest.raises((ValueError, TypeError), match=name):
        LookaheadAgent(two_rooms(), **kwargs)
