"""The team env: robots on one exact map behind PettingZoo's Parallel API (:class:`TeamEnv`,
made by :func:`envs.multi.parallel_env`, its AEC form by :func:`envs.multi.env`).

The agents are ``robot_0 ... robot_{k-1}``, disk robots of the single env's body, sensor and
actions, on one map with **one shared belief**. A step moves every robot once, in robot order,
then fuses every robot's scan into the one exact map, in robot order: the exact ISM's update is
exact for each scan given the belief before it, whatever pose the scan was taken from, so a team
shares one map with no approximation. A robot whose move would hit a wall or come within a body
of a teammate stays where it was (its heading too) and counts a collision; two robots never
overlap at the end of a step. The lidar sees the map, not the teammates: the map being explored
is static, and a teammate is not part of it.

With one robot the env is the single env (``ActiveMappingEnv``) bit for bit: the same draws, the
same readings, the same belief, observation and reward (tested).

**How it runs.** The team is a :class:`envs.core.Simulator` of one slot, the map's; each robot's
move and scan is one call of the single env's step kernel with that robot's pose put into the
slot, so every scan goes through the same exact update, readings from one seeded stream (robot
0's first, then robot 1's, ...). The teammate check runs before a robot's call: a blocked robot's
call is a move of length zero.

**Observation** per robot, a ``Dict``:

- ``"map"``: the shared belief, float32 ``(1, rows, cols)`` (the single env's);
- ``"pose"``: the robot's own ``(x_m, y_m, cos heading, sin heading)``, float32;
- ``"teammates"``: float32 ``(k - 1, 4)``, the other robots' poses in the same form, in robot
  order (robot 2 sees robots 0, 1, 3, ...);
- ``"teammates_known"``: float32 ``(k - 1,)``, 1 where that pose is the teammate's pose now.

**Own maps** (``comm_range_m=d``): each robot observes a map of its own instead, and the
teammates as it last met them (zeros, and ``teammates_known`` 0, for one it has not met or does
not meet now). A robot's map holds its own scans, fused as it takes them, and those of the
teammates it has been within ``d`` of: at the end of every step (and of the reset) each pair
within range hands over the scans of its own the other has not fused, in the order they were
taken (direct contact; a robot does not relay what it heard). What is exact: every fusion is the
exact update of one scan given the map it goes into, as in the shared map. What is not: the
result depends on the order of fusion (each update is exact given the marginals before it, not
given the history), and a robot's map takes a teammate's scans after its own, where the shared
map takes them in robot order: with ``d = inf`` robot 0's map is the shared map, the others
differ from it where their scans and earlier robots' overlap (by hundredths of probability in a
test run), and with a short range by the scans not yet heard as well. The rewards,
coverage and the other metrics are the shared map's in both modes, the record a base station
that heard every scan would keep; ``own_grids`` holds each robot's map.

**Reward** (``reward=``): ``"team"`` (default), every robot gets the team's reward, the entropy
the step's scans removed together times ``reward_scale``; ``"individual"``, each robot the entropy
its own scan removed (given the scans before it in the step). Either way a collision's penalty is
charged to the robot that collided alone.

**Termination** for every robot at once, when the team's coverage or the region's entropy meet
the single env's goals; **truncation** after ``max_steps`` team steps. The region (coverage,
entropy) is what robot 0 can reach from its start; every start lies in it.

**Starts**: drawn from the env's stream, robot 0's as the single env draws its start, the others
at cell centres robot 0 can reach, each at least a body (one diameter of free space) from the
robots placed before it; or given, ``options={"start_poses": [(x, y[, heading]), ...]}``, one per
robot, each inside the map and clear of walls, no two overlapping, all reachable from the first.

**Info** per robot: the single env's keys for the team (``coverage``, ``entropy_bits``,
``region_entropy_bits``, ``entropy_removed_bits`` of the whole step, ``collisions`` and
``path_length_m`` summed over the robots, ``steps`` the team's, ...) but ``collided``, the
robot's own, with ``blocked_by_teammate`` (its move was stopped by a teammate, not a wall), and
the robot's ``robot_collisions``, ``robot_path_length_m``, ``robot_entropy_removed_bits``;
and the team's ``overlap``: of the region's cells some robot's scan has updated, the fraction
that more than one robot's scans have (Explore-Bench's overlap ratio).

**Actions**: a dict with one action for every agent in ``env.agents``, each as the single env
takes it. A missing agent, an agent that is not (or no longer) in ``env.agents`` or a bad action
is refused before any robot moves (PettingZoo leaves the choice to the env; a silent no-op would
hide a policy's bug).

**Attributes**: ``poses`` (float64 ``(k, 3)``), ``robot_collisions``, ``robot_path_length_m``,
``robot_readings_m`` (each robot's last scan), ``observed_by`` (bool ``(k, cells)``, the cells
each robot's scans updated), ``overlap``, ``grid`` (the shared belief), ``map`` (the truth),
``sim``, the simulator of one slot, and its settings and geometry by the single env's names
(``config``, ``episodes``, ``folder``, ``map_shape``, ...).

**Reset options**: the single env's ``map`` and ``map_index``, and ``start_poses``. Unknown
keys are ignored with a warning naming them, not refused as the single env does: PettingZoo's
``parallel_api_test`` resets with an option of its own (``{"options": 1}``).
"""

from __future__ import annotations

import functools
import math
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from envs.config import EnvConfig
from envs.core.episodes import RESET_OPTIONS, decode_actions, draw_frame, frame_caption, ray_drawing
from envs.core.simulator import ShellAttributes, Simulator, SlotView, run_step
from envs.core.step import SCAN_ONLY
from envs.maps import GridMap, MapFrame, ReachableRegion, check_start
from envs.render import HumanViewer
from envs.robot import MAX_CHORD_RAD, disk_fits, move_kernel
from envs.unwrapped import RobotSeat
from ism import OccupancyGrid, update_scan
from ism._checks import check_finite_scalar, check_positive_int
from ism.scratch import SCRATCH_ORDER

__all__ = ["TEAM_OPTIONS", "TEAM_REWARDS", "TeamEnv"]

#: Frames per second of ``render_mode="human"``, the single env's.
RENDER_FPS = 10

#: The ``reward`` settings: the team's entropy removed for every robot, or each robot's own.
TEAM_REWARDS = ("team", "individual")

#: The team env's reset options: the single env's, with one start per robot instead of one.
TEAM_OPTIONS = tuple(o for o in RESET_OPTIONS if o != "start_pose") + ("start_poses",)


class TeamEnv(ShellAttributes, ParallelEnv):
    """``n_robots`` robots exploring one map into one shared exact belief (the module's docstring).

    :param n_robots: robots in the team, at least 1; more than the map holds is refused at the
        reset that draws their starts.
    :param reward: ``"team"`` or ``"individual"`` (:data:`TEAM_REWARDS`).
    :param comm_range_m: None (default): one shared map. A range in metres (``math.inf`` allowed):
        each robot observes its own map instead, holding its own scans and those of the teammates
        it has been within this range of (the module's docstring).
    :param render_mode: None, ``"rgb_array"`` or ``"human"`` (:meth:`render`).
    :param config: an :class:`envs.EnvConfig` or a dict of its fields; keyword arguments override it.
    """

    metadata: dict[str, Any] = {
        "name": "exactmap_team_v0",
        "render_modes": ["human", "rgb_array"],
        "is_parallelizable": True,
        "render_fps": RENDER_FPS,
    }

    def __init__(
        self,
        n_robots: int = 2,
        reward: str = "team",
        comm_range_m: float | None = None,
        render_mode: str | None = None,
        config: EnvConfig | dict | None = None,
        **settings: Any,
    ) -> None:
        self.n_robots = k = check_positive_int(n_robots, "n_robots")
        if reward not in TEAM_REWARDS:
            raise ValueError(f"reward must be one of {list(TEAM_REWARDS)}, got {reward!r}")
        if comm_range_m is not None:
            if isinstance(comm_range_m, (int, float, np.integer, np.floating)) and comm_range_m == math.inf:
                comm_range_m = math.inf
            else:
                comm_range_m = check_finite_scalar(comm_range_m, "comm_range_m", nonnegative=True)
        #: None: one shared map; else each robot's own map, shared with teammates within this range.
        self.comm_range_m = comm_range_m
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.reward = reward
        self.render_mode = render_mode
        self.sim = sim = Simulator(EnvConfig.from_kwargs(config, **settings), 1)
        #: Each robot's path this episode, world ``(x, y)`` oldest first; kept with a render mode.
        self.trails: list[list[tuple[float, float]]] = [[] for _ in range(n_robots)]
        self._viewer: HumanViewer | None = None
        self.possible_agents = [f"robot_{r}" for r in range(k)]
        self.agents: list[str] = []
        single_obs, self._action_space = sim.episodes.spaces()
        pose = cast(spaces.Box, single_obs["pose"])
        self._observation_space = spaces.Dict(
            {
                "map": single_obs["map"],
                "pose": pose,
                "teammates": spaces.Box(
                    np.tile(pose.low, (k - 1, 1)), np.tile(pose.high, (k - 1, 1)), dtype=np.float32
                ),
                "teammates_known": spaces.Box(0.0, 1.0, (k - 1,), np.float32),
            }
        )
        cfg = sim.config
        self._moves = decode_actions(cfg, np.arange(3), 3) if not cfg.continuous else (np.zeros(0),) * 2
        cells = sim.state.observed.shape[1]
        self.poses = np.zeros((k, 3))
        self.robot_collisions = np.zeros(k, dtype=np.int64)
        self.robot_path_length_m = np.zeros(k)
        self._collided = np.zeros(k, dtype=np.bool_)
        self._blocked = np.zeros(k, dtype=np.bool_)
        self._removed = np.zeros(k)
        self._reward = np.zeros(k)
        #: Float64 ``(k, rays)``: each robot's last scan's readings as sampled (a max reading is ``z_max``).
        self.robot_readings_m = np.full((k, sim.angles_rad.size), np.nan)
        #: Bool ``(k, cells)``: the cells each robot's scans have updated this episode.
        self.observed_by = np.zeros((k, cells), dtype=np.bool_)
        self._seen_count = np.zeros(cells, dtype=np.int64)  # robots whose scans have updated each cell
        self._region_seen = (0, 0)  # region cells seen by one robot or more, and by two or more
        self._touched = np.zeros((1, 0), dtype=np.int64)
        self._zero = np.zeros(1)
        self._started = False
        #: With ``comm_range_m``: each robot's own belief (:class:`ism.OccupancyGrid`), else empty.
        self.own_grids: list[OccupancyGrid] = []
        #: With ``comm_range_m``: each robot's scans this episode, ``(pose, readings)`` in order.
        self.scan_logs: list[list[tuple[tuple[float, float, float], np.ndarray]]] = [[] for _ in range(k)]
        #: ``heard[r, q]``: how many of robot q's scans robot r has fused (its own: all).
        self.heard = np.zeros((k, k), dtype=np.int64)
        #: ``met[r, q]``: the team step at which r and q were last within range, -1 never.
        self.met = np.full((k, k), -1, dtype=np.int64)
        #: ``known_poses[r, q]``: q's pose when r last met it.
        self.known_poses = np.zeros((k, k, 3))

    # ------------------------------------------------------------ spaces
    @functools.cache  # noqa: B019  # PettingZoo asks for the same object each call
    def observation_space(self, agent: str) -> spaces.Dict:
        """Every robot's observation space (the module's docstring)."""
        self._index(agent, self.possible_agents)
        return self._observation_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Space:
        """Every robot's action space, the single env's (a copy per robot, so each seeds its own)."""
        self._index(agent, self.possible_agents)
        return spaces.Discrete(3) if not self.sim.config.continuous else spaces.Box(-1.0, 1.0, (2,), np.float32)

    # ------------------------------------------------------------ the API
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Draw a map and every robot's start, clear the belief, take every robot's first scan.

        A refused reset (bad options, starts that overlap or a map that cannot hold the team)
        leaves the env as it was, random state included.
        """
        sim_options, given = self._check_options(options)
        k = self.n_robots
        extra: list[np.ndarray] = []

        def draw_team(rng: np.random.Generator, grid_map: GridMap, start: tuple, region: ReachableRegion) -> None:
            extra.append(self._team_starts(rng, grid_map, start, region, given))

        self.sim.reset_slots([0], [seed], sim_options, extra_draws=draw_team)
        st = self.sim.state
        self.poses[:] = extra[0]
        self.robot_collisions[:] = 0
        self.robot_path_length_m[:] = 0.0
        self.observed_by[:] = False
        self._seen_count[:] = 0
        self._region_seen = (0, 0)
        self._touched = dict(zip(SCRATCH_ORDER, self.sim.grids.scratch(self.sim.config.ism), strict=True))["touched"]
        self._collided[:] = False
        self._blocked[:] = False
        self._removed[0] = self.sim.work.removed[0]
        self._mark(0)
        scan_only = np.full(1, SCAN_ONLY, dtype=np.int64)
        for r in range(1, k):  # the other robots' first scans, as the single env's reset scans
            st.pose[0] = self.poses[r]
            run_step(self.sim, self._zero, self._zero, scan_only)
            self._removed[r] = self.sim.work.removed[0]
            self._mark(r)
        st.pose[0] = self.poses[0]
        self._started = True
        self.agents = list(self.possible_agents)
        if self.comm_range_m is not None:
            self._start_own_maps()
        self.trails = [[(float(x), float(y))] if self.render_mode else [] for x, y, _ in self.poses]
        if self.render_mode == "human":
            self.render()
        return self._observations(), self._infos()

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        """Move every robot once, in order, then their scans are fused in order (see the module)."""
        if not self._started or not self.agents:
            raise RuntimeError("call reset() before step()" if not self._started else "the episode is over: reset()")
        moves = self._decode_all(actions)
        sim, st, w = self.sim, self.sim.state, self.sim.work
        cfg = sim.config
        team_steps = int(st.steps[0])
        geometry = (st.shape_rc[0, 0], st.shape_rc[0, 1], st.frame_m[0, 0], st.frame_m[0, 1], st.frame_m[0, 2])
        distance, turn = np.zeros(1), np.zeros(1)
        for r, (d, t) in enumerate(moves):
            blocked = False
            if d != 0.0 or t != 0.0:
                x, y, th, hit = move_kernel(
                    st.truth[0], geometry, *self.poses[r], d, t, cfg.robot_radius_m, MAX_CHORD_RAD
                )
                blocked = not hit and self._meets_teammate(r, (x, y), d, t)
            distance[0], turn[0] = (0.0, 0.0) if blocked else (d, t)
            st.pose[0] = self.poses[r]
            st.steps[0] = team_steps
            st.collisions[0] = self.robot_collisions[r]
            st.path_length_m[0] = self.robot_path_length_m[r]
            run_step(sim, distance, turn)
            self.poses[r] = st.pose[0]
            self.robot_collisions[r] = st.collisions[0] + blocked
            self.robot_path_length_m[r] = st.path_length_m[0]
            self._collided[r] = bool(w.collided[0]) or blocked
            self._blocked[r] = blocked
            self._removed[r] = w.removed[0]
            self._mark(r)
        st.pose[0] = self.poses[0]
        if self.comm_range_m is not None:
            self._share()
        # The last call's checks saw every scan of the step and the team's step count.
        terminated, truncated = bool(w.terminated[0]), bool(w.truncated[0])
        penalty = cfg.collision_penalty * self._collided
        if self.reward == "team":
            self._reward[:] = cfg.reward_scale * self._removed.sum() - penalty
        else:
            self._reward[:] = cfg.reward_scale * self._removed - penalty
        if self.render_mode is not None:
            for r, (x, y, _) in enumerate(self.poses):
                self.trails[r].append((float(x), float(y)))
            if self.render_mode == "human":
                self.render()
        obs, infos = self._observations(), self._infos()
        agents = self.agents
        rewards = {a: float(self._reward[self._index(a)]) for a in agents}
        terms = dict.fromkeys(agents, terminated)
        truncs = dict.fromkeys(agents, truncated)
        if terminated or truncated:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def render(self) -> np.ndarray | None:
        """``"rgb_array"``: an RGB frame of the shared belief with every robot, its path and its last
        scan's rays, the truth beside; ``"human"``: the same in a window."""
        if self.render_mode is None:
            gym.logger.warn("render() was called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if not self._started:
            raise RuntimeError("call reset() before render()")
        cfg, st = self.sim.config, self.sim.state
        belief, grid_map = self.sim.belief(0), st.maps[0]
        robots = []
        for r in range(self.n_robots):
            x, y, th = (float(v) for v in self.poses[r])
            ends, kinds = ray_drawing(cfg, grid_map, belief, (x, y, th), self.robot_readings_m[r])
            robots.append(((x, y, th), ends, kinds, np.asarray(self.trails[r])))
        caption = f"{self.n_robots} robots, {frame_caption(st, 0)}, overlap {self.overlap:.2f}"
        frame = draw_frame(st, 0, cfg, robots, caption)
        if self.render_mode == "rgb_array":
            return frame
        if self._viewer is None:
            self._viewer = HumanViewer("exactmap team")
        self._viewer.show(frame, RENDER_FPS)
        return None

    def close(self) -> None:
        """Close the human-mode window, if any."""
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def state(self) -> np.ndarray:
        """The shared belief, float32 ``(1, rows, cols)`` (PettingZoo's global state)."""
        return self.sim.observation(0)["map"]

    def seat(self, agent: str) -> RobotSeat:
        """Robot ``agent`` as a planner sees it (:class:`envs.unwrapped.RobotSeat`): a planner
        made on it (``FrontierAgent(team.seat("robot_1"))``) acts on that robot's observation."""
        r = self._index(agent, self.possible_agents)
        return RobotSeat(self.sim, self.observation_space(agent), self.action_space(agent), lambda: self.frame, r)

    # ------------------------------------------------------------ the episode
    @property
    def grid(self) -> Any:
        """The shared belief, an :class:`ism.OccupancyGrid` (a view of the simulator's); None before a reset."""
        return self.sim.belief(0) if self._started else None

    @property
    def map(self) -> GridMap:
        """The episode's ground truth."""
        if not self._started:
            raise RuntimeError("call reset() first: the env has no episode yet")
        return self.sim.state.maps[0]

    @property
    def frame(self) -> MapFrame:
        """Where the map lies in the observation and the world (:attr:`envs.ActiveMappingEnv.frame`)."""
        return SlotView(self.sim, 0).frame

    @property
    def overlap(self) -> float:
        """Of the region's cells some robot's scan has updated, the fraction more than one robot's have."""
        observed, shared = self._region_seen
        return shared / observed if observed else 0.0

    # ------------------------------------------------------------ internals
    def _index(self, agent: Any, agents: list[str] | None = None) -> int:
        agents = self.agents if agents is None else agents
        if not isinstance(agent, str) or agent not in agents:
            raise ValueError(f"agent must be one of {agents}, got {agent!r}")
        return int(agent.rsplit("_", 1)[1])

    def _check_options(self, options: dict | None) -> tuple[dict, list | None]:
        """The simulator's options and the given starts (None: drawn), checked before anything changes."""
        if options is None:
            return {}, None
        if not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        unknown = sorted(set(options) - set(TEAM_OPTIONS), key=str)
        if unknown:
            gym.logger.warn(f"ignoring unknown reset option(s) {unknown}; the team env's are {list(TEAM_OPTIONS)}")
        sim_options = self.sim.episodes.check_options({k: options[k] for k in ("map", "map_index") if k in options})
        given = options.get("start_poses")
        if given is None:
            return sim_options, None
        if not isinstance(given, (list, tuple, np.ndarray)) or len(given) != self.n_robots:
            raise ValueError(f"options['start_poses'] must hold one start per robot, {self.n_robots}, got {given!r}")
        starts = [check_start(s) for s in given]
        sim_options["start_pose"] = starts[0]
        return sim_options, starts

    def _team_starts(
        self, rng: np.random.Generator, grid_map: GridMap, start: tuple, region: ReachableRegion, given: list | None
    ) -> np.ndarray:
        """Every robot's start, robot 0's the simulator's; refused if the map cannot hold the team."""
        k, radius = self.n_robots, self.sim.config.robot_radius_m
        poses = np.zeros((k, 3))
        poses[0] = start
        reached = region.lattice[1::2, 1::2]  # the cell centres robot 0's centre reaches
        for r in range(1, k):
            if given is not None:
                place = given[r]
                x, y = place[0], place[1]
                if not disk_fits(grid_map, x, y, radius):
                    raise ValueError(
                        f"options['start_poses'][{r}] {tuple(place)} puts robot {r} (radius {radius} m) "
                        f"into an obstacle or outside map {grid_map.name!r}"
                    )
                # The lattice point nearest the start (half a cell apart): a narrow corridor may fit
                # the robot only between cell centres.
                half = 0.5 * grid_map.resolution_m
                li = min(max(round((y - grid_map.origin_m[1]) / half), 0), region.lattice.shape[0] - 1)
                lj = min(max(round((x - grid_map.origin_m[0]) / half), 0), region.lattice.shape[1] - 1)
                if not region.lattice[li, lj]:
                    raise ValueError(
                        f"options['start_poses'][{r}] {tuple(place)} cannot be reached from robot 0's start "
                        f"{tuple(poses[0, :2])}"
                    )
                near = np.hypot(poses[:r, 0] - x, poses[:r, 1] - y) < 2.0 * radius
                if near.any():
                    raise ValueError(
                        f"options['start_poses'][{r}] {tuple(place)} overlaps robot {int(np.argmax(near))}'s "
                        f"start (robots of radius {radius} m need {2 * radius} m between centres)"
                    )
                heading = place[2] if len(place) == 3 else float(rng.uniform(-math.pi, math.pi))
                poses[r] = x, y, heading
                continue
            res = grid_map.resolution_m
            rows, cols = np.nonzero(reached)
            xs = grid_map.origin_m[0] + (cols + 0.5) * res
            ys = grid_map.origin_m[1] + (rows + 0.5) * res
            # A body of free space between two robots: centres at least two diameters apart.
            apart = np.all(np.hypot(xs[:, None] - poses[:r, 0], ys[:, None] - poses[:r, 1]) >= 4.0 * radius, axis=1)
            options = np.flatnonzero(apart)
            if options.size == 0:
                raise ValueError(
                    f"n_robots={k} do not fit map {grid_map.name!r}: only {r} robot(s) of radius {radius} m "
                    "could be placed a body apart where robot 0 can reach"
                )
            j = int(options[rng.integers(options.size)])
            poses[r] = xs[j], ys[j], float(rng.uniform(-math.pi, math.pi))
        return poses

    def _meets_teammate(self, r: int, end: tuple[float, float], distance: float, turn: float) -> bool:
        """Whether robot ``r``'s move to ``end`` passes within a body of a teammate (the chord of
        its arc, widened by the arc's sagitta), the teammates where they are now."""
        x0, y0 = self.poses[r, 0], self.poses[r, 1]
        dx, dy = end[0] - x0, end[1] - y0
        sagitta = abs(distance / turn) * (1.0 - math.cos(0.5 * turn)) if turn != 0.0 else 0.0
        reach = 2.0 * self.sim.config.robot_radius_m + sagitta
        length2 = dx * dx + dy * dy
        for q in range(self.n_robots):
            if q == r:
                continue
            qx, qy = self.poses[q, 0] - x0, self.poses[q, 1] - y0
            u = min(max((qx * dx + qy * dy) / length2, 0.0), 1.0) if length2 > 0.0 else 0.0
            if math.hypot(qx - u * dx, qy - u * dy) < reach:
                return True
        return False

    def _start_own_maps(self) -> None:
        """Each robot's own map from the prior, with its own first scan, then the first contacts."""
        shared = self.sim.belief(0)
        cfg = self.sim.config
        self.own_grids = [
            OccupancyGrid(
                shared.shape,
                shared.resolution_m,
                shared.origin_m,
                prior=cfg.prior,
                p_min=shared.p_min,
                p_max=shared.p_max,
                outside_prior=shared.outside_prior,
            )
            for _ in range(self.n_robots)
        ]
        self.heard[:] = 0
        self.met[:] = -1
        self.known_poses[:] = 0.0
        self._share()

    def _share(self) -> None:
        """Fuse each robot's new own scans into its map, then every pair within range exchanges
        the scans of its own the other has not fused (direct contact: nothing is relayed)."""
        k = self.n_robots
        for r in range(k):
            self._fuse(r, r)
        gaps = np.hypot(*(self.poses[:, None, :2] - self.poses[None, :, :2]).transpose(2, 0, 1))
        step = int(self.sim.state.steps[0])
        for r in range(k):
            for q in range(k):
                if q != r and gaps[r, q] <= self.comm_range_m:
                    self._fuse(r, q)
                    self.met[r, q] = step
                    self.known_poses[r, q] = self.poses[q]

    def _fuse(self, r: int, q: int) -> None:
        """Robot ``r`` fuses the scans of robot ``q`` it has not yet, in the order q took them."""
        cfg = self.sim.config
        log, grid = self.scan_logs[q], self.own_grids[r]
        for pose, readings in log[self.heard[r, q] :]:
            update_scan(grid, pose, self.sim.angles_rad, readings, cfg.sensor, cfg.ism, **cfg.ism_options)
        self.heard[r, q] = len(log)

    def _mark(self, r: int) -> None:
        """Robot ``r``'s scan was just fused: keep its readings and the cells it updated (the kernel's touched list)."""
        self.robot_readings_m[r] = self.sim.state.readings_m[0]
        if self.comm_range_m is not None:
            x, y, th = (float(v) for v in self.poses[r])
            self.scan_logs[r].append(((x, y, th), self.robot_readings_m[r].copy()))
        cells = self._touched[0, : int(self.sim.work.counts[0])]
        new = cells[~self.observed_by[r, cells]]  # the cells this robot sees for the first time
        self.observed_by[r, new] = True
        # The overlap's counts, kept as the cells come in: a step costs what its scans touched.
        self._seen_count[new] += 1
        in_region = self.sim.state.region[0, new]
        counts = self._seen_count[new][in_region]
        observed, shared = self._region_seen
        self._region_seen = (observed + int(np.count_nonzero(counts == 1)), shared + int(np.count_nonzero(counts == 2)))

    def _decode_all(self, actions: Any) -> list[tuple[float, float]]:
        """Every live robot's ``(distance_m, turn_rad)``, in robot order; refused whole."""
        if not isinstance(actions, dict):
            raise TypeError(
                f"actions must be a dict of one action per agent in env.agents, got {type(actions).__name__}"
            )
        for agent in actions:
            self._index(agent)
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions must hold an action for every agent in env.agents; missing {missing}")
        cfg = self.sim.config
        moves = []
        for agent in self.agents:
            action = actions[agent]
            if cfg.continuous:
                d, t = decode_actions(cfg, np.asarray(action, dtype=np.float64).reshape(1, -1), 1)
            else:
                if (
                    isinstance(action, (bool, np.bool_))
                    or not isinstance(action, (int, np.integer))
                    and not (isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu")
                ):
                    raise TypeError(f"actions[{agent!r}] must be an integer in {{0, 1, 2}}, got {action!r}")
                if not 0 <= int(action) <= 2:
                    raise ValueError(f"actions[{agent!r}] must be 0 (forward), 1 (turn left) or 2 (turn right)")
                d, t = self._moves[0][int(action) : int(action) + 1], self._moves[1][int(action) : int(action) + 1]
            moves.append((float(d[0]), float(t[0])))
        return moves

    def _observations(self) -> dict[str, dict[str, np.ndarray]]:
        base = self.sim.observation(0)
        pose = np.empty((self.n_robots, 4), dtype=np.float32)
        pose[:, 0], pose[:, 1] = self.poses[:, 0], self.poses[:, 1]
        pose[:, 2], pose[:, 3] = np.cos(self.poses[:, 2]), np.sin(self.poses[:, 2])
        out = {}
        k = self.n_robots
        for agent in self.agents or self.possible_agents:
            r = self._index(agent, self.possible_agents)
            if self.comm_range_m is None:
                belief, others, known = base["map"].copy(), np.delete(pose, r, axis=0), np.ones(k - 1, np.float32)
            else:
                belief = self._own_observation(r, base["map"])
                seen = self.known_poses[r]
                others = np.empty((k, 4), dtype=np.float32)
                others[:, 0], others[:, 1] = seen[:, 0], seen[:, 1]
                others[:, 2], others[:, 3] = np.cos(seen[:, 2]), np.sin(seen[:, 2])
                others[self.met[r] < 0] = 0.0  # never met: nothing known
                now = self.met[r] == int(self.sim.state.steps[0])
                others, known = np.delete(others, r, axis=0), np.delete(now, r).astype(np.float32)
            out[agent] = {"map": belief, "pose": pose[r].copy(), "teammates": others, "teammates_known": known}
        return out

    def _own_observation(self, r: int, shared: np.ndarray) -> np.ndarray:
        """Robot ``r``'s own map in the observation's frame (the canvas, padding as known obstacle)."""
        obs = shared.copy()
        rows, cols = self.sim.state.obs_window(0)
        obs[0, rows, cols] = self.own_grids[r].prob
        return obs

    def _infos(self) -> dict[str, dict[str, Any]]:
        st = self.sim.state
        st.collisions[0] = self.robot_collisions.sum()
        st.path_length_m[0] = self.robot_path_length_m.sum()
        team = self.sim.info(0)
        team["entropy_removed_bits"] = float(self._removed.sum())
        team["overlap"] = self.overlap
        out = {}
        for agent in self.agents or self.possible_agents:
            r = self._index(agent, self.possible_agents)
            out[agent] = {
                **team,
                "collided": bool(self._collided[r]),
                "blocked_by_teammate": bool(self._blocked[r]),
                "robot_collisions": int(self.robot_collisions[r]),
                "robot_path_length_m": float(self.robot_path_length_m[r]),
                "robot_entropy_removed_bits": float(self._removed[r]),
            }
        return out
