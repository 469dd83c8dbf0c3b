"""Observation wrappers for learning: an egocentric uint8 crop of the belief for SB3's CnnPolicy.

Which wrapper goes with which SB3 policy:

- no wrapper (``Dict`` of the float map and the pose): ``MultiInputPolicy`` with
  ``policy_kwargs=dict(normalize_images=False)``, so the float map goes through a CNN as it is;
- :class:`EgocentricCrop` (``Box`` uint8, channels first): ``CnnPolicy`` (NatureCNN needs a
  crop of at least 36 x 36);
- :class:`EgocentricCrop` with ``keep_pose=True`` (``Dict`` of the crop and the pose):
  ``MultiInputPolicy`` with the default image normalisation.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ism._checks import check_fraction, check_positive_int

__all__ = ["EgocentricCrop"]

_MIN_CNN_SIDE = 36


class EgocentricCrop(gym.ObservationWrapper):
    """A square crop of the belief centred on the robot, as uint8 channels-first image.

    Channels: ``occupancy`` (``round(255 p)``; beyond the map ``outside``), then, with
    ``trail=True``, the cells the robot's centre has visited this episode (255). With
    ``rotate=True`` the crop turns with the robot so that its heading points up (row 0 is ahead);
    otherwise +y points up. Pixel ``(size // 2, size // 2)`` is the robot's position; pixels are
    one cell apart and take the value of the cell they fall in.

    :param env: an :class:`envs.ActiveMappingEnv` (or a wrapper of one).
    :param size: side of the crop in cells, >= 36 so that SB3's NatureCNN fits.
    :param rotate: turn the crop with the robot's heading.
    :param trail: add the trail channel.
    :param outside: occupancy shown beyond the map, in ``[0, 1]`` (1: walls).
    :param keep_pose: return ``{"image": crop, "pose": pose}`` instead of the crop alone.
    """

    def __init__(
        self,
        env: gym.Env,
        size: int = 48,
        rotate: bool = True,
        trail: bool = True,
        outside: float = 1.0,
        keep_pose: bool = False,
    ) -> None:
        super().__init__(env)
        if not {"map", "pose"} <= set(getattr(env.observation_space, "spaces", {})):
            raise TypeError("env must have the Dict observation of envs.ActiveMappingEnv ('map' and 'pose')")
        self.size = check_positive_int(size, "size")
        if self.size < _MIN_CNN_SIDE:
            raise ValueError(f"size must be >= {_MIN_CNN_SIDE} cells (SB3's NatureCNN), got {size}")
        self.rotate, self.trail, self.keep_pose = bool(rotate), bool(trail), bool(keep_pose)
        self.outside = round(255.0 * check_fraction(outside, "outside"))
        base = env.unwrapped
        self._origin_m, self._res = base.origin_m, base.resolution_m
        self._shape = base.map_shape
        channels = 2 if self.trail else 1
        image = spaces.Box(0, 255, (channels, self.size, self.size), np.uint8)
        self.observation_space = (
            spaces.Dict({"image": image, "pose": env.observation_space["pose"]}) if self.keep_pose else image
        )
        # Crop pixel (i, j) in robot coordinates, ahead of and to the right of the robot, in cells;
        # pixel (size // 2, size // 2) samples the robot's own position.
        half = float(self.size // 2)
        idx = np.arange(self.size, dtype=np.float64)
        self._ahead = (half - idx)[:, None] * np.ones(self.size)
        self._right = np.ones(self.size)[:, None] * (idx - half)[None, :]
        self._visited = np.zeros(self._shape, dtype=bool)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        self.clear_trail()
        return super().reset(seed=seed, options=options)

    def clear_trail(self) -> None:
        """Forget the visited cells (done at every reset; for using :meth:`observation` on its own)."""
        self._visited[:] = False

    def observation(self, observation: dict) -> Any:
        """The crop (and the pose, with ``keep_pose``) of one observation of the wrapped env."""
        x, y, c, s = (float(v) for v in observation["pose"])
        heading = math.atan2(s, c) if self.rotate else 0.5 * math.pi
        ch, sh = math.cos(heading), math.sin(heading)
        # Ahead is the heading, right is the heading turned by -90 degrees.
        gx = (x - self._origin_m[0]) / self._res + self._ahead * ch + self._right * sh
        gy = (y - self._origin_m[1]) / self._res + self._ahead * sh - self._right * ch
        col, row = np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)
        rows, cols = self._shape
        inside = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        r, k = np.where(inside, row, 0), np.where(inside, col, 0)
        occ = np.rint(observation["map"][0][r, k] * 255.0).astype(np.uint8)
        occ[~inside] = self.outside
        layers = [occ]
        if self.trail:
            cr, cc = math.floor((y - self._origin_m[1]) / self._res), math.floor((x - self._origin_m[0]) / self._res)
            if 0 <= cr < rows and 0 <= cc < cols:
                self._visited[cr, cc] = True
            layers.append(np.where(inside & self._visited[r, k], 255, 0).astype(np.uint8))
        image = np.stack(layers)
        if self.keep_pose:
            return {"image": image, "pose": observation["pose"].copy()}
        return image
