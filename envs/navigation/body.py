"""What a planner knows from its own body: where it has been is free, and what a bump can blame.

The env never lets the robot's disk overlap an obstacle cell. So every cell the disk has swept (at
each observed pose, and along the move between consecutive poses) is free, whatever the belief
says: :attr:`BodyMemory.visited`. Planning on a belief that contradicts this makes the robot
collide with itself: a cell under its rim marked occupied makes every move look blocked (the
stall of regression img_9993, where a bump marked cells the robot was standing on).

A blocked move says that something the belief does not show is in the way (in a camera's blind
zone, or a wall the sensor has not resolved yet). :meth:`BodyMemory.note_bump` guesses it straight
ahead: the cells within half a radius of the point half a step plus one radius ahead, except the
cells known free. (Blaming the whole region the move would have swept was tried on generated maps
and was worse: it walls in narrow corridors and the robot collided five times as often.) A guess
that is wrong lets the same move be tried again; the planner's livelock guard
(:mod:`envs.navigation.livelock`) then forgets the guesses and replans.
"""

from __future__ import annotations

import math

import numpy as np

from envs.navigation.gridplan import mark_swept

__all__ = ["BodyMemory"]


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class BodyMemory:
    """The cells known free from the robot's own motion, and the cells blamed for bumps.

    :param shape: the map's ``(rows, cols)``.
    :param resolution_m: cell side.
    :param origin_m: world ``(x, y)`` of cell ``(0, 0)``'s outer corner.
    :param radius_m: the robot's radius.
    :param max_move_m: the longest move of one step; two observed poses farther apart are not one
        move (the env was reset without the agent), so the way between them is not known free.
    """

    def __init__(
        self,
        shape: tuple[int, int],
        resolution_m: float,
        origin_m: tuple[float, float],
        radius_m: float,
        max_move_m: float,
    ) -> None:
        self.shape, self.resolution_m, self.origin_m = shape, resolution_m, origin_m
        self.radius_m = radius_m
        # The pose arrives in float32 (a few 1e-7 m off): a cell the disk seems to overlap by less
        # than that may not be overlapped at all, so "known free" uses a hair less than the radius.
        self.free_radius_m = radius_m - 1e-5
        self.max_move_m = max_move_m
        self.reset()

    def reset(self) -> None:
        """A new episode."""
        self.visited = np.zeros(self.shape, dtype=bool)
        self.bumped = np.zeros(self.shape, dtype=bool)
        self.last_pose: tuple[float, float, float] | None = None

    def _mark(self, mask: np.ndarray, a: tuple[float, float], b: tuple[float, float], radius: float) -> None:
        mark_swept(mask, self.resolution_m, self.origin_m, a, b, radius)

    def observe(self, pose: tuple[float, float, float]) -> None:
        """The robot is at ``pose``: the disk there, and the move from the last pose, are free."""
        x, y, th = pose
        swept = np.zeros(self.shape, dtype=bool)
        self._mark(swept, (x, y), (x, y), self.free_radius_m)
        last = self.last_pose
        if last is not None:
            chord = math.hypot(x - last[0], y - last[1])
            if chord <= self.max_move_m + 1e-6:
                # An arc lies within its sagitta (at most chord * |turn| / 4) of its chord: the chord's
                # capsule shrunk by that bound is inside what the disk swept.
                radius = self.free_radius_m - 0.25 * chord * abs(_wrap(th - last[2]))
                self._mark(swept, (last[0], last[1]), (x, y), radius)
        self.visited |= swept
        self.bumped &= ~swept
        self.last_pose = pose

    def note_bump(self, pose: tuple[float, float, float], step_m: float) -> int:
        """A move from ``pose`` was blocked: blame the cells ahead (module docstring); return how many."""
        x, y, th = pose
        ahead = 0.5 * step_m + self.radius_m
        cx, cy = x + ahead * math.cos(th), y + ahead * math.sin(th)
        r = 0.5 * self.radius_m + 1e-9
        res, (ox, oy) = self.resolution_m, self.origin_m
        rows = np.arange(
            max(math.floor((cy - r - oy) / res), 0), min(math.floor((cy + r - oy) / res) + 1, self.shape[0])
        )
        cols = np.arange(
            max(math.floor((cx - r - ox) / res), 0), min(math.floor((cx + r - ox) / res) + 1, self.shape[1])
        )
        blamed = np.zeros(self.shape, dtype=bool)
        if rows.size and cols.size:
            dy, dx = oy + (rows + 0.5) * res - cy, ox + (cols + 0.5) * res - cx
            blamed[rows[:, None], cols[None, :]] = dy[:, None] ** 2 + dx[None, :] ** 2 <= r * r
        blamed &= ~self.visited
        self.bumped |= blamed
        return int(blamed.sum())

    def forget_bumps(self) -> None:
        """Drop every blamed cell (the livelock guard's recovery: they were guesses, not evidence)."""
        self.bumped[:] = False
