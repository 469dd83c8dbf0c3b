"""agents.evaluation.animation (scripts/evaluate.py --gif): an episode's frames as a GIF, the episode as its row."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

import envs  # noqa: F401
from agents.evaluation.animation import FrameRecorder, TeamFrameRecorder, episode_gifs, record_episode, save_gif
from agents.planning.frontier import FrontierAgent
from agents.rollout import run_episode

TINY = {"map_kwargs": {"shape": (32, 32)}, "max_steps": 40}


def test_an_animated_episode_is_the_episode_of_its_row(tmp_path):
    env = gym.make("exactmap/Explore-v0", render_mode="rgb_array", **TINY)
    agent = FrontierAgent(env)
    frames, row = record_episode(env, agent, seed=4, max_frames=10)
    again = run_episode(env, agent, seed=4).row
    assert {k: v for k, v in row.items() if k not in ("wall_time_s", "decision_ms")} == {
        k: v for k, v in again.items() if k not in ("wall_time_s", "decision_ms")
    }
    every = 4  # ceil(40 steps / 10 frames)
    assert len(frames) == 1 + row["steps"] // every + (row["steps"] % every != 0)
    path = save_gif(frames, tmp_path / "a.gif", fps=5, max_width_px=200)
    with Image.open(path) as gif:
        assert gif.format == "GIF" and gif.n_frames == len(frames) and gif.size[0] == 200


def test_an_animated_team_episode_is_the_team_episode_of_its_row():
    from agents.registry import make_team_agent
    from agents.team_rollout import run_team_episode
    from envs.multi import parallel_env

    team = parallel_env(2, render_mode="rgb_array", map_kwargs={"shape": (32, 32)}, max_steps=40)
    planner = make_team_agent("frontier-coord", team)
    frames, row = record_episode(team, planner, seed=4, max_frames=10)
    again = run_team_episode(team, planner, seed=4).row
    assert {k: v for k, v in row.items() if k not in ("wall_time_s", "decision_ms")} == {
        k: v for k, v in again.items() if k not in ("wall_time_s", "decision_ms")
    }
    assert len(frames) == 1 + row["steps"] // 4 + (row["steps"] % 4 != 0)
    assert frames[0].shape == team.render().shape
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        TeamFrameRecorder(parallel_env(2, map_kwargs={"shape": (32, 32)}))


def test_episode_gifs_writes_one_per_agent(tmp_path):
    paths = episode_gifs(tmp_path, "exactmap/Explore-v0", ["random", "frontier"], TINY, seed=0)
    assert [p.name for p in paths] == ["episode0_random.gif", "episode0_frontier.gif"]
    assert all(p.stat().st_size > 0 for p in paths)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        FrameRecorder(gym.make("exactmap/Explore-v0", **TINY))
    with pytest.raises(ValueError, match="every must be a positive integer"):
        FrameRecorder(gym.make("exactmap/Explore-v0", render_mode="rgb_array", **TINY), every=0)
    with pytest.raises(ValueError, match="at least one frame"):
        save_gif([], "x.gif")
    with pytest.raises(ValueError, match="RGB uint8 arrays of one shape"):
        save_gif([np.zeros((4, 4, 3), np.uint8), np.zeros((5, 4, 3), np.uint8)], "x.gif")
    with pytest.raises(ValueError, match="fps must be positive"):
        save_gif([np.zeros((4, 4, 3), np.uint8)], "x.gif", fps=0)


def test_every_class_keeps_its_colour_in_every_frame_of_a_gif(tmp_path):
    from envs.render import FRAME_COLOURS

    env = gym.make("exactmap/Explore-v0", render_mode="rgb_array", **TINY)
    frames, _ = record_episode(env, FrontierAgent(env), seed=2, max_frames=8)
    path = save_gif(frames, tmp_path / "a.gif", max_width_px=10_000)  # full size: no resampling
    with Image.open(path) as gif:
        for k, source in enumerate(frames):
            gif.seek(k)
            shown = np.asarray(gif.convert("RGB"))
            for rgb in FRAME_COLOURS:
                where = np.all(source == rgb, axis=-1)
                assert np.all(shown[where] == rgb), (k, rgb)
