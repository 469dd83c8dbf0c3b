"""The 3-D envs' observation for a CNN: a 2.5-D egocentric crop (:class:`Projection25D`).

A voxel map of 31 x 64 x 64 voxels is too large an input for SB3's NatureCNN and too thin in
height for a 3-D convolution to pay, so the crop projects it: the image is centred on the robot
and turned with its heading, as :class:`envs.EgocentricCrop` makes the 2-D one
(:func:`envs.wrappers.egocentric_crop`, the same pixels), with four uint8 channels:

0. the body's band (the ground robot's floor to its height, the drone's altitude +- its radius):
   each column's most occupied voxel among those seen (:func:`envs.render3d.top_down`), the prior
   where none was seen: where the robot can drive;
1. the same over the whole height: what is above and below;
2. the cells the robot's centre has visited this episode;
3. the camera's pitch, ``(pitch + pi / 2) / pi`` everywhere (the policy's only view of its tilt).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.render3d import top_down
from envs.wrappers import egocentric_crop
from ism._checks import check_positive_int

__all__ = ["Projection25D", "check_projection_size"]


class Projection25D(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """The 2.5-D egocentric crop of a 3-D env's observation (the module's docstring).

    :param env: a 3-D env (:class:`envs.explore3d.Explore3DEnv`, or a wrapper of one).
    :param size: the crop's side in cells, >= 36 (NatureCNN's least).
    """

    def __init__(self, env: gym.Env, size: int = 48) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, size=size)  # gymnasium can make the wrapped env again
        gym.ObservationWrapper.__init__(self, env)
        base: Any = env.unwrapped
        if not hasattr(base, "config") or not hasattr(base.config, "platform"):
            raise TypeError(f"env must be an envs.explore3d.Explore3DEnv (or a wrapper), got {type(base).__name__}")
        self.size = check_projection_size(size)
        self._base = base
        self.observation_space = spaces.Box(0, 255, (4, self.size, self.size), np.uint8)
        shape = cast_shape(env.observation_space)
        self._visited = np.zeros(shape[1:], dtype=bool)
        self._no_trail = np.zeros((1, 1), dtype=bool)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        self.clear_trail()
        return super().reset(seed=seed, options=options)

    def clear_trail(self) -> None:
        """Forget the cells visited (a new episode's; :meth:`reset` calls it)."""
        self._visited[:] = False

    def observation(self, observation: dict) -> np.ndarray:
        """The four channels of one observation."""
        base = self._base
        grid = base.grid
        prior = float(np.float32(base.prior))
        prob = observation["map"]
        pose6 = observation["pose"]
        pose = np.array([pose6[0], pose6[1], pose6[3], pose6[4]], dtype=np.float32)
        ox, oy, _ = grid.origin_m
        res = grid.resolution_m
        band = prob[base.body_layers(pose6)]
        out = np.empty((4, self.size, self.size), dtype=np.uint8)
        band_view = np.ascontiguousarray(top_down(band, prior), dtype=np.float32)
        whole_view = np.ascontiguousarray(top_down(prob, prior), dtype=np.float32)
        # Channel 0 and the trail (channel 2) in one call, as the 2-D crop draws its trail.
        pair = np.empty((2, self.size, self.size), dtype=np.uint8)
        egocentric_crop(band_view, pose, ox, oy, res, True, 255, self._visited, pair)
        out[0], out[2] = pair[0], pair[1]
        egocentric_crop(whole_view, pose, ox, oy, res, True, 255, self._no_trail, out[1:2])
        out[3] = round(255.0 * (float(pose6[5]) + math.pi / 2) / math.pi)
        return out


def check_projection_size(size: object) -> int:
    """The crop's side in cells: an integer of at least 36 (SB3's NatureCNN's least)."""
    side = check_positive_int(size, "size")
    if side < 36:
        raise ValueError(f"size must be at least 36 (SB3's NatureCNN), got {size}")
    return side


def cast_shape(space: gym.Space) -> tuple[int, ...]:
    """The shape of a 3-D env's ``map`` (``(layers, rows, cols)``)."""
    inner = getattr(space, "spaces", {}).get("map")
    if inner is None or len(inner.shape) != 3:
        raise TypeError("env must have the 3-D envs' Dict observation ('map' of (layers, rows, cols), 'pose')")
    return tuple(inner.shape)
