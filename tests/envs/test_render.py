"""The rendered frames, pixel by pixel: unknown, free and occupied apart; the path, the heading,
the rays by kind, the caption."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from envs import ActiveMappingEnv, ActiveMappingVectorEnv, GridMap
from envs.render import (
    _PATH_RGB,
    _RAY_RGB,
    _ROBOT_RGB,
    HEADER_PX,
    MAX_READING,
    RETURN,
    SPURIOUS,
    belief_rgb,
    classify_rays,
    render_rgb,
)

PRIOR, FREE = 0.1, 0.05


def colour_distance(a, b) -> int:
    return int(np.max(np.abs(np.asarray(a, dtype=int) - np.asarray(b, dtype=int))))


def test_unknown_free_and_occupied_cells_differ_by_a_clear_margin():
    # Three stripes: believed free (below the threshold), at the prior (never seen), believed occupied.
    prob = np.full((12, 12), PRIOR)
    prob[:, :4], prob[:, 8:] = 0.01, 0.99
    px = 5
    frame = render_rgb(prob, (0.0, 0.0), 0.1, (-5.0, -5.0, 0.0), 0.1, cell_px=px, prior=PRIOR, free_threshold=FREE)
    row = HEADER_PX + 6 * px
    free, unknown, occupied = (frame[row, c * px + px // 2] for c in (1, 6, 10))
    assert colour_distance(free, unknown) >= 80  # the former renderer put the prior 0.1 at 90 % white: 25 levels
    assert colour_distance(unknown, occupied) >= 80
    assert colour_distance(free, occupied) >= 200
    # The colour moves monotonically from free to occupied in darkness.
    ramp = belief_rgb(np.array([[0.01, 0.05, 0.07, 0.1, 0.3, 0.5, 0.9, 0.99]]), PRIOR, FREE)[0].astype(int).sum(axis=1)
    assert np.all(np.diff(ramp) <= 0) and ramp[0] == 3 * 255 and ramp[-1] == 0


def test_a_prior_at_one_half_is_still_drawn_apart_from_free_and_occupied():
    rgb = belief_rgb(np.array([[0.01, 0.5, 0.99]]), 0.5, FREE)[0]
    assert colour_distance(rgb[0], rgb[1]) >= 80 and colour_distance(rgb[1], rgb[2]) >= 80


def test_rays_are_classified_by_their_reading_against_the_true_first_hit():
    first_hit = np.array([1.0, 1.0, 1.0, np.inf, np.inf, 2.0])
    readings = np.array([1.02, 0.4, 2.5, 3.0, 1.5, 3.0])  # hit, short, beyond the wall, max, random in the open, max
    is_max = np.array([False, False, False, True, False, True])
    kinds = classify_rays(readings, first_hit, is_max, np.full(6, 0.03))
    assert kinds.tolist() == [RETURN, SPURIOUS, SPURIOUS, MAX_READING, SPURIOUS, MAX_READING]


def test_each_kind_of_ray_is_drawn_in_its_own_colour():
    prob = np.full((40, 40), PRIOR)
    ends = np.array([[3.5, 2.0], [2.0, 3.5], [0.5, 2.0]])  # east, north, west of the robot at (2, 2)
    frame = render_rgb(
        prob, (0.0, 0.0), 0.1, (2.0, 2.0, 0.0), 0.15, ends, np.array([RETURN, SPURIOUS, MAX_READING]), cell_px=4
    )
    belief = frame[HEADER_PX : HEADER_PX + 160]
    for kind in (RETURN, SPURIOUS, MAX_READING):
        assert np.all(belief == _RAY_RGB[kind], axis=-1).sum() > 20, kind
    # The max reading is dotted: along its row, gaps of the background alternate with the ray's colour.
    row = belief[80, 8:70]
    hits = np.all(row == _RAY_RGB[MAX_READING], axis=-1)
    assert 0.3 < hits.mean() < 0.7


def heading_tip_is_red(frame: np.ndarray, env: ActiveMappingEnv) -> bool:
    """A red pixel 1.5 radii ahead of the robot, beyond its disk: the heading marker."""
    x, y, th = env.pose
    px = env.config.render_cell_px
    col = (x + 1.5 * env.config.robot_radius_m * math.cos(th)) / env.resolution_m * px
    row = HEADER_PX + (env.map_shape[0] - (y + 1.5 * env.config.robot_radius_m * math.sin(th)) / env.resolution_m) * px
    patch = frame[int(row) - 1 : int(row) + 2, int(col) - 1 : int(col) + 2]
    return bool(np.any(np.all(patch == _ROBOT_RGB, axis=-1)))


def room_env(**settings) -> ActiveMappingEnv:
    occupied = np.zeros((40, 40), dtype=bool)
    occupied[[0, -1], :] = occupied[:, [0, -1]] = True
    room = GridMap(occupied, 0.1, start_pose=(0.8, 2.0, 0.0), name="room")
    return ActiveMappingEnv(render_mode="rgb_array", map_source=room, render_cell_px=6, **settings)


def test_the_path_the_heading_and_the_caption_are_drawn():
    env = room_env()
    env.reset(seed=0)
    first = env.render()
    panels = slice(0, HEADER_PX + 40 * 6)  # the key under them shows the path's colour from the start
    assert not np.all(first[panels] == _PATH_RGB, axis=-1).any()  # one point is no path yet
    assert heading_tip_is_red(first, env)
    for action in [0] * 8 + [1, 1, 1] + [0] * 4:  # east, turn to face north-west, on
        env.step(action)
    frame = env.render()
    assert heading_tip_is_red(frame, env)
    path = np.all(frame == _PATH_RGB, axis=-1)
    panel_w = 40 * 6
    belief_path, truth_path = path[:, :panel_w], path[:, panel_w:]
    assert belief_path.sum() > 100 and truth_path.sum() > 100  # drawn on both panels
    # The start (0.8, 2.0) lies on the path: a path pixel next to it.
    r, c = HEADER_PX + int((40 - 20) * 6), int(8 * 6)
    assert belief_path[r - 3 : r + 4, c - 3 : c + 4].any()
    # The caption under the panels changed with the step count and coverage.
    strip = slice(HEADER_PX + 40 * 6, HEADER_PX + 40 * 6 + 16)
    assert not np.array_equal(first[strip], frame[strip])
    env.reset(seed=1)
    assert not np.all(env.render()[panels] == _PATH_RGB, axis=-1).any()  # a new episode starts a new path


def test_the_vector_env_draws_slot_zero_with_its_path_as_the_single_env_does():
    venv = ActiveMappingVectorEnv(2, render_mode="rgb_array", max_steps=30)
    single = gym.make("exactmap/Explore-v0", render_mode="rgb_array", max_steps=30)
    venv.reset(seed=3)
    single.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(35):  # past an autoreset of slot 0
        actions = rng.integers(0, 3, size=2)
        venv.step(actions)
        _, _, terminated, truncated, _ = single.step(int(actions[0]))
        if terminated or truncated:
            single.reset()
        np.testing.assert_array_equal(venv.render(), single.render())


@pytest.mark.parametrize("render_mode", [None, "human"])
def test_no_frames_no_trail_kept(render_mode, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    env = ActiveMappingEnv(render_mode=render_mode)
    env.reset(seed=0)
    env.step(0)
    assert (len(env._trail) > 0) == (render_mode is not None)
    env.close()


def test_the_scale_bar_is_the_longest_round_length_within_100_pixels():
    from envs.render import scale_bar_m

    assert [scale_bar_m(px) for px in (60.0, 600.0, 5.0, 100.0, 2000.0)] == [1.0, 0.1, 20.0, 1.0, 0.1]


def test_the_key_shows_the_beliefs_colour_ramp_with_the_prior_marked():
    prob = np.full((40, 40), PRIOR)
    frame = render_rgb(prob, (0.0, 0.0), 0.1, (2.0, 2.0, 0.0), 0.15, cell_px=4, prior=PRIOR)
    key = frame[HEADER_PX + 160 :]
    ends = belief_rgb(np.array([[0.002, 0.998]]), PRIOR, 0.05)[0]
    for rgb in ends:  # the ramp runs from near-free to near-occupied
        assert np.all(key == rgb, axis=-1).any(), rgb
    rows = [len({tuple(px) for px in row}) for row in key]
    assert max(rows) > 40  # a ramp of many colours, not three swatches
    assert np.all(key == _ROBOT_RGB, axis=-1).sum() >= 4  # the ticks at the prior and 0.5 (and the robot's key)
