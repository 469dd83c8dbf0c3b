"""An information-gain planner in 3-D (:class:`InfoGain3DAgent`): the next view is the one whose
depth image is expected to remove the most entropy of the voxel map for the way to it.

It drives as :class:`agents.planning.frontier3d.Frontier3DAgent` does (the body's band, optimistic
paths, the bump memory); only the goal differs. At each choice, ``candidates`` reachable cells are
drawn from the agent's seeded generator (and the robot's own), each with ``yaws`` headings and the
camera's pitches (the ground robot: level and ``tilt_steps`` steps up; the drone: level), and each
view's exact expected gain (:func:`ism.gain3d.scan_gains3d`, banded) is computed for a coarse
image of ``coarse`` pixels across the camera's field of view; the goal is the view of the most
gain per metre of path plus one (``gain / (1 + path_m)``). At the goal the robot turns and tilts
to the view, and the next goal is chosen; goals are not chosen within ``look_m`` of a view taken.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agents.planning.frontier3d import Frontier3DAgent
from ism import DepthCamera
from ism.gain3d import scan_gains3d

__all__ = ["InfoGain3DAgent"]


class InfoGain3DAgent(Frontier3DAgent):
    """The 3-D information-gain planner (the module's docstring).

    :param env: the env (or a wrapper of an :class:`envs.explore3d.Explore3DEnv`), discrete actions.
    :param candidates: cells drawn per choice.
    :param yaws: headings per cell.
    :param tilt_steps: the ground robot's up-tilted pitch, in tilt steps.
    :param coarse: ``(width, height)`` of the coarse image the gains are computed for.
    :param kwargs: :class:`agents.planning.frontier3d.Frontier3DAgent`'s.
    """

    def __init__(
        self,
        env: Any,
        candidates: int = 24,
        yaws: int = 8,
        tilt_steps: int = 2,
        coarse: tuple[int, int] = (8, 6),
        **kwargs: Any,
    ) -> None:
        kwargs.setdefault("name", "infogain3d")
        super().__init__(env, **kwargs)
        self.candidates, self.yaws, self.tilt_steps = int(candidates), int(yaws), int(tilt_steps)
        cam = self.env.camera
        # The same field of view, fewer pixels: the focal lengths scale with the image's size.
        w, h = coarse
        self.coarse = DepthCamera(w, h, cam.fx * w / cam.width, cam.fy * h / cam.height, beam=cam.beam, name="coarse")
        self.view: tuple[float, float] | None = None  # the chosen view's (yaw, pitch)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.view = None

    def _choose(self, frontier: np.ndarray, passable: np.ndarray, dist: np.ndarray, unknown: np.ndarray) -> None:
        """The view of the most expected gain per metre (the module's docstring), or None."""
        self.goal, self.view, self._since_goal = None, None, 0
        env, cfg = self.env, self.env.config
        grid = env.grid
        res, (ox, oy, _) = grid.resolution_m, grid.origin_m
        open_ = passable & np.isfinite(dist) & ~self._visited
        cells = np.argwhere(open_)
        if len(cells) == 0:
            return
        pick = self.rng.choice(len(cells), size=min(self.candidates, len(cells)), replace=False)
        here = np.unravel_index(int(np.argmin(np.where(np.isfinite(dist), dist, np.inf))), dist.shape)
        chosen = [tuple(c) for c in cells[pick]]
        if open_[here]:
            chosen.append(tuple(int(v) for v in here))
        z = float(env.pose[2])
        pitches = (0.0, -min(cfg.max_tilt_rad, self.tilt_steps * cfg.tilt_rad)) if cfg.platform == "ground" else (0.0,)
        views, starts, dirs = [], [], []
        for row, col in chosen:
            x, y = ox + (col + 0.5) * res, oy + (row + 0.5) * res
            for j in range(self.yaws):
                yaw = -math.pi + 2.0 * math.pi * j / self.yaws
                for pitch in pitches:
                    views.append(((row, col), yaw, pitch))
                    starts.append((x, y, z))
                    dirs.append(self.coarse.directions((x, y, z, 0.0, pitch, yaw)))
        gains, _ = scan_gains3d(grid, np.array(starts), np.stack(dirs), self.coarse.beam, "banded")
        path_m = np.array([dist[cell] * res for cell, _, _ in views])
        best = int(np.argmax(gains / (1.0 + path_m)))
        if gains[best] <= 0.0:
            return
        cell, yaw, pitch = views[best]
        self.goal, self.view = (int(cell[0]), int(cell[1])), (yaw, pitch)

    def _arrival(self, yaw: float, pitch: float) -> list[int]:
        """At the goal: turn and tilt to the chosen view (a look-around without one)."""
        cfg = self.env.config
        if self.view is None:
            return self._look_around(pitch)
        want_yaw, want_pitch = self.view
        self.view = None
        turn = (want_yaw - yaw + math.pi) % (2.0 * math.pi) - math.pi
        steps = [1 if turn > 0 else 2] * (round(abs(turn) / cfg.turn_rad) if cfg.turn_rad > 0 else 0)
        if cfg.platform == "ground" and cfg.tilt_rad > 0:
            tilt = round((want_pitch - pitch) / cfg.tilt_rad)
            steps += [4 if tilt > 0 else 3] * abs(tilt)  # 4 tilts down (a larger pitch)
        return steps or [1]
