"""A frontier planner in 3-D (:class:`Frontier3DAgent`) for :mod:`envs.explore3d`'s envs.

The robot moves in the horizontal plane at its body's heights (the ground robot on its floor,
the drone at its altitude), so it navigates in 2-D there, on the band of voxels its body spans: a
cell is blocked where any voxel of the band is believed occupied, free where none is and most
are believed free (below half the prior), unknown otherwise; passable, optimistically, where the body
fits among the blocked cells (:func:`envs.navigation.gridplan.passable_cells`; the band's lowest
voxels near the robot lie below the camera's view, and a bump is remembered); paths are Dijkstra's
(:func:`envs.navigation.gridplan.dijkstra`). The frontier is the free cells beside unknown ones,
as in Yamauchi's planner. Each decision:

1. the goal is the passable cell nearest by path within ``reach_m`` of a frontier cell (without
   one, the nearest unknown cell);
2. on the way, the robot turns toward the waypoint a few cells along the path, or drives, its
   camera level (the ground robot);
3. at the goal it looks around: the camera up to its limit (the drone: up one step), a full turn,
   then back, so that what lies above and below the band is seen too; no later goal lies within
   ``look_m`` of where it looked; then the next goal.

Livelock guard: a goal is given up after ``patience`` decisions, and a blocked move marks the cell
ahead as a wall for the rest of the episode. With no frontier in reach it looks around where it is.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import ndimage

from envs.navigation.gridplan import dijkstra, extract_path, passable_cells

__all__ = ["Frontier3DAgent"]


class Frontier3DAgent:
    """The 3-D frontier planner (the module's docstring), for ``exactmap/Explore3D-v0`` and
    ``exactmap/ExploreDrone-v0`` with discrete actions.

    :param env: the env (or a wrapper of an :class:`envs.explore3d.Explore3DEnv`).
    :param reach_m: how near, in metres, a goal must be to the frontier.
    :param look_m: after a look-around, no goal lies this near where it was taken.
    :param clearance_m: kept between the body and what the belief holds occupied.
    :param patience: decisions after which a goal is given up.
    :param name: label for tables.
    """

    def __init__(
        self,
        env: Any,
        reach_m: float = 0.5,
        look_m: float = 1.0,
        clearance_m: float = 0.05,
        patience: int = 60,
        name: str = "frontier3d",
    ) -> None:
        base = getattr(env, "unwrapped", env)
        if not hasattr(base, "config") or not hasattr(base.config, "platform"):
            raise TypeError(f"env must be an envs.explore3d.Explore3DEnv (or a wrapper), got {type(base).__name__}")
        if base.config.continuous:
            raise ValueError("Frontier3DAgent takes the discrete actions (continuous=False)")
        self.env, self.name = base, name
        self.reach_m, self.clearance_m, self.patience = float(reach_m), float(clearance_m), int(patience)
        self.look_m = float(look_m)
        self.rng = np.random.default_rng()
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Forget the last episode (the goal, the seen clusters, the walls it bumped into)."""
        self.rng = np.random.default_rng(seed)
        self.goal: tuple[int, int] | None = None
        self.bumped: np.ndarray | None = None
        self._visited = np.zeros((0, 0), dtype=bool)
        self._since_goal = 0
        self._looking: list[int] = []  # the rest of a look-around

    @property
    def done(self) -> bool:
        return False

    # ------------------------------------------------------------ the geometry
    def _cell(self, x: float, y: float) -> tuple[int, int]:
        ox, oy, _ = self.env.grid.origin_m
        res = self.env.grid.resolution_m
        return int(math.floor((y - oy) / res)), int(math.floor((x - ox) / res))

    # ------------------------------------------------------------ deciding
    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any] | None = None) -> int:
        """The next discrete action (the module's docstring)."""
        env, cfg = self.env, self.env.config
        x, y = float(obs["pose"][0]), float(obs["pose"][1])
        yaw = math.atan2(float(obs["pose"][4]), float(obs["pose"][3]))
        pitch = float(obs["pose"][5])
        plane = obs["map"].shape[1:]
        if self.bumped is None or self.bumped.shape != plane:
            self.bumped = np.zeros(plane, dtype=bool)
            self._visited = np.zeros(plane, dtype=bool)
        if info is not None and info.get("collided"):
            ahead = self._cell(x + cfg.step_m * math.cos(yaw), y + cfg.step_m * math.sin(yaw))
            if 0 <= ahead[0] < plane[0] and 0 <= ahead[1] < plane[1]:
                self.bumped[ahead] = True
            self.goal = None
            self._looking = []
        if self._looking:
            return self._looking.pop(0)
        band = obs["map"][env.body_layers(obs["pose"])]
        free_t = 0.5 * env.prior
        here = self._cell(x, y)
        blocked = (band > 0.5).any(axis=0) | self.bumped
        # Free: nothing believed occupied in the band, and most of it believed free (a camera above
        # the floor sees the band's lowest voxels near the robot seldom).
        free = ~blocked & ((band < free_t).mean(axis=0) >= 0.5)
        unknown = ~blocked & ~free
        res, origin = env.grid.resolution_m, env.grid.origin_m
        # Optimistic: a cell the belief does not hold blocked is passable if the body fits (the
        # band's lowest voxels near the robot lie below the camera's view); a bump is remembered.
        passable = passable_cells(blocked, ~blocked, res, origin[:2], cfg.robot_radius_m + self.clearance_m)
        dist, parent = dijkstra(passable, here)
        self._since_goal += 1
        if self.goal is None or self._since_goal > self.patience or not np.isfinite(dist[self.goal]):
            self._choose(free & ndimage.binary_dilation(unknown), passable, dist, unknown)
        if self.goal is None or self.goal == here:
            # Looked around here: goals within ``look_m`` are no goals any more.
            rr, cc = np.indices(self.bumped.shape)
            self._visited |= (rr - here[0]) ** 2 + (cc - here[1]) ** 2 <= (self.look_m / res) ** 2
            self.goal = None
            self._looking = self._arrival(yaw, pitch)
            return self._looking.pop(0)
        level = self._level(pitch)
        if level is not None:
            return level
        path = extract_path(parent, dist, self.goal)
        wx, wy = self._centre(*path[min(len(path) - 1, 3)])
        return self._steer(yaw, math.atan2(wy - y, wx - x))

    def _centre(self, row: int, col: int) -> tuple[float, float]:
        ox, oy, _ = self.env.grid.origin_m
        res = self.env.grid.resolution_m
        return ox + (col + 0.5) * res, oy + (row + 0.5) * res

    def _choose(self, frontier: np.ndarray, passable: np.ndarray, dist: np.ndarray, unknown: np.ndarray) -> None:
        """The passable cell nearest by path within ``reach_m`` of the frontier (step 1); without
        one (the band unseen all round, as in a corner), the nearest unknown one; or None."""
        self.goal, self._since_goal = None, 0
        res = self.env.grid.resolution_m
        open_ = passable & np.isfinite(dist) & ~self._visited
        near = (
            open_ & (ndimage.distance_transform_edt(~frontier) * res <= self.reach_m)
            if frontier.any()
            else open_ & False
        )
        for candidates in (near, open_ & unknown):
            if candidates.any():
                flat = np.flatnonzero(candidates.ravel())
                self.goal = divmod(int(flat[np.argmin(dist.ravel()[flat])]), dist.shape[1])
                return

    def _level(self, pitch: float) -> int | None:
        """While driving: the ground robot's camera level (3 tilts up, 4 down), or None."""
        cfg = self.env.config
        if cfg.platform != "ground" or abs(pitch) <= cfg.tilt_rad / 2.0:
            return None
        return 3 if pitch > 0.0 else 4

    def _arrival(self, yaw: float, pitch: float) -> list[int]:
        """The actions at a goal: a look-around (a subclass may aim at a chosen view instead)."""
        return self._look_around(pitch)

    def _look_around(self, pitch: float) -> list[int]:
        """At a goal: the camera up (the ground robot to its limit, the drone one step), a full
        turn, then back to level (step 3)."""
        cfg = self.env.config
        turns = max(1, math.ceil(2.0 * math.pi / cfg.turn_rad)) if cfg.turn_rad > 0 else 1
        if cfg.platform == "ground" and cfg.tilt_rad > 0:
            ups = max(0, round((pitch + cfg.max_tilt_rad) / cfg.tilt_rad))
            downs = round(cfg.max_tilt_rad / cfg.tilt_rad)  # from the limit back to level
            return [3] * ups + [1] * turns + [4] * downs
        return [3] + [1] * turns + [4]

    def _steer(self, yaw: float, bearing: float) -> int:
        error = (bearing - yaw + math.pi) % (2.0 * math.pi) - math.pi
        if abs(error) > self.env.config.turn_rad / 2.0:
            return 1 if error > 0 else 2
        return 0
