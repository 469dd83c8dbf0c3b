"""Planners that never stall: the swept-cells rule, the livelock guard, the regression map, generated maps."""

from __future__ import annotations

import math
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import envs  # noqa: F401
from agents.planning.frontier import FrontierAgent
from agents.planning.infogain import InfoGainAgent
from envs import ActiveMappingEnv, GridMap
from envs.data import data_dir
from envs.navigation.gridplan import PlanOptions, mark_swept
from envs.navigation.livelock import ProgressMonitor, belief_entropy_bits
from envs.robot import Action, capsule_hits, disk_fits
from tests.fuzzing import fuzz_settings

REGRESSIONS = data_dir() / "maps" / "regressions"  # $EXACTMAP_DATA, or ../shared beside the repository
LONG = os.environ.get("EXACTMAP_LONG") == "1"


def corner_room() -> ActiveMappingEnv:
    occ = np.zeros((40, 40), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[20:, 20] = True  # a wall whose lower end is a corner at (2.0..2.1, 2.0)
    return ActiveMappingEnv(map_source=GridMap(occ, 0.1))


def self_blocked(agent, obs) -> bool:
    belief = agent.read_belief(obs)
    x, y, _ = belief.pose
    return not disk_fits(GridMap(belief.blocking, agent.resolution_m, agent.origin_m), x, y, agent.check_radius_m)


def test_swept_cells_are_the_cells_the_envs_capsule_test_hits():
    rng = np.random.default_rng(0)
    geometry = (30, 30, -0.7, 0.2, 0.1)
    for _ in range(200):
        # Inside the grid by more than the radius: capsule_hits also counts the space beyond the grid.
        a, b = rng.uniform([-0.2, 0.7], [1.8, 2.7], size=(2, 2))
        r = rng.uniform(0.0, 0.4)
        mask = mark_swept(np.zeros((30, 30), dtype=bool), 0.1, (-0.7, 0.2), tuple(a), tuple(b), r)
        for row, col in zip(*np.nonzero(rng.random((30, 30)) < 0.2)):
            one = np.zeros(900, dtype=bool)
            one[row * 30 + col] = True
            hit = capsule_hits(one, geometry, a[0], a[1], b[0], b[1], r)
            assert mask[row, col] == hit, (a, b, r, row, col)
    # A capsule partly or wholly off the grid marks what lies on it and nothing else.
    mask = mark_swept(np.zeros((30, 30), dtype=bool), 0.1, (-0.7, 0.2), (-5.0, -5.0), (-0.65, 0.25), 0.04)
    assert mask.sum() == 1 and mask[0, 0]


def test_a_bump_never_makes_the_robots_own_place_an_obstacle():
    # Every heading into a wall corner from just over one radius away: the step collides, the bump
    # marks cells ahead; none of them may be under the robot (the cause of the img_9993 stall).
    env = corner_room()
    bumps = 0
    for k in range(36):
        th = math.radians(10 * k)
        x, y = 2.05 - 0.21 * math.cos(th), 1.95 - 0.21 * math.sin(th)
        try:
            obs, info = env.reset(seed=0, options={"start_pose": (x, y, th)})
        except ValueError:
            continue  # the disk does not fit there
        agent = FrontierAgent(env)
        agent.reset(seed=0)
        agent.act(obs, info)
        obs, _, _, _, info = env.step(Action.FORWARD)
        if not info["collided"]:
            continue
        bumps += 1
        agent.act(obs, info)
        assert agent.bumped.any() and not self_blocked(agent, obs), math.degrees(th)
        # Where it came from is free too: the way back is never blocked in its belief.
    assert bumps >= 10


def test_the_way_the_robot_came_stays_free_in_its_belief():
    env = corner_room()
    obs, info = env.reset(seed=0, options={"start_pose": (1.0, 1.0, 0.0)})
    agent = FrontierAgent(env)
    agent.reset(seed=0)
    poses = []
    for _ in range(5):
        agent.act(obs, info)
        poses.append(env.unwrapped.pose)
        obs, _, _, _, info = env.step(Action.FORWARD)
    agent.act(obs, info)
    (x0, y0, _), (x1, y1, _) = poses[0], env.unwrapped.pose
    capsule = mark_swept(np.zeros(env.map_shape, dtype=bool), 0.1, (0.0, 0.0), (x0, y0), (x1, y1), 0.149)
    assert agent.visited[capsule].all()


class _Spinner(FrontierAgent):
    """A frontier agent whose path follower is broken: it only ever turns left."""

    def _follow(self, belief):
        return Action.LEFT


def test_every_planner_inherits_the_livelock_guard():
    env = corner_room()
    options = PlanOptions(livelock_steps=10, max_stalls=2)
    agent = _Spinner(env, options=options)
    agent.reset(seed=0)
    obs, info = env.reset(seed=0, options={"start_pose": (1.0, 1.0, 0.0)})
    goals, done_at = [], None
    for t in range(60):
        action = agent.act(obs, info)
        goals.append(agent.goal.cell if agent.goal else None)
        if agent.done and done_at is None:
            done_at = t
        obs, _, _, _, info = env.step(action)
    # A turn in place with a full-circle lidar gains nothing new: two stalls of 10 steps, then done.
    assert agent.livelocks >= 2 and len(agent.blacklist) >= 1
    assert done_at is not None and done_at <= 2 * 10 + 12
    assert agent.done and action == Action.LEFT


def test_progress_monitor_counts_entropy_new_cells_and_goal_distance():
    m = ProgressMonitor((5, 5), livelock_steps=3, max_stalls=2, progress_bits=1.0, progress_m=0.1)
    assert m.observe(100.0, (0, 0), None, math.inf) == "entropy"
    assert m.observe(99.5, (0, 0), None, math.inf) is None  # less than a bit
    assert m.observe(99.0, (0, 0), None, math.inf) == "entropy"
    assert m.observe(99.0, (0, 1), None, math.inf) == "pose"
    assert m.observe(99.0, (0, 0), None, math.inf) is None  # been there
    # Goal distance: the first sight sets the mark; only getting closer than that counts.
    assert m.observe(99.0, (0, 0), (4, 4), 3.0) is None
    assert m.observe(99.0, (0, 0), (4, 4), 2.95) is None
    assert m.observe(99.0, (0, 0), (4, 4), 2.8) == "goal"
    # Going back and forth between two goals is no progress.
    for _ in range(3):
        m.observe(99.0, (0, 0), (1, 1), 1.0)
        m.observe(99.0, (0, 0), (4, 4), 2.8)
    assert m.stalled()
    m.note_stall()
    assert not m.stalled() and not m.given_up
    for _ in range(3):
        m.observe(99.0, (0, 0), None, math.inf)
    m.note_stall()
    assert m.given_up and m.total_stalls == 2
    m.observe(50.0, (0, 0), None, math.inf)  # entropy progress lifts it
    assert not m.given_up and m.total_stalls == 2


def test_belief_entropy_is_the_sum_of_the_cells():
    p = np.array([[0.5, 0.5], [1e-300, 1.0]])
    assert belief_entropy_bits(p) == pytest.approx(2.0, abs=1e-9)


@pytest.fixture(scope="module")
def regression_dir() -> Path:
    if not (REGRESSIONS / "img_9993.png").is_file():
        pytest.skip(f"the regression maps {REGRESSIONS} are absent (set EXACTMAP_DATA to the shared data folder)")
    return REGRESSIONS


def test_img_9993_the_junction_bump_no_longer_freezes_the_robot(regression_dir):
    # ../shared/maps/regressions/README.md: the information-gain planner turned in place at about
    # (22.3, 9.5) m after grazing the wall corner of a corridor junction. Here the robot starts
    # there, facing the corner as it did, and is made to bump into it.
    env = gym.make("exactmap/ExploreFolder-v0", map_dir=str(regression_dir))
    agent = InfoGainAgent(env)
    agent.reset(seed=13)
    start = (22.295504, 9.491688, math.radians(131.3))
    obs, info = env.reset(seed=13, options={"map_index": 0, "start_pose": start})
    agent.act(obs, info)
    obs, _, _, _, info = env.step(Action.FORWARD)
    assert info["collided"]
    agent.act(obs, info)
    assert not self_blocked(agent, obs)
    moved = None
    for t in range(agent.options.livelock_steps):
        obs, _, _, _, info = env.step(agent.act(obs, info))
        if math.hypot(obs["pose"][0] - start[0], obs["pose"][1] - start[1]) > 0.1:
            moved = t
            break
    assert moved is not None and agent.livelocks == 0


@pytest.mark.skipif(not LONG, reason="the full 1000-step reproduction takes about 20 s; EXACTMAP_LONG=1 runs it")
def test_img_9993_full_reproduction_finishes(regression_dir):
    env = gym.make("exactmap/ExploreFolder-v0", map_dir=str(regression_dir))
    agent = InfoGainAgent(env)
    agent.reset(seed=13)
    obs, info = env.reset(seed=13, options={"map_index": 0})
    while True:
        obs, _, terminated, truncated, info = env.step(agent.act(obs, info))
        if terminated or truncated:
            break
    assert terminated or agent.done, info


def spinning_window(poses: list, entropies: list, done: list, window: int) -> int | None:
    """The first step that ends ``window`` steps in which the agent, never done, stayed in place and
    the region entropy fell by less than a bit; None if there is none."""
    for t in range(window, len(poses)):
        span = slice(t - window, t + 1)
        if any(done[span]):
            continue
        xy = np.asarray(poses[span])
        if np.ptp(xy, axis=0).max() < 1e-9 and entropies[t - window] - min(entropies[span]) < 1.0:
            return t
    return None


PLANNERS = {
    "frontier": lambda env: FrontierAgent(env),
    "explore-lite": lambda env: FrontierAgent.explore_lite(env),
    "infogain": lambda env: InfoGainAgent(env, n_candidates=12),
}


@fuzz_settings(max_examples=12)
@given(
    source=st.sampled_from(["rooms", "hall", "maze"]),
    sensor=st.sampled_from(["lidar", "kinect"]),
    continuous=st.booleans(),
    planner=st.sampled_from(sorted(PLANNERS)),
    seed=st.integers(0, 10**6),
)
@pytest.mark.slow
def test_planner_episodes_end_terminated_or_done_never_spinning(source, sensor, continuous, planner, seed):
    kwargs = {"map_source": source, "map_kwargs": {"shape": (32, 32)}, "continuous": continuous, "max_steps": 250}
    if sensor == "kinect":
        kwargs["sensor"] = "kinect"
    env = ActiveMappingEnv(**kwargs)
    agent = PLANNERS[planner](env)
    agent.reset(seed=seed)
    obs, info = env.reset(seed=seed)
    poses, entropies, done = [], [], []
    while True:
        action = agent.act(obs, info)
        assert env.action_space.contains(np.asarray(action, dtype=env.action_space.dtype))
        poses.append(obs["pose"][:2].astype(np.float64))
        entropies.append(info["region_entropy_bits"])
        done.append(agent.done)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    window = agent.options.livelock_steps * (agent.options.max_stalls + 1)
    assert spinning_window(poses, entropies, done, window) is None
    # Whoever stopped short of the goal either still had a goal to go to or said it was done.
    assert terminated or agent.done or agent.goal is not None
