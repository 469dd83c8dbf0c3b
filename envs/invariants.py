"""What must hold after every step of an env, as checks that describe what they find.

The soak (``scripts/soak.py``, :mod:`agents.evaluation.soak`) runs them for a million steps and the stateful
fuzz tests after every accepted call; both report the strings these functions return (an empty
list is a pass). They read a slot of an :class:`envs.core.state.EpisodeState`, so the single env
and every slot of the vector env are checked alike.

- the belief: finite and within ``[p_min, p_max]``; the observation is its float32 copy;
- the robot: its disk overlaps no obstacle cell and stays in the grid;
- the info: every documented value finite (``log_loss_bits`` may be NaN before any region cell is
  observed), fractions in ``[0, 1]``, counters non-negative;
- the running sums: the whole map's entropy and the region's metrics equal a full recomputation
  (``rel`` relative; the cell counts exactly);
- an episode's ledger (:class:`EpisodeLedger`): the rewards sum to ``reward_scale`` times the
  entropy removed minus ``collision_penalty`` per collision, and the entropy removed is the entropy
  after the reset's scan minus the final entropy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from envs.core.state import METRIC_FIELDS, EpisodeState
from envs.core.step import INFO_COLUMNS
from envs.robot import capsule_hits, geometry_of

__all__ = [
    "EpisodeLedger",
    "belief_violations",
    "batch_violations",
    "info_violations",
    "pose_violations",
    "running_sum_violations",
    "slot_violations",
]

#: Info values that are fractions.
_FRACTIONS = ("coverage", "brier")
#: Info values that count.
_COUNTS = ("collisions", "steps")


def belief_violations(state: EpisodeState, i: int) -> list[str]:
    """Slot ``i``'s belief is finite, within its clamps, and the observation is its float32 copy
    at the map's window, known obstacle (``p_max``) around it."""
    grids = state.grids
    prob = state.belief(i).prob
    p_min, p_max = float(grids.p_min[i]), float(grids.p_max[i])
    out = []
    finite = np.isfinite(prob)
    if not finite.all():
        out.append(f"belief has {int((~finite).sum())} non-finite cells, first at {np.argwhere(~finite)[0].tolist()}")
    elif prob.min() < p_min or prob.max() > p_max:
        out.append(f"belief leaves [p_min, p_max] = [{p_min}, {p_max}]: min {prob.min()!r}, max {prob.max()!r}")
    obs = state.obs_map[i].reshape(state.canvas_shape)
    window = state.obs_window(i)
    if not np.array_equal(obs[window], prob.astype(np.float32)):
        out.append("the observation map is not the belief in float32")
    around = np.ones(state.canvas_shape, dtype=np.bool_)
    around[window] = False
    if not np.all(obs[around] == np.float32(p_max)):
        out.append("the observation's canvas around the map is not marked as known obstacle (p_max)")
    return out


def pose_violations(state: EpisodeState, i: int, radius_m: float) -> list[str]:
    """Slot ``i``'s robot is at a finite pose where its disk overlaps no obstacle cell (the env's exact test)."""
    x, y, th = (float(v) for v in state.pose[i])
    if not all(math.isfinite(v) for v in (x, y, th)):
        return [f"pose is not finite: {(x, y, th)}"]
    grid_map = state.maps[i]
    if capsule_hits(grid_map.occupied.ravel(), geometry_of(grid_map), x, y, x, y, radius_m):
        return [f"robot (radius {radius_m} m) at ({x:.6f}, {y:.6f}) overlaps an obstacle or leaves the grid"]
    return []


def info_violations(info: Mapping[str, Any]) -> list[str]:
    """One env's info dict (scalars) holds every documented key with a sound value."""
    out = []
    missing = [k for k in (*INFO_COLUMNS, "map_name") if k not in info]
    if missing:
        return [f"info lacks {missing}"]
    for key in INFO_COLUMNS:
        value = info[key]
        if key == "log_loss_bits" and isinstance(value, float) and math.isnan(value):
            continue  # documented: NaN before any region cell is observed
        if isinstance(value, (bool, np.bool_)):
            continue
        if not math.isfinite(float(value)):
            out.append(f"info[{key!r}] is not finite: {value!r}")
        elif key in _FRACTIONS and not 0.0 <= float(value) <= 1.0:
            out.append(f"info[{key!r}] = {value!r} is outside [0, 1]")
        elif key in _COUNTS and int(value) < 0:
            out.append(f"info[{key!r}] = {value!r} is negative")
        elif key in ("entropy_bits", "region_entropy_bits", "path_length_m") and float(value) < 0.0:
            out.append(f"info[{key!r}] = {value!r} is negative")
    if not isinstance(info["map_name"], str):
        out.append(f"info['map_name'] is not a str: {info['map_name']!r}")
    return out


def _close(a: float, b: float, rel: float) -> bool:
    return abs(a - b) <= rel * max(abs(a), abs(b), 1.0)


def running_sum_violations(state: EpisodeState, i: int, free_threshold: float, rel: float = 1e-9) -> list[str]:
    """Slot ``i``'s running entropy and region metrics equal a full recomputation (counts exactly)."""
    out = []
    full_h = state.belief(i).entropy()
    if not _close(float(state.entropy_bits[i]), full_h, rel):
        out.append(f"running entropy {state.entropy_bits[i]!r} != recomputed {full_h!r}")
    full = state.full_metrics(i, free_threshold)
    for k, name in enumerate(METRIC_FIELDS):
        running, exact = float(state.metrics[i, k]), float(full[k])
        same = running == exact if name in ("observed_cells", "covered_cells") else _close(running, exact, rel)
        if not same:
            out.append(f"running {name} {running!r} != recomputed {exact!r}")
    return out


def slot_violations(state: EpisodeState, i: int, radius_m: float) -> list[str]:
    """The per-step checks of slot ``i``: belief and pose."""
    return belief_violations(state, i) + pose_violations(state, i, radius_m)


def batch_violations(state: EpisodeState, radius_m: float) -> list[str]:
    """:func:`slot_violations` of every slot, the belief checked for all slots at once (the vector env)."""
    prob = state.grids.prob.reshape(state.n, -1)
    ok = np.isfinite(prob).all(axis=1)
    ok &= (prob.min(axis=1) >= state.grids.p_min) & (prob.max(axis=1) <= state.grids.p_max)
    ok &= (state.obs_map == prob.astype(np.float32)).all(axis=1)
    ok &= state.shape_rc.prod(axis=1) == prob.shape[1]  # a map smaller than the canvas is checked alone
    out = []
    for i in range(state.n):
        problems = pose_violations(state, i, radius_m) if ok[i] else slot_violations(state, i, radius_m)
        out += [f"slot {i}: {p}" for p in problems]
    return out


class EpisodeLedger:
    """Sums one episode's rewards, entropy removed and collisions, and checks them at its end.

    :param reward_scale: the env's ``reward_scale``.
    :param collision_penalty: the env's ``collision_penalty``.
    :param rel: relative tolerance of the sums.
    """

    def __init__(self, reward_scale: float, collision_penalty: float, rel: float = 1e-9) -> None:
        self.reward_scale = reward_scale
        self.collision_penalty = collision_penalty
        self.rel = rel
        self.start(math.nan)

    def start(self, entropy_bits: float) -> None:
        """A new episode whose reset left the map at ``entropy_bits``."""
        self.entropy0 = float(entropy_bits)
        self.rewards = 0.0
        self.removed = 0.0
        self.scale = 0.0  # the sum of absolute terms: the size of the rounding the sums may carry

    def add(self, reward: float, info: Mapping[str, Any]) -> None:
        """One step's reward and info."""
        self.rewards += float(reward)
        self.removed += float(info["entropy_removed_bits"])
        self.scale += abs(float(info["entropy_removed_bits"])) + 1.0

    def finish(self, info: Mapping[str, Any]) -> list[str]:
        """Check the episode that ended with ``info`` (its last step's)."""
        out = []
        expected = self.reward_scale * self.removed - self.collision_penalty * int(info["collisions"])
        tol = self.rel * (self.reward_scale * self.scale + self.collision_penalty * int(info["collisions"]) + 1.0)
        if abs(self.rewards - expected) > tol:
            out.append(
                f"episode rewards sum to {self.rewards!r}, expected {expected!r} "
                f"({self.reward_scale} x {self.removed!r} bits - {self.collision_penalty} x {info['collisions']})"
            )
        drop = self.entropy0 - float(info["entropy_bits"])
        if abs(self.removed - drop) > self.rel * (self.scale + abs(self.entropy0)):
            out.append(f"entropy removed sums to {self.removed!r} bits, the map's entropy fell by {drop!r}")
        return out
