"""The livelock guard every planning agent inherits: no net progress for a while is a stall.

A planner can keep choosing actions that change nothing: turning in place because every step looks
blocked, or going back and forth between goals it can never resolve. Each rule of a planner has
its own exit (a goal that stops getting closer is blacklisted), but a loop that runs through
several rules escapes them all, so :class:`ProgressMonitor` watches the outcome instead of the
rules. Progress is any of:

- **entropy**: the belief's entropy (bits, the whole map) fell at least ``progress_bits`` below
  its value at the last progress;
- **pose**: the robot's centre entered a grid cell it had never been in this episode;
- **goal distance**: the path length to the current goal fell at least ``progress_m`` below the
  shortest it had been for that goal cell since the last entropy or pose progress (remembered per
  cell, so alternating between two goals is no progress).

``livelock_steps`` steps without progress while the agent has a goal are a *stall* (an agent
that is done turns in place on purpose). The agent then blacklists its goal,
forgets the obstacles it inferred from bumps (they are the agent's guesses, not the sensor's) and
replans: :meth:`envs.navigation.driver.Navigator._recover`. After ``max_stalls`` stalls with no
entropy or pose progress between them the agent gives up: it is ``done`` and turns in place until
entropy or pose progress resumes (a narrow sensor may see something new while turning). Entropy
and new cells are finite (the entropy is bounded below, the cells are countable), so the agent
cannot make them forever without reaching something; goal-distance progress alone resets the
count of steps but not the count of stalls.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ProgressMonitor", "belief_entropy_bits"]


def belief_entropy_bits(prob: np.ndarray) -> float:
    """Entropy in bits of a belief map (cells independent); values are clipped away from 0 and 1."""
    p = np.clip(np.asarray(prob, dtype=np.float64), 1e-15, 1.0 - 1e-15)
    return float(-(p * np.log2(p) + (1.0 - p) * np.log2(1.0 - p)).sum())


class ProgressMonitor:
    """Counts the steps since the last progress (module docstring) and the stalls in a row.

    :param shape: the map's ``(rows, cols)``.
    :param livelock_steps: steps without progress that make a stall.
    :param max_stalls: stalls in a row (no entropy or pose progress between them) before giving up.
    :param progress_bits: entropy drop that counts as progress.
    :param progress_m: drop of the goal's path length that counts as progress.
    """

    def __init__(
        self, shape: tuple[int, int], livelock_steps: int, max_stalls: int, progress_bits: float, progress_m: float
    ) -> None:
        self.shape = shape
        self.livelock_steps = livelock_steps
        self.max_stalls = max_stalls
        self.progress_bits = progress_bits
        self.progress_m = progress_m
        self.reset()

    def reset(self) -> None:
        """A new episode: nothing seen, nothing stalled."""
        self.been = np.zeros(self.shape, dtype=bool)  # cells the robot's centre has been in
        self.entropy_bits = math.inf
        self.goal_best_m: dict[tuple[int, int], float] = {}
        self.idle_steps = 0  # steps since the last progress
        self.stalls = 0  # stalls since the last entropy or pose progress
        self.total_stalls = 0

    @property
    def given_up(self) -> bool:
        """True after ``max_stalls`` stalls with no entropy or pose progress since."""
        return self.stalls >= self.max_stalls

    def observe(
        self,
        entropy_bits: float,
        cell: tuple[int, int],
        goal_cell: tuple[int, int] | None,
        goal_dist_m: float,
        active: bool = True,
    ) -> str | None:
        """Record one step; return the kind of progress made (``"entropy"``, ``"pose"``, ``"goal"``) or None.

        :param entropy_bits: the belief's entropy now.
        :param cell: the robot's cell now.
        :param goal_cell: the goal held since the last step (None: none).
        :param goal_dist_m: the path length to it now (``inf`` if unreachable).
        :param active: whether the agent was trying to get somewhere (it had a goal); a step of an
            agent that is done records progress but is not idle.
        """
        kind = None
        if entropy_bits <= self.entropy_bits - self.progress_bits:
            kind = "entropy"
        if not self.been[cell]:
            self.been[cell] = True
            kind = kind or "pose"
        if kind is not None:
            self.entropy_bits = min(self.entropy_bits, entropy_bits)
            self.goal_best_m.clear()
            self.stalls = 0
        elif goal_cell is not None and math.isfinite(goal_dist_m):
            best = self.goal_best_m.get(goal_cell, math.inf)
            if goal_dist_m <= best - self.progress_m:
                self.goal_best_m[goal_cell] = goal_dist_m
                # The first sight of a goal sets its mark; only getting closer than that is progress.
                kind = "goal" if math.isfinite(best) else None
        if kind is not None:
            self.idle_steps = 0
        elif active:
            self.idle_steps += 1
        return kind

    def stalled(self) -> bool:
        """True when the last ``livelock_steps`` steps made no progress."""
        return self.idle_steps >= self.livelock_steps

    def note_stall(self) -> None:
        """The agent has reacted to a stall: start counting anew."""
        self.idle_steps = 0
        self.stalls += 1
        self.total_stalls += 1
