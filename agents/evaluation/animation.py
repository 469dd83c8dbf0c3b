"""Animations of an episode: the env's own frames (belief, robot and its path, last scan, truth) as a GIF.

``scripts/evaluate.py --gif`` writes ``episode0_<agent>.gif`` for every agent (with ``--robots``
for every team: its robots numbered on the shared map): episode 0 of the run replayed (the same
seed and map, so the same episode as its row in ``episodes.csv``) with a frame every few steps
(:data:`MAX_FRAMES` at most, the last step always included), each frame shrunk to at most
:data:`MAX_WIDTH_PX` pixels wide.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np
from pettingzoo.utils import BaseParallelWrapper
from PIL import Image

from agents.common.files import write_atomic
from agents.registry import SHIPPED_PPO, SHIPPED_VIEWS, agent_file_name, make_agent, make_team_agent
from agents.rollout import run_episode
from agents.team_rollout import run_team_episode
from envs.multi import TeamEnv, team_of
from envs.render import FRAME_COLOURS
from envs.unwrapped import base_env
from ism._checks import check_positive_int

__all__ = [
    "MAX_FRAMES",
    "MAX_WIDTH_PX",
    "FrameRecorder",
    "GIF_COLOURS",
    "TeamFrameRecorder",
    "episode_gifs",
    "gif_palette",
    "to_palette",
    "record_episode",
    "save_gif",
]

#: Frames per animation at most (a 1000-step episode is drawn every 17th step).
MAX_FRAMES = 60
#: Frame width at most, in pixels.
MAX_WIDTH_PX = 640


class _KeepsFrames:
    """The frames a recorder keeps: the env's ``rgb_array`` frame after the reset and after every
    ``every``-th step, and after the last step of an episode."""

    env: Any
    render: Callable[[], Any]

    def _keep_every(self, every: int) -> None:
        if getattr(self.env, "render_mode", None) != "rgb_array":
            raise ValueError(f"env must be made with render_mode='rgb_array', got {self.env.render_mode!r}")
        self.every = check_positive_int(every, "every")
        self.frames: list[np.ndarray] = []
        self._n = 0

    def _started(self) -> None:
        self.frames, self._n = [self._frame()], 0

    def _stepped(self, last: bool) -> None:
        self._n += 1
        if self._n % self.every == 0 or last:
            self.frames.append(self._frame())

    def _frame(self) -> np.ndarray:
        """The env's frame (an ``rgb_array`` env's render is an array)."""
        return cast(np.ndarray, self.render())


class FrameRecorder(_KeepsFrames, gym.Wrapper):
    """Keeps the env's ``rgb_array`` frame after the reset and after every ``every``-th step.

    :param env: an env made with ``render_mode="rgb_array"``.
    :param every: keep one frame in this many steps, >= 1 (the last step of an episode is always kept).
    """

    def __init__(self, env: gym.Env, every: int = 1) -> None:
        gym.Wrapper.__init__(self, env)
        self._keep_every(every)

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        out = self.env.reset(**kwargs)
        self._started()
        return out

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._stepped(terminated or truncated)
        return obs, float(reward), terminated, truncated, info


class TeamFrameRecorder(_KeepsFrames, BaseParallelWrapper):
    """:class:`FrameRecorder` for a team (:class:`envs.multi.TeamEnv`): its frames (every robot,
    numbered, on the shared map) after the reset and every ``every``-th team step.

    :param env: a team env made with ``render_mode="rgb_array"``.
    :param every: keep one frame in this many team steps, >= 1 (the episode's last is always kept).
    """

    def __init__(self, env: Any, every: int = 1) -> None:
        BaseParallelWrapper.__init__(self, env)
        self._keep_every(every)

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        out = self.env.reset(seed=seed, options=options)
        self._started()
        return out

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        out = self.env.step(actions)
        self._stepped(not self.env.agents)
        return out


def _is_team(env: Any) -> bool:
    return isinstance(getattr(env, "unwrapped", env), TeamEnv)


def record_episode(
    env: Any, agent: Any, seed: int, options: dict | None = None, max_frames: int = MAX_FRAMES
) -> tuple[list[np.ndarray], dict[str, Any]]:
    """Run one episode as :func:`agents.rollout.run_episode` (a team's as
    :func:`agents.team_rollout.run_team_episode`) does; return its frames and its row.

    :param env: an env, or a team env (:func:`envs.multi.parallel_env`), made with ``render_mode="rgb_array"``.
    :param agent: an :class:`agents.Agent`, or for a team a team policy (:func:`agents.registry.make_team_agent`).
    :param max_frames: at most about this many frames: one every ``ceil(max_steps / max_frames)`` steps.
    """
    if _is_team(env):
        team = TeamFrameRecorder(env, every=_every(env.unwrapped.sim.config.max_steps, max_frames))
        row = run_team_episode(team, agent, seed, options, render=False).row
        return team.frames, row
    recorder = FrameRecorder(env, every=_every(base_env(env).config.max_steps, max_frames))
    row = run_episode(recorder, agent, seed, options).row
    return recorder.frames, row


def _every(budget: int, max_frames: int) -> int:
    """One frame in this many steps: at most about ``max_frames`` in an episode of ``budget`` steps."""
    return max(1, -(-budget // max_frames))


#: Colours of a GIF's palette (at most 256).
GIF_COLOURS = 128


def gif_palette(last: Image.Image) -> np.ndarray:
    """One palette for a whole animation, ``(n, 3)`` uint8, so that colours do not flicker between
    frames: every colour the frames draw a class in (:data:`envs.render.FRAME_COLOURS`: free,
    unknown, occupied, each kind of ray, the path, the robot) exactly, so that no class takes
    another's colour (an orange spurious ray turned pink beside the magenta path), and the rest of
    :data:`GIF_COLOURS` adapted to the last frame, which shows the most (the belief's ramp)."""
    n_adaptive = GIF_COLOURS - len(FRAME_COLOURS)
    adaptive = last.convert("RGB").quantize(colors=n_adaptive, dither=Image.Dither.NONE).getpalette() or []
    colours = np.array(FRAME_COLOURS, dtype=np.uint8)
    rest = np.array(adaptive[: 3 * n_adaptive], dtype=np.uint8).reshape(-1, 3)
    return np.concatenate([colours, rest])


def to_palette(frame: np.ndarray, palette: np.ndarray) -> Image.Image:
    """``frame`` (RGB uint8) as a ``P`` image of ``palette``, each pixel its nearest colour (a colour
    of the palette its own: Pillow's quantizer works on a coarser cube and can map a class colour
    to a neighbour)."""
    rgb = frame.reshape(-1, 3).astype(np.int32)
    codes, inverse = np.unique((rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2], return_inverse=True)
    colours = np.stack([codes >> 16, (codes >> 8) & 255, codes & 255], axis=1)
    d = ((colours[:, None, :] - palette[None, :, :].astype(np.int32)) ** 2).sum(axis=2)
    index = np.argmin(d, axis=1).astype(np.uint8)[inverse.reshape(-1)].reshape(frame.shape[:2])
    image = Image.fromarray(index, mode="P")
    image.putpalette(palette.reshape(-1).tolist())
    return image


def save_gif(frames: list[np.ndarray], path: str | Path, fps: float = 10.0, max_width_px: int = MAX_WIDTH_PX) -> Path:
    """Write ``frames`` (RGB uint8 arrays) as a looping GIF, atomically; the last frame is held for a second.

    :raises ValueError: for no frames, frames of other shapes or dtypes, or a non-positive ``fps``.
    """
    if not frames:
        raise ValueError("frames must hold at least one frame")
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
    shape = frames[0].shape
    if any(f.shape != shape or f.dtype != np.uint8 for f in frames) or len(shape) != 3 or shape[2] != 3:
        raise ValueError(f"frames must be RGB uint8 arrays of one shape (rows, cols, 3), got the first {shape}")
    scale = min(1.0, max_width_px / shape[1])
    size = (max(1, round(shape[1] * scale)), max(1, round(shape[0] * scale)))
    resized = [np.asarray(Image.fromarray(f).resize(size, Image.Resampling.LANCZOS)) for f in frames]
    palette = gif_palette(Image.fromarray(resized[-1]))
    images = [to_palette(f, palette) for f in resized]
    durations = [round(1000 / fps)] * len(images)
    durations[-1] = 1000
    return write_atomic(
        Path(path),
        lambda tmp: images[0].save(
            tmp, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0, optimize=True
        ),
    )


def episode_gifs(
    out: str | Path,
    env_id: str,
    agents: list[str],
    env_kwargs: dict[str, Any] | None = None,
    seed: int = 0,
    ppo_model: str | Path | None = None,
    views_model: str | Path | None = None,
    robots: int | None = None,
) -> list[Path]:
    """``<out>/episode0_<agent>.gif`` for every agent: episode 0 of an evaluation with seed ``seed``
    (on a map folder, map 0), as :func:`agents.evaluation.runner.evaluate` ran it; with ``robots``,
    a team's (:func:`envs.multi.team_of`, the agents made by :func:`agents.registry.make_team_agent`)."""
    ppo, views = ppo_model or SHIPPED_PPO, views_model or SHIPPED_VIEWS
    if robots is None:
        env: Any = gym.make(env_id, render_mode="rgb_array", **(env_kwargs or {}))
        folder_of_maps = base_env(env).folder
    else:
        env = team_of(env_id, robots, render_mode="rgb_array", **(env_kwargs or {}))
        folder_of_maps = env.folder
    options = {"map_index": 0} if folder_of_maps is not None else None
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    try:
        for name in agents:
            agent = make_agent(name, env, ppo, views) if robots is None else make_team_agent(name, env, ppo, views)
            frames, _ = record_episode(env, agent, seed, options)
            paths.append(save_gif(frames, folder / f"episode0_{agent_file_name(name)}.gif"))
    finally:
        env.close()
    return paths
