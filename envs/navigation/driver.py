"""Navigation on the belief: reading it, keeping a goal, following a path to it, blacklisting.

Each step a :class:`Navigator` (the base of the planning agents and of the view env's driver)
classifies the belief (:mod:`envs.navigation.gridplan`), runs Dijkstra from the robot's cell, and
checks its goal. The goal is kept until it is reached, stops being worth
it (:meth:`Navigator.goal_is_useful`), becomes unreachable, or the remaining path has not
shrunk for ``stall_steps`` steps (or the robot bumped into unseen obstacles twice on the way); all
but the second put the goal on a blacklist (a reached goal whose frontier is still there cannot be
resolved from there). A new goal comes from :meth:`Navigator.choose_goal`.
When no goal is left, the blacklist is cleared and the choice repeated (the map has changed since
those goals failed, so the agent does not stop while something reachable is left); if there is
still none, the agent is :attr:`~Navigator.done` and turns in place.

Every cell the robot's body has swept is known free and never blocks a move, whatever the belief
or a bump says (:mod:`envs.navigation.body`): the robot's own pose and the way it came are always feasible
in the belief it plans on. A bump marks the cells ahead as occupied, except those.

On top of these rules, a livelock guard (:mod:`envs.navigation.livelock`) watches the outcome: no progress
in entropy, pose or goal distance for ``livelock_steps`` steps is a stall, which blacklists the
goal, forgets the bumps and replans; ``max_stalls`` stalls in a row make the agent give up
(``done``) until progress resumes.

The path is re-extracted from the fresh Dijkstra tree every step (so it follows the map as it is
learnt) and is steered along with a lookahead point: discrete actions turn until the heading is
within half a turn step of it, then drive forward unless the belief says the step would collide;
continuous actions steer proportionally and slow down for large heading errors.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from envs.maps import GridMap, MapFrame
from envs.navigation.body import BodyMemory
from envs.navigation.gridplan import PlanOptions, dijkstra, extract_path, passable_cells
from envs.navigation.livelock import ProgressMonitor, belief_entropy_bits
from envs.robot import Action, capsule_hits, move
from envs.unwrapped import RobotSeat, planning_env

__all__ = ["Belief", "Goal", "Navigator"]


@dataclass
class Belief:
    """One step's view of the map, shared by goal selection and path following.

    :param prob: belief, float64 ``(rows, cols)``.
    :param free: believed free (or stood on).
    :param occupied: believed occupied.
    :param unknown: neither.
    :param passable: where the robot's centre may go.
    :param dist_m: path length from the robot's cell, ``inf`` where unreachable.
    :param parent: Dijkstra tree (flat indices).
    :param cell: the robot's cell ``(row, col)``.
    :param pose: ``(x_m, y_m, heading_rad)``.
    :param blocking: what the robot's moves are checked against: believed occupied, except where it
        has stood (None: ``occupied``).
    """

    prob: np.ndarray
    free: np.ndarray
    occupied: np.ndarray
    unknown: np.ndarray
    passable: np.ndarray
    dist_m: np.ndarray
    parent: np.ndarray
    cell: tuple[int, int]
    pose: tuple[float, float, float]
    blocking: np.ndarray = None  # type: ignore[assignment]  # None is replaced by occupied just below

    def __post_init__(self) -> None:
        if self.blocking is None:
            self.blocking = self.occupied


@dataclass
class Goal:
    """Where the agent is going: a cell, optionally a heading to face there, and bookkeeping."""

    cell: tuple[int, int]
    heading_rad: float | None = None
    value: float = 0.0
    best_dist_m: float = math.inf
    stalled: int = 0
    bumps: int = 0


class Navigator(ABC):
    """Goal keeping and path following on the belief (module docstring): the base of the planning
    agents (:class:`agents.planning.planner.PlanningAgent`) and of the view env's driver
    (:class:`envs.navigation.candidates.ViewDriver`). A subclass chooses the goals.

    :param env: the env (or a wrapper of it) the navigator acts in.
    :param options: planning settings; defaults documented in :class:`envs.navigation.gridplan.PlanOptions`.
    """

    def __init__(self, env: gym.Env | RobotSeat, options: PlanOptions | None = None) -> None:
        self.env = planning_env(env)
        self.action_space = self.env.action_space
        self.rng = np.random.default_rng()
        if options is None:
            options = PlanOptions()
        if not isinstance(options, PlanOptions):
            raise TypeError(f"options must be an envs.navigation.gridplan.PlanOptions, got {type(options).__name__}")
        self.options = options
        cfg = self.env.config
        self.free_threshold = cfg.free_threshold if options.free_threshold is None else options.free_threshold
        if not self.free_threshold < options.occupied_threshold:
            raise ValueError(
                f"free_threshold ({self.free_threshold}) must be below "
                f"occupied_threshold ({options.occupied_threshold})"
            )
        self.radius_m = cfg.robot_radius_m
        # The pose arrives in float32: a robot the env put exactly one radius from a wall can look a
        # few 1e-7 m inside it, and every check at the full radius would then say it is stuck.
        self.check_radius_m = self.radius_m - 1e-5
        sensor = cfg.sensor
        self.blind_m = sensor.z_min_m + self.radius_m if sensor.z_min_m > self.radius_m else 0.0
        self.full_view = sensor.fov_rad >= 2.0 * math.pi - 1e-9
        self._max_move_m = cfg.step_m if not cfg.continuous else cfg.v_max_mps * cfg.dt_s
        rows, cols = self.env.map_shape
        self._set_frame(MapFrame(0, 0, rows, cols, self.env.origin_m, self.env.resolution_m))
        self._reset_state()

    def _set_frame(self, frame: MapFrame) -> None:
        """Plan on a map of ``frame``'s geometry: the env's settings' until an episode states its own
        (with ``map_sources`` each episode's map has its own shape, origin and resolution)."""
        self.frame = frame
        self.resolution_m, self.origin_m, self.shape = frame.resolution_m, frame.origin_m, (frame.rows, frame.cols)
        opts = self.options
        self.body = BodyMemory(self.shape, self.resolution_m, self.origin_m, self.radius_m, self._max_move_m)
        self.monitor = ProgressMonitor(
            self.shape, opts.livelock_steps, opts.max_stalls, opts.progress_bits, opts.progress_m
        )

    def follow_episode(self) -> None:
        """Take the geometry of the env's current episode, and forget the last episode if it differs
        (a new map of ``map_sources``). :meth:`act` calls it first."""
        frame = self.env.frame
        if frame != self.frame:
            self._set_frame(frame)
            self._reset_state()

    # ---------------------------------------------------------------- interface
    def reset(self, seed: int | None = None) -> None:
        """Forget the last episode; ``seed`` makes the navigator's own random choices repeatable."""
        self.rng = np.random.default_rng(seed)
        self._reset_state()

    def _reset_state(self) -> None:
        self.goal: Goal | None = None
        self.blacklist: list[tuple[float, float]] = []
        self.body.reset()
        self._done = False
        self.decisions = 0
        self.decision_times_s: list[float] = []  # time of each goal choice (read_belief not included)
        self.last_path: np.ndarray = np.zeros((0, 2), dtype=np.int64)
        self._maneuver: float | None = None
        self.monitor.reset()

    @property
    def visited(self) -> np.ndarray:
        """Cells the robot's body has swept this episode: known free (:mod:`envs.navigation.body`)."""
        return self.body.visited

    @property
    def bumped(self) -> np.ndarray:
        """Cells blamed for blocked moves: occupied for planning (:mod:`envs.navigation.body`)."""
        return self.body.bumped

    @property
    def livelocks(self) -> int:
        """Stalls the livelock guard has seen this episode."""
        return self.monitor.total_stalls

    @property
    def done(self) -> bool:
        return self._done

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any] | None = None) -> Any:
        self.follow_episode()
        if info is not None and info.get("collided"):
            self._note_bump(obs)
        belief = self.read_belief(obs)
        goal = self.goal
        self.monitor.observe(
            belief_entropy_bits(belief.prob),
            belief.cell,
            None if goal is None else goal.cell,
            math.inf if goal is None else float(belief.dist_m[goal.cell]),
            active=goal is not None,
        )
        if self.monitor.stalled():
            self._recover()
        if self.monitor.given_up:
            self.goal, self._done = None, True
            self.last_path = np.zeros((0, 2), dtype=np.int64)
            return self._spin()
        if not self._keep_goal(belief):
            self.goal = self._next_goal(belief)
            self._maneuver = None
        if self.goal is None and "teammates" in obs:
            self.goal = self._make_way(obs, belief)
        if self.goal is None:
            self._done = True
            self.last_path = np.zeros((0, 2), dtype=np.int64)
            return self._spin()
        self._done = False
        return self._follow(belief)

    def _recover(self) -> None:
        """A stall (:mod:`envs.navigation.livelock`): blacklist the goal, forget the bumps, replan from scratch."""
        if self.goal is not None:
            self._blacklist(self.goal)
        self.goal = None
        self._maneuver = None
        self.body.forget_bumps()  # the agent's guesses from bumps, not the sensor's evidence
        self.monitor.note_stall()

    # ------------------------------------------------------ for the subclasses
    @abstractmethod
    def choose_goal(self, belief: Belief, allowed: np.ndarray) -> Goal | None:
        """A new goal among the reachable passable cells where ``allowed`` is True, or None."""

    def goal_is_useful(self, belief: Belief, goal: Goal) -> bool:
        """Whether the current goal is still worth going to (before it is reached)."""
        return True

    # ---------------------------------------------------------------- belief
    def read_belief(self, obs: dict[str, np.ndarray]) -> Belief:
        """Classify the observed belief and run Dijkstra from the robot's cell."""
        canvas = self.env.map_shape
        if np.shape(obs["map"]) != (1, *canvas):
            raise ValueError(f"obs['map'] must have shape (1, {canvas[0]}, {canvas[1]}), got {np.shape(obs['map'])}")
        prob = np.asarray(obs["map"][0][self.frame.window], dtype=np.float64)  # the episode's own map
        x, y, c, s = (float(v) for v in obs["pose"])
        pose = (x, y, math.atan2(s, c))
        res = self.resolution_m
        cell = (
            min(max(math.floor((y - self.origin_m[1]) / res), 0), self.shape[0] - 1),
            min(max(math.floor((x - self.origin_m[0]) / res), 0), self.shape[1] - 1),
        )
        self.body.observe(pose)
        occupied = (prob > self.options.occupied_threshold) | self.bumped
        free = ((prob < self.free_threshold) | self.visited) & ~self.bumped
        if self.blind_m > 0.0:
            # The sensor cannot see closer than z_min: unknown cells there count as free for moving
            # (a camera with a 0.5 m minimum range would otherwise never dare its first step).
            free |= self.disk_cells(x, y, self.blind_m) & ~occupied
        unknown = ~occupied & ~free
        blocking = occupied & ~self.visited
        passable = passable_cells(blocking, free, res, self.origin_m, self.radius_m + self.options.clearance_m)
        if "teammates" in obs:  # a team's robot (envs.multi): keep a body and the clearance from teammates
            passable = self._clear_of_teammates(passable, obs, cell)
        dist, parent = dijkstra(passable, cell)
        return Belief(prob, free, occupied, unknown, passable, dist * res, parent, cell, pose, blocking)

    def _clear_of_teammates(
        self, passable: np.ndarray, obs: dict[str, np.ndarray], cell: tuple[int, int]
    ) -> np.ndarray:
        """``passable`` without the cells within two radii and the clearance of a teammate the
        robot knows where it is (``obs["teammates"]``, ``obs["teammates_known"]``), for this plan
        alone: a teammate moves on, so nothing of it is remembered. The robot's own cell stays as
        it was, so that a robot beside a teammate can still back away."""
        teammates = np.asarray(obs["teammates"])
        known = np.asarray(obs.get("teammates_known", np.ones(len(teammates))))
        reach = 2.0 * self.radius_m + self.options.clearance_m
        own = passable[cell]
        out = passable.copy()
        for (x, y, *_), seen in zip(teammates, known, strict=True):
            if seen > 0:
                out &= ~self.disk_cells(float(x), float(y), reach)
        out[cell] = own
        return out

    def _make_way(self, obs: dict[str, np.ndarray], belief: Belief) -> Goal | None:
        """A team's robot that has no goal it can reach, but would have one were its teammates not
        in the way (two robots in a corridor too narrow to pass, each bound past the other): the
        robot of the higher number makes way, going to the cell it can reach farthest from its
        teammates of lower numbers, while the lowest waits where it is. Robots are numbered, so
        two never both make way or both wait; the next step plans again, for real goals first."""
        robot = int(getattr(self.env, "robot", 0))
        teammates = np.asarray(obs["teammates"])[:robot]  # the teammates of lower numbers come first
        known = np.asarray(obs.get("teammates_known", np.ones(len(obs["teammates"]))))[:robot]
        lower = teammates[known > 0]
        if robot == 0 or len(lower) == 0:
            return None
        alone = self.read_belief({k: v for k, v in obs.items() if k not in ("teammates", "teammates_known")})
        if self.choose_goal(alone, self.allowed_targets(alone)) is None:
            return None  # nothing left to go to, teammates or not
        reach = np.isfinite(belief.dist_m) & belief.passable
        rows, cols = np.nonzero(reach)
        if rows.size == 0:
            return None
        xs, ys = self.cell_centre((rows, cols))
        away = np.min(np.hypot(xs[:, None] - lower[None, :, 0], ys[:, None] - lower[None, :, 1]), axis=1)
        i = int(np.argmax(away))
        return Goal(cell=(int(rows[i]), int(cols[i])))

    def _note_bump(self, obs: dict[str, np.ndarray]) -> None:
        """The last move hit something the belief does not show (e.g. in a camera's blind zone):
        the cells ahead, except those the robot's body has swept, count as occupied from now on."""
        if self.goal is not None:
            self.goal.bumps += 1
        x, y, c, s = (float(v) for v in obs["pose"])
        self.body.note_bump((x, y, math.atan2(s, c)), self.env.config.step_m)

    def disk_cells(self, x: float, y: float, r: float) -> np.ndarray:
        """Bool mask of the cells whose centre lies within ``r`` of ``(x, y)``."""
        res, (ox, oy) = self.resolution_m, self.origin_m
        out = np.zeros(self.shape, dtype=bool)
        r0, r1 = math.floor((y - r - oy) / res), math.floor((y + r - oy) / res)
        c0, c1 = math.floor((x - r - ox) / res), math.floor((x + r - ox) / res)
        rows = np.arange(max(r0, 0), min(r1, self.shape[0] - 1) + 1)
        cols = np.arange(max(c0, 0), min(c1, self.shape[1] - 1) + 1)
        if rows.size and cols.size:
            cy = oy + (rows + 0.5) * res
            cx = ox + (cols + 0.5) * res
            out[rows[:, None], cols[None, :]] = (cy[:, None] - y) ** 2 + (cx[None, :] - x) ** 2 <= r * r
        return out

    def cell_centre(self, cell: tuple[Any, Any]) -> tuple[Any, Any]:
        """World ``(x, y)`` of a cell's centre (``(row, col)`` ints, or arrays of rows and of cols)."""
        res = self.resolution_m
        return self.origin_m[0] + (cell[1] + 0.5) * res, self.origin_m[1] + (cell[0] + 0.5) * res

    def allowed_targets(self, belief: Belief) -> np.ndarray:
        """Reachable passable cells not within ``blacklist_radius_m`` of a blacklisted goal."""
        allowed = belief.passable & np.isfinite(belief.dist_m)
        if self.blacklist:
            rows, cols = np.indices(self.shape)
            xs, ys = self.cell_centre((rows, cols))
            for bx, by in self.blacklist:
                allowed &= (xs - bx) ** 2 + (ys - by) ** 2 > self.options.blacklist_radius_m**2
        return allowed

    # ------------------------------------------------------------------ goals
    def _keep_goal(self, belief: Belief) -> bool:
        goal = self.goal
        if goal is None:
            return False
        d = belief.dist_m[goal.cell]
        if not np.isfinite(d) or not belief.passable[goal.cell]:
            self._blacklist(goal)
            return False
        gx, gy = self.cell_centre(goal.cell)
        x, y, th = belief.pose
        if math.hypot(gx - x, gy - y) <= self.options.goal_tolerance_m:
            if goal.heading_rad is None or abs(_wrap(goal.heading_rad - th)) <= self._heading_tolerance():
                # Reached: whatever is still unknown next to it cannot be seen from here.
                self._blacklist(goal)
                return False
            return True
        if d < goal.best_dist_m - 1e-9:
            goal.best_dist_m, goal.stalled = d, 0
        else:
            goal.stalled += 1
        if goal.stalled >= self.options.stall_steps or goal.bumps >= 2:
            self._blacklist(goal)
            return False
        return self.goal_is_useful(belief, goal)

    def _blacklist(self, goal: Goal) -> None:
        self.blacklist.append(self.cell_centre(goal.cell))

    def _next_goal(self, belief: Belief) -> Goal | None:
        self.decisions += 1
        t0 = time.perf_counter()
        goal = self.choose_goal(belief, self.allowed_targets(belief))
        if goal is None and self.blacklist:
            self.blacklist.clear()  # retry once before giving up: the map has changed since
            goal = self.choose_goal(belief, self.allowed_targets(belief))
        if goal is not None:
            goal.best_dist_m = float(belief.dist_m[goal.cell])
        self.decision_times_s.append(time.perf_counter() - t0)
        return goal

    # ------------------------------------------------------------- following
    def _heading_tolerance(self) -> float:
        cfg = self.env.config
        return 0.5 * cfg.turn_rad + 1e-6 if not cfg.continuous else 0.2

    def _spin(self) -> Any:
        return Action.LEFT if not self.env.config.continuous else np.array([-1.0, 1.0], dtype=np.float32)

    def _waypoint(self, belief: Belief) -> tuple[float, float]:
        """The path point ``lookahead_m`` ahead that the robot can drive to straight (the next cell's
        centre if none is, the goal's at the goal cell)."""
        goal = self.goal
        assert goal is not None  # act() drives only towards a chosen goal
        path = extract_path(belief.parent, belief.dist_m, goal.cell)
        self.last_path = path
        x, y, _ = belief.pose
        geom = (self.shape[0], self.shape[1], self.origin_m[0], self.origin_m[1], self.resolution_m)
        flat = belief.blocking.ravel()
        best = None
        for row, col in path[1:]:
            px, py = self.cell_centre((int(row), int(col)))
            if math.hypot(px - x, py - y) > self.options.lookahead_m and best is not None:
                break
            if capsule_hits(flat, geom, x, y, px, py, self.check_radius_m):
                break
            best = (px, py)
        if best is None:
            return self.cell_centre(goal.cell) if len(path) <= 1 else self.cell_centre((path[1][0], path[1][1]))
        return best

    def _follow(self, belief: Belief) -> Any:
        cfg = self.env.config
        x, y, th = belief.pose
        goal = self.goal
        assert goal is not None  # act() drives only towards a chosen goal
        gx, gy = self.cell_centre(goal.cell)
        if math.hypot(gx - x, gy - y) <= self.options.goal_tolerance_m:
            target = th if goal.heading_rad is None else goal.heading_rad  # face the goal heading
            return self._turn_towards(_wrap(target - th))
        wx, wy = self._waypoint(belief)
        err = _wrap(math.atan2(wy - y, wx - x) - th)
        if cfg.continuous:
            return self._velocity(err, math.hypot(wx - x, wy - y), belief)
        if self._maneuver is not None:  # a detour heading chosen when the straight step was blocked
            err = _wrap(self._maneuver - th)
            if abs(err) > self._heading_tolerance():
                return self._turn_towards(err)
            self._maneuver = None
        if abs(err) > self._heading_tolerance():
            return self._turn_towards(err)
        belief_map = GridMap(belief.blocking, self.resolution_m, self.origin_m, name="belief")
        if not move(belief_map, belief.pose, cfg.step_m, 0.0, self.check_radius_m)[1]:
            return Action.FORWARD
        # Blocked: of the headings one to three turns away, take the free step that ends nearest the
        # waypoint, and commit to it (else the heading test above would turn straight back).
        best, best_d = None, math.inf
        for j in (1, -1, 2, -2, 3, -3):
            heading = th + j * cfg.turn_rad
            (nx, ny, _), hit = move(belief_map, (x, y, heading), cfg.step_m, 0.0, self.check_radius_m)
            d = math.hypot(wx - nx, wy - ny)
            if not hit and d < best_d - 1e-9:
                best, best_d = heading, d
        self._maneuver = _wrap(best) if best is not None else _wrap(th + math.pi)
        return self._turn_towards(_wrap(self._maneuver - th))

    def _turn_towards(self, err: float) -> Any:
        cfg = self.env.config
        if cfg.continuous:
            return self._velocity(err, 0.0)
        return Action.LEFT if err > 0.0 else Action.RIGHT

    def _velocity(self, err: float, distance_m: float, belief: Belief | None = None) -> np.ndarray:
        """Normalised ``(linear, angular)`` action that turns by ``err`` and drives at most ``distance_m``.

        With ``belief``, the speed is halved until the arc is free in the belief (at ``v_min_mps``,
        0 by default, the robot only turns, which cannot collide): the discrete follower never
        steps into what it believes occupied, and neither may the continuous one.
        """
        cfg = self.env.config
        omega = max(-1.0, min(1.0, err / (cfg.dt_s * cfg.omega_max_radps))) if cfg.omega_max_radps > 0 else 0.0
        v = 0.0
        if abs(err) < math.pi / 4:
            v = min(cfg.v_max_mps, distance_m / cfg.dt_s) * math.cos(err)
        v = max(cfg.v_min_mps, min(cfg.v_max_mps, v))
        if belief is not None and v > cfg.v_min_mps:
            belief_map = GridMap(belief.blocking, self.resolution_m, self.origin_m, name="belief")
            turn = omega * cfg.omega_max_radps * cfg.dt_s
            while v > cfg.v_min_mps and move(belief_map, belief.pose, v * cfg.dt_s, turn, self.check_radius_m)[1]:
                v = 0.5 * v if v * cfg.dt_s > 0.005 else cfg.v_min_mps
        span = cfg.v_max_mps - cfg.v_min_mps
        a0 = 2.0 * (v - cfg.v_min_mps) / span - 1.0 if span > 0 else 0.0
        return np.array([a0, omega], dtype=np.float32)


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))
