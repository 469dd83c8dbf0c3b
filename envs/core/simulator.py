"""The simulator of N active-mapping slots that the single env and the vector env are shells over.

:class:`Simulator` holds everything an env of N slots has besides its gymnasium API: the settings
(:class:`envs.EnvConfig`), the episode source (:class:`envs.core.episodes.EpisodeSource`), the
kernel spec (:class:`envs.core.step.SimSpec`), the episode state
(:class:`envs.core.state.EpisodeState`), the step's workspace (:class:`envs.core.step.Workspace`),
one random generator per slot and the robots' trails. :func:`run_step` advances its slots by one
call of the step kernel. :class:`SlotView` reads one slot by name (:data:`SLOT_ATTRS`), and
:class:`ShellAttributes` gives the simulator's settings and geometry by the names both envs use.

:class:`envs.ActiveMappingEnv` is a ``Simulator(config, 1)`` and is itself the view of its slot 0;
:class:`envs.ActiveMappingVectorEnv` is a ``Simulator(config, N)`` and answers ``get_attr`` from
the views of its slots. So a slot of the batch and a single env draw, step and report alike.

**Random state.** Slot ``i``'s stream is one PCG64 ``numpy.random.Generator``,
``generators[i]`` (the single env's ``np_random``), with the seed it was made from in
``seeds[i]`` (gymnasium's ``np_random_seed``). The step kernel draws its readings from a uint64
copy of that Generator's state, ``state.rng[i]`` (:mod:`ism.sampling`). The two are handed over
lazily, as copying a state costs microseconds: a Generator handed out (:meth:`Simulator.generator`)
holds the stream until the next kernel call reads it back; from then on the array holds it until
the Generator is handed out again, brought up to date first. Draws made from a handed-out
Generator are thus part of the stream the readings use.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from envs.config import EnvConfig
from envs.core.episodes import EpisodeSource, info_arrays, observation_arrays, render_frame, slot_info
from envs.core.state import EpisodeState
from envs.core.step import SCAN_ONLY, SKIP, STEP, SimSpec, Workspace, make_spec, run_kernel
from envs.loaders import MapFolder
from envs.maps import GridMap, MapFrame, ReachableRegion
from ism import BeamModel, GridBatch, OccupancyGrid
from ism._checks import check_positive_int
from ism.batch import method_kernel_args
from ism.sampling import pcg64_state, set_pcg64_state

__all__ = ["SLOT_ATTRS", "ShellAttributes", "Simulator", "SlotView", "run_step"]

#: What differs between slots, by name: the properties of :class:`SlotView`, which the single env
#: has as its own attributes and the vector env gives one per slot through ``get_attr``.
SLOT_ATTRS = (
    "pose",
    "map",
    "region",
    "observed",
    "steps",
    "collisions",
    "path_length_m",
    "entropy_bits",
    "prior_region_entropy_bits",
    "readings_m",
    "grid",
    "trail",
    "info",
    "frame",
)


class Simulator:
    """``n`` active-mapping slots of one env's settings, stepped together by one kernel call.

    :param config: the settings (:class:`envs.EnvConfig`), shared by every slot.
    :param n: number of slots, >= 1. One slot steps on the serial kernel, more over numba's
        threads (:func:`envs.core.step.step_slots_parallel`).
    :param trails: keep every slot's path this episode (:attr:`SlotView.trail`), for the frames.
    """

    def __init__(self, config: EnvConfig, n: int = 1, *, trails: bool = False) -> None:
        if not isinstance(config, EnvConfig):
            raise TypeError(f"config must be an envs.EnvConfig, got {type(config).__name__}")
        self.n = n = check_positive_int(n, "n")
        self.config = config
        self.episodes = EpisodeSource(config)
        self.angles_rad = config.sim.angles()
        code, _ = method_kernel_args(config.ism, self.episodes.resolution_m, **config.ism_options)
        self.spec: SimSpec = make_spec(config, code, self.episodes.map_shape[1])
        #: The episode state of every slot; a slot's arrays mean nothing until it is reset (``started``).
        self.state = EpisodeState.empty(
            n,
            self.episodes.map_shape,
            self.episodes.resolution_m,
            self.episodes.origin_m,
            self.angles_rad.size,
            config.prior,
            config.p_min,
            config.p_max,
        )
        self.work = Workspace(n, self.angles_rad.size)
        #: Whether each slot has had an episode.
        self.started = np.zeros(n, dtype=np.bool_)
        #: Each slot's random generator (see the module's docstring), None before its first reset.
        self.generators: list[np.random.Generator | None] = [None] * n
        #: The seed each generator was made from; -1 when it was set directly (gymnasium's ``np_random_seed``).
        self.seeds: list[int | None] = [None] * n
        #: Each slot's path this episode, world ``(x_m, y_m)`` oldest first; None when not kept.
        self.trails: list[list[tuple[float, float]]] | None = [[] for _ in range(n)] if trails else None
        # One slot steps on the serial kernel (the same advance_slot): a parallel call would only
        # start numba's thread pool, whose idle worker then spins on a core whenever torch computes
        # (an evaluation env in a learner that shares its cores with Ray actors).
        self.parallel = n > 1
        # The slots whose Generator, not state.rng, holds the stream (a set: tested every step).
        self._lent: set[int] = set()
        self._all_step = np.full(n, STEP, dtype=np.int64)
        self._zeros = np.zeros(n)
        self._beliefs = self._belief_views()

    # ------------------------------------------------------------- geometry
    @property
    def map_shape(self) -> tuple[int, int]:
        """``(rows, cols)`` of every map and belief."""
        return self.episodes.map_shape

    @property
    def origin_m(self) -> tuple[float, float]:
        """World ``(x, y)`` of the outer corner of cell ``(0, 0)``."""
        return self.episodes.origin_m

    @property
    def resolution_m(self) -> float:
        """Cell side."""
        return self.episodes.resolution_m

    @property
    def grids(self) -> GridBatch:
        """Every slot's belief, one :class:`ism.GridBatch` (the episode state's)."""
        return self.state.grids

    def belief(self, i: int) -> OccupancyGrid:
        """Slot ``i``'s belief, an :class:`ism.OccupancyGrid` whose ``prob`` is a view of the state's."""
        return self._beliefs[i]

    def frame_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Every slot's :class:`envs.MapFrame` as arrays (fresh): float64 ``(n, 3)`` of the map's
        origin and cell side, int64 ``(n, 4)`` of ``(top, left, rows, cols)`` in the canvas."""
        st = self.state
        top, left = np.divmod(st.window, self.map_shape[1])
        return st.frame_m.copy(), np.stack([top, left, st.shape_rc[:, 0], st.shape_rc[:, 1]], axis=1)

    def _belief_views(self) -> list[OccupancyGrid]:
        return [self.state.belief(i) for i in range(self.n)]

    # --------------------------------------------------------- random state
    def generator(self, i: int) -> np.random.Generator | None:
        """Slot ``i``'s generator, brought up to date with the stream its readings are drawn from
        (None before it has one). Draws made from it before the next step are part of the stream."""
        gen = self.generators[i]
        if gen is not None and i not in self._lent:
            set_pcg64_state(gen, self.state.rng[i])
            self._lent.add(i)
        return gen

    def set_generator(self, i: int, generator: np.random.Generator | None, seed: int | None = -1) -> None:
        """Make ``generator`` slot ``i``'s stream from the next draw on.

        :param generator: a ``numpy.random.Generator`` driven by PCG64 (``numpy.random.default_rng``),
            the only bit generator the step kernel implements; None forgets the slot's generator
            (its next reset makes one).
        :param seed: what ``seeds[i]`` becomes; -1 (gymnasium's value for a Generator set directly)
            by default.
        """
        if generator is not None:
            pcg64_state(generator)  # refuses anything but a PCG64 Generator, naming it
        self.generators[i], self.seeds[i] = generator, seed
        if generator is not None:
            self._lent.add(i)
        else:
            self._lent.discard(i)

    def _take_generators(self) -> None:
        """Read the handed-out generators back into ``state.rng`` (before a kernel call)."""
        for i in self._lent:
            self.state.rng[i] = pcg64_state(self.generators[i])  # type: ignore[arg-type]  # lent ones exist
        self._lent.clear()

    # -------------------------------------------------------------- episodes
    def reset_slots(
        self,
        slots: Sequence[int] | np.ndarray,
        seeds: Sequence[Any],
        options: dict,
        extra_draws: Callable[[np.random.Generator, GridMap, tuple, ReachableRegion], None] | None = None,
    ) -> None:
        """Start a new episode in every slot of ``slots``: draw its map and start from the slot's
        generator, load them with a blank belief, then take the first scan (one kernel call of
        mode :data:`envs.core.step.SCAN_ONLY` for these slots).

        Every draw happens before anything is written, so a refused seed or a failed draw (a start
        inside an obstacle) leaves every slot, generator and seed as it was.

        :param slots: the slots to reset.
        :param seeds: one per slot of the simulator (only those of ``slots`` are read): None goes on
            with the slot's stream (a new one from fresh entropy if it has none), an int starts a
            new one as gymnasium seeds ``np_random`` (``gymnasium.utils.seeding.np_random``).
        :param options: the reset options, already checked (:meth:`EpisodeSource.check_options`).
        :param extra_draws: called with each slot's generator, map, start and region right after
            its draw, with the draws (the team env's other robots' starts, :mod:`envs.multi`): what
            it draws or refuses happens before anything is written.
        """
        slots = [int(i) for i in slots]
        if not slots or not all(0 <= i < self.n for i in slots) or len(set(slots)) != len(slots):
            raise ValueError(f"slots must be distinct slots in [0, {self.n - 1}], at least one, got {slots}")
        if len(seeds) != self.n:
            raise ValueError(f"seeds must hold one seed (or None) per slot, {self.n}, got {len(seeds)}")
        drawn = []
        # The streams that go on, as they were: put back if a draw fails.
        kept: list[tuple[np.random.Generator, int, Mapping[str, Any], bool]] = []
        try:
            for i in slots:
                gen = self.generators[i]
                if seeds[i] is None and gen is not None:
                    kept.append((gen, i, gen.bit_generator.state, i in self._lent))
                    self.generator(i)  # up to date with the stream
                    seed = self.seeds[i]
                else:
                    gen, seed = seeding.np_random(seeds[i])
                episode = self.episodes.draw(gen, options)
                if extra_draws is not None:
                    extra_draws(gen, *episode)
                drawn.append((gen, seed, episode))
        except BaseException:
            for gen, i, bit_state, lent in kept:
                gen.bit_generator.state = bit_state
                if not lent:
                    self._lent.discard(i)
            raise
        cfg = self.config
        episodes = self.episodes
        for i, (gen, seed, (grid_map, start, region)) in zip(slots, drawn):
            self.state.load_episode(
                i,
                grid_map,
                start,
                region,
                cfg.prior,
                cfg.free_threshold,
                episodes.window(grid_map),
                episodes.method_params(grid_map.resolution_m),
            )
            self._beliefs[i] = self.state.belief(i)
            self.generators[i], self.seeds[i] = gen, seed
            self._lent.add(i)  # the draws advanced the Generator: the scan below reads it back
            if self.trails is not None:
                self.trails[i] = [(float(start[0]), float(start[1]))]
        self.started[slots] = True
        mode = np.full(self.n, SKIP, dtype=np.int64)
        mode[slots] = SCAN_ONLY
        run_step(self, self._zeros, self._zeros, mode)

    def simulate_with(self, sensor: BeamModel) -> None:
        """Draw the readings from ``sensor`` from the next step on; the belief's update keeps
        ``config.sensor``. ``config.sim_sensor`` becomes ``sensor`` (a later reset keeps it).

        :param sensor: a beam model with the same rays (count and field of view) and ``z_max_m`` as
            the current simulation sensor, so the truth cast and the observation are unchanged.
        """
        if not isinstance(sensor, BeamModel):
            raise TypeError(f"sensor must be an ism.BeamModel, got {type(sensor).__name__}")
        sim = self.config.sim
        if (sensor.n_rays, sensor.fov_rad, sensor.z_max_m) != (sim.n_rays, sim.fov_rad, sim.z_max_m):
            raise ValueError(
                "sensor must cast the simulation sensor's rays to its range: n_rays, fov_rad, z_max_m = "
                f"{(sim.n_rays, sim.fov_rad, sim.z_max_m)}, got {(sensor.n_rays, sensor.fov_rad, sensor.z_max_m)}"
            )
        self.config = replace(self.config, sim_sensor=sensor)
        self.episodes.config = self.config
        self.spec = make_spec(self.config, self.spec.method_code, self.map_shape[1])

    # ------------------------------------------------------- what a step gives
    def observations(self) -> dict[str, np.ndarray]:
        """Every slot's observation, fresh arrays (:func:`envs.core.episodes.observation_arrays`)."""
        return observation_arrays(self.state, self.map_shape)

    def observation(self, i: int) -> dict[str, np.ndarray]:
        """Slot ``i``'s observation, fresh arrays: ``"map"`` float32 ``(1, rows, cols)``, ``"pose"``
        float32 ``(4,)``."""
        return {key: value[i] for key, value in self.observations().items()}

    def infos(self) -> dict[str, np.ndarray]:
        """Every slot's info after the last kernel call, as arrays (:func:`envs.core.episodes.info_arrays`)."""
        return info_arrays(self.state, self.work)

    def info(self, i: int) -> dict[str, Any]:
        """Slot ``i``'s info after the last kernel call, as Python scalars (:func:`envs.core.episodes.slot_info`)."""
        return slot_info(self.state, self.work, i)

    def frame(self, i: int) -> np.ndarray:
        """Slot ``i`` as an RGB frame (:func:`envs.core.episodes.render_frame`), with its trail when kept."""
        trail = np.asarray(self.trails[i]) if self.trails is not None else None
        return render_frame(self.state, i, self.config, trail)

    # --------------------------------------------------------------- copies
    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_beliefs"]  # views of the state's beliefs: made again from the copy's
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._beliefs = self._belief_views()


def run_step(sim: Simulator, distance_m: np.ndarray, turn_rad: np.ndarray, mode: np.ndarray | None = None) -> None:
    """Advance the slots of ``sim`` by one call of the step kernel (:func:`envs.core.step.run_kernel`);
    each slot's reward, terminated, truncated, collided and removed bits are left in ``sim.work``.

    :param sim: the simulator.
    :param distance_m: float64 ``(n,)``, the arc length of each slot's move; ``turn_rad`` its
        heading change (:func:`envs.core.episodes.decode_actions`).
    :param mode: int64 ``(n,)`` of :data:`envs.core.step.SKIP`, ``STEP``, ``SCAN_ONLY``; every
        slot ``STEP`` when None.
    """
    # The kernel indexes these by slot without bounds checks: a short or mistyped array would be
    # read past its end, so they are checked here, at the boundary (a few attribute reads).
    _check_per_slot(distance_m, "distance_m", np.float64, sim.n)
    _check_per_slot(turn_rad, "turn_rad", np.float64, sim.n)
    if mode is None:
        mode = sim._all_step
    else:
        _check_per_slot(mode, "mode", np.int64, sim.n)
    sim._take_generators()
    run_kernel(sim.state, sim.spec, sim.work, mode, distance_m, turn_rad, sim.parallel, sim.config.ism)
    if sim.trails is not None:
        pose = sim.state.pose
        for i in np.flatnonzero(mode == STEP):
            sim.trails[i].append((float(pose[i, 0]), float(pose[i, 1])))


def _check_per_slot(value: object, name: str, dtype: type, n: int) -> None:
    if not isinstance(value, np.ndarray) or value.dtype != dtype or value.shape != (n,):
        got = f"dtype {value.dtype} and shape {value.shape}" if isinstance(value, np.ndarray) else type(value).__name__
        raise TypeError(f"{name} must be a {np.dtype(dtype)} array of shape ({n},), one per slot, got {got}")


class SlotView:
    """Slot ``i`` of a :class:`Simulator`, by name (:data:`SLOT_ATTRS`): what differs between slots.

    The single env is the view of its slot 0; the vector env's ``get_attr`` reads the views of
    its slots. Arrays are views of the episode state and follow it (``observed``, ``readings_m``,
    the ``prob`` of ``grid``). Before the slot's first episode every value raises RuntimeError,
    except ``grid``, which is None.

    :param sim: the simulator.
    :param slot: the slot, in ``[0, sim.n)``.
    """

    sim: Simulator
    _slot: int

    def __init__(self, sim: Simulator, slot: int) -> None:
        if not 0 <= slot < sim.n:
            raise ValueError(f"slot must lie in [0, {sim.n - 1}] (the simulator has {sim.n} slots), got {slot}")
        self.sim, self._slot = sim, slot

    def _episode(self) -> EpisodeState:
        if not self.sim.started[self._slot]:
            raise RuntimeError("call reset() first: the env has no episode yet")
        return self.sim.state

    @property
    def pose(self) -> tuple[float, float, float]:
        """The robot's ``(x_m, y_m, heading_rad)``."""
        x, y, th = self._episode().pose[self._slot]
        return float(x), float(y), float(th)

    @property
    def map(self) -> GridMap:
        """The episode's ground truth."""
        return self._episode().maps[self._slot]

    @property
    def region(self) -> ReachableRegion:
        """What the robot can reach from its start (:class:`envs.maps.ReachableRegion`)."""
        return self._episode().regions[self._slot]

    @property
    def observed(self) -> np.ndarray:
        """Bool ``(rows, cols)`` of the episode's map: cells some scan of the episode has updated (a view)."""
        return self._episode().observed_cells(self._slot)

    @property
    def steps(self) -> int:
        """Steps taken in this episode."""
        return int(self._episode().steps[self._slot])

    @property
    def collisions(self) -> int:
        """Blocked moves in this episode."""
        return int(self._episode().collisions[self._slot])

    @property
    def path_length_m(self) -> float:
        """Distance driven in this episode."""
        return float(self._episode().path_length_m[self._slot])

    @property
    def entropy_bits(self) -> float:
        """The whole map's entropy."""
        return float(self._episode().entropy_bits[self._slot])

    @property
    def prior_region_entropy_bits(self) -> float:
        """The region's entropy before the first scan."""
        return float(self._episode().prior_region_entropy_bits[self._slot])

    @property
    def readings_m(self) -> np.ndarray:
        """The last scan's readings as sampled (a max reading is ``z_max``; a view)."""
        return self._episode().readings_m[self._slot]

    @property
    def grid(self) -> OccupancyGrid | None:
        """The belief, an :class:`ism.OccupancyGrid` whose ``prob`` is a view of the episode state's;
        None before the first reset."""
        return self.sim.belief(self._slot) if self.sim.started[self._slot] else None

    @property
    def frame(self) -> MapFrame:
        """Where the episode's map lies in the observation and the world (:class:`envs.MapFrame`):
        the whole observation, unless ``map_sources`` mixes maps of several shapes."""
        st = self._episode()
        top, left = st.obs_window(self._slot)
        ox, oy, res = (float(v) for v in st.frame_m[self._slot])
        return MapFrame(top.start, left.start, top.stop - top.start, left.stop - left.start, (ox, oy), res)

    @property
    def trail(self) -> list[tuple[float, float]]:
        """The robot's path this episode, world ``(x_m, y_m)`` oldest first; empty when the
        simulator keeps no trails (an env without a render mode)."""
        self._episode()
        return self.sim.trails[self._slot] if self.sim.trails is not None else []

    @property
    def info(self) -> dict[str, Any]:
        """The info of the last reset or step (:meth:`Simulator.info`)."""
        self._episode()
        return self.sim.info(self._slot)


class ShellAttributes:
    """The simulator's settings and geometry by the names both env shells give them (one value
    for every slot). A shell sets ``sim``."""

    sim: Simulator

    @property
    def config(self) -> EnvConfig:
        """The settings (:class:`envs.EnvConfig`)."""
        return self.sim.config

    @property
    def episodes(self) -> EpisodeSource:
        """Where the episodes come from (:class:`envs.core.episodes.EpisodeSource`)."""
        return self.sim.episodes

    @property
    def folder(self) -> MapFolder | None:
        """The map folder of ``map_dir``, or None."""
        return self.sim.episodes.folder

    @property
    def map_shape(self) -> tuple[int, int]:
        """``(rows, cols)`` of every map and of the observation's map."""
        return self.sim.map_shape

    @property
    def origin_m(self) -> tuple[float, float]:
        """World ``(x, y)`` of the outer corner of cell ``(0, 0)``."""
        return self.sim.origin_m

    @property
    def resolution_m(self) -> float:
        """Cell side."""
        return self.sim.resolution_m

    @property
    def angles_rad(self) -> np.ndarray:
        """The rays' angles to the heading (the simulation sensor's)."""
        return self.sim.angles_rad
