"""Every setting of :class:`envs.ActiveMappingEnv`, with its documented default, in one frozen dataclass."""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

from envs.keys import check_keys, keyword_names
from envs.maps import GridMap
from envs.sources import check_map_sources, resolve_map_settings
from ism import METHODS, BeamModel, OccupancyGrid, hokuyo, kinect, lidar, update_scan, xtion
from ism._checks import check_finite_scalar, check_fraction, check_positive_int

__all__ = ["ISM_OPTIONS", "SENSORS", "EnvConfig", "make_sensor"]

#: Sensor preset name -> factory (:mod:`ism.sensor`); keyword arguments go to the factory.
SENSORS: dict[str, Callable[..., BeamModel]] = {"lidar": lidar, "kinect": kinect, "xtion": xtion, "hokuyo": hokuyo}

# The map settings that ``map_sources`` replaces.
_MAP_FIELDS = ("map_source", "map_kwargs", "map_dir", "map_dir_kwargs", "map_path")

#: Method -> the options it takes in ``ism_options`` (after the five arguments every update takes).
ISM_OPTIONS: dict[str, list[str]] = {name: keyword_names(fn, skip=5) for name, fn in METHODS.items()}

# The fields a preset's ``**overrides`` may set (every init field of the beam model).
_BEAM_FIELDS = [f.name for f in dataclasses.fields(BeamModel) if f.init]


def make_sensor(spec: BeamModel | str | dict, name: str = "sensor") -> BeamModel:
    """A :class:`ism.BeamModel` from a model, a preset name, or ``{"preset": name, **kwargs}``."""
    if isinstance(spec, BeamModel):
        return spec
    if isinstance(spec, str):
        spec = {"preset": spec}
    if isinstance(spec, dict) and spec.get("preset") in SENSORS:
        factory = SENSORS[spec["preset"]]
        kwargs = {k: v for k, v in spec.items() if k != "preset"}
        allowed = ["preset", *keyword_names(factory), *(f for f in _BEAM_FIELDS if f not in keyword_names(factory))]
        check_keys(spec, allowed, f"key(s) of {name} (preset {spec['preset']!r})")
        return factory(**kwargs)
    if isinstance(spec, dict):
        # A misspelt key is named first, with its closest allowed key, whatever else is missing.
        presets = {k for factory in SENSORS.values() for k in keyword_names(factory)}
        check_keys(
            spec, ["preset", *sorted(presets), *(f for f in _BEAM_FIELDS if f not in presets)], f"key(s) of {name}"
        )
    raise ValueError(
        f"{name} must be an ism.BeamModel, one of {sorted(SENSORS)} or a dict with 'preset' set to one of them, "
        f"got {spec!r}"
    )


@dataclass(frozen=True)
class EnvConfig:
    """Settings of the active-mapping env. Pass any of them to ``gymnasium.make(id, **settings)``.

    Map
        :param map_source: a generator name from :data:`envs.generators.GENERATORS` (``"rooms"``,
            ``"hall"``, ``"maze"``, ``"paper"``) or a fixed :class:`envs.GridMap`.
        :param map_kwargs: keyword arguments of the generator, e.g. ``{"shape": (96, 96)}`` (with
            ``map_path``: of its loader).
        :param map_dir: a folder of map images; when set, each reset draws one of its maps (this
            overrides ``map_source``).
        :param map_dir_kwargs: keyword arguments of :class:`envs.MapFolder` (``pixel_m``,
            ``resolution_m``, ``threshold``, ``marker_rgb`` for images; ``unknown_is_obstacle`` for
            a folder of ROS YAML files, which carry their own scale and thresholds).
        :param map_path: one map file, a ROS ``map_server`` YAML or an image (:func:`envs.load_map`);
            it replaces ``map_source``, and ``map_kwargs`` are its loader's options (an image needs
            ``{"pixel_m": ...}``).
        :param map_sources: several sources mixed (:mod:`envs.sources`): a list of dicts, each
            with one source's map settings (``map_source`` and ``map_kwargs``, ``map_dir`` and
            ``map_dir_kwargs``, or ``map_path`` and ``map_kwargs``) and a ``weight`` (1 by
            default); each reset draws a source by weight, then a map from it. It replaces the
            settings above. Every map keeps its own shape, origin and resolution (a folder's maps
            are not padded); the observation's map is a canvas as large as the largest, the map
            centred in it and the rest marked as known obstacle (``p_max``).

    Belief map
        :param prior: prior occupancy of every cell, in ``(0, 1)``. 0.1 suits fine cells: with 0.5
            the exact model explains most returns as spurious (docs: The model and its math, model.md).
        :param p_min: lower clamp of the belief.
        :param p_max: upper clamp of the belief.
        :param ism: the update method: ``"exact"`` (synergistic exact ISM), ``"sequential"``,
            ``"logodds"`` or ``"approx"``.
        :param ism_options: keyword arguments of the method (e.g. ``{"p_hit": 0.7}`` for logodds;
            :data:`ISM_OPTIONS`). Log-odds with ``p_hit >= 1 - prior`` warns: one spurious reading
            then takes a cell from the prior to 0.5 or above (docs: ism.md, Choose the log-odds settings).

    Sensor
        :param sensor: the beam model the map is updated with: an :class:`ism.BeamModel`, a preset
            name (``"lidar"``, ``"kinect"``, ``"xtion"``, ``"hokuyo"``) or ``{"preset": ..., **kwargs}``.
            Default: a 90-ray 360 deg lidar with 3 m range.
        :param sim_sensor: the beam model that simulates readings (None: the same as ``sensor``).
            Its ray angles are used for both.

    Robot
        :param robot_radius_m: radius of the disk robot (the sensor sits at its centre).
        :param continuous: False for ``Discrete(3)`` actions (0 forward, 1 turn left, 2 turn right),
            True for ``Box([-1, 1]^2)``: linear velocity ``v_min + (a0 + 1) / 2 (v_max - v_min)`` and
            angular velocity ``a1 * omega_max`` held for ``dt_s``.
        :param step_m: forward step of the discrete action.
        :param turn_rad: turn of the discrete actions.
        :param v_min_mps: lowest linear velocity of the continuous action (negative drives backwards).
        :param v_max_mps: highest linear velocity of the continuous action.
        :param omega_max_radps: largest angular velocity of the continuous action.
        :param dt_s: duration of one continuous step.

    Episode and reward
        :param max_steps: truncation after this many steps (the env truncates itself, so the
            registered ids leave ``max_episode_steps`` unset).
        :param reward_scale: reward per bit of entropy removed.
        :param collision_penalty: subtracted from the reward (after scaling) for a blocked move.
        :param free_threshold: a cell counts as explored-free below this probability; must be
            below ``prior``.
        :param coverage_goal: terminate when this fraction of the reachable free cells is explored.
        :param entropy_goal_fraction: terminate when the entropy of the reachable region falls below
            this fraction of its prior entropy.

    Rendering
        :param render_truth: draw the ground truth beside the belief.
        :param render_cell_px: pixels per cell (None: enough for about 384 pixels across).
    """

    map_source: str | GridMap = "rooms"
    map_kwargs: dict[str, Any] = field(default_factory=dict)
    map_dir: str | None = None
    map_dir_kwargs: dict[str, Any] = field(default_factory=dict)
    map_path: str | None = None
    map_sources: list[dict[str, Any]] | None = None
    prior: float = 0.1
    p_min: float = 1e-4
    p_max: float = 1.0 - 1e-4
    ism: str = "exact"
    ism_options: dict[str, Any] = field(default_factory=dict)
    # Given as a BeamModel, a preset name or a dict (the docstring); __post_init__ makes them BeamModels.
    sensor: BeamModel = field(default_factory=lambda: lidar(n_rays=90, max_range_m=3.0))
    sim_sensor: BeamModel | None = None
    robot_radius_m: float = 0.15
    continuous: bool = False
    step_m: float = 0.2
    turn_rad: float = math.pi / 6
    v_min_mps: float = 0.0
    v_max_mps: float = 0.4
    omega_max_radps: float = 1.0
    dt_s: float = 0.5
    max_steps: int = 400
    reward_scale: float = 0.01
    collision_penalty: float = 0.1
    free_threshold: float = 0.05
    coverage_goal: float = 0.95
    entropy_goal_fraction: float = 0.05
    render_truth: bool = True
    render_cell_px: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.ism_options, dict):
            raise TypeError(f"ism_options must be a dict, got {type(self.ism_options).__name__}")
        self._check_map_settings()
        prior = check_fraction(self.prior, "prior", open_low=True, open_high=True)
        if self.ism not in METHODS:
            raise ValueError(f"ism must be one of {sorted(METHODS)}, got {self.ism!r}")
        object.__setattr__(self, "sensor", make_sensor(self.sensor, "sensor"))
        check_keys(self.ism_options, ISM_OPTIONS[self.ism], f"key(s) of ism_options for ism={self.ism!r}")
        self._check_ism_options()
        self._warn_degenerate(prior)
        if self.sim_sensor is not None:
            object.__setattr__(self, "sim_sensor", make_sensor(self.sim_sensor, "sim_sensor"))
        for name in ("robot_radius_m", "step_m", "dt_s"):
            check_finite_scalar(getattr(self, name), name, positive=True)
        for name in ("turn_rad", "omega_max_radps", "reward_scale", "collision_penalty"):
            check_finite_scalar(getattr(self, name), name, nonnegative=True)
        v_min = check_finite_scalar(self.v_min_mps, "v_min_mps")
        if not check_finite_scalar(self.v_max_mps, "v_max_mps") >= v_min:
            raise ValueError(f"v_max_mps must be >= v_min_mps, got v_min_mps={v_min}, v_max_mps={self.v_max_mps}")
        check_positive_int(self.max_steps, "max_steps")
        free = check_fraction(self.free_threshold, "free_threshold", open_low=True)
        if not free < prior:
            raise ValueError(
                f"free_threshold must be below prior (else unexplored cells count as explored), "
                f"got free_threshold={free}, prior={prior}"
            )
        check_fraction(self.coverage_goal, "coverage_goal", open_low=True)
        check_fraction(self.entropy_goal_fraction, "entropy_goal_fraction")
        if not isinstance(self.continuous, bool) or not isinstance(self.render_truth, bool):
            raise TypeError("continuous and render_truth must be bools")
        if self.render_cell_px is not None:
            check_positive_int(self.render_cell_px, "render_cell_px")

    def _check_map_settings(self) -> None:
        """The map settings checked (:func:`envs.sources.resolve_map_settings`); ``map_path`` is
        read and becomes ``map_source``. ``map_sources`` replaces them all."""
        if self.map_sources is not None:
            defaults = {f.name: f.default for f in fields(self) if f.name in _MAP_FIELDS}
            defaults.update({"map_kwargs": {}, "map_dir_kwargs": {}})
            clashing = [name for name in _MAP_FIELDS if getattr(self, name) != defaults[name]]
            if clashing:
                raise ValueError(
                    f"map_sources replaces the other map settings; pass them inside its entries, not {clashing}"
                )
            object.__setattr__(self, "map_sources", check_map_sources(self.map_sources))
            return
        if self.map_path is not None and isinstance(self.map_path, os.PathLike):
            object.__setattr__(self, "map_path", os.fspath(self.map_path))
        source = resolve_map_settings(
            self.map_source, self.map_kwargs, self.map_dir, self.map_dir_kwargs, self.map_path
        )
        object.__setattr__(self, "map_source", source)

    def _warn_degenerate(self, prior: float) -> None:
        """Warn about log-odds settings that fill the map with phantom obstacles (docs: ism.md, Choose
        the log-odds settings): with ``p_hit >= 1 - prior`` a single spurious reading takes a cell
        from the prior to 0.5 or above, and far behind walls nothing clears it again."""
        if self.ism != "logodds":
            return
        p_hit = float(self.ism_options.get("p_hit", 0.7))
        if p_hit >= 1.0 - prior:
            warnings.warn(
                f"ism='logodds' with p_hit={p_hit} >= 1 - prior = {1.0 - prior:.3g}: one spurious reading takes a "
                f"cell from the prior to P >= 0.5, so random readings leave phantom obstacles; keep p_hit < 1 - prior",
                UserWarning,
                stacklevel=4,
            )

    def _check_ism_options(self) -> None:
        """Run the method once on a 3 x 3 probe map, so that bad ``ism_options`` fail here, not at reset."""
        probe = OccupancyGrid((3, 3), 1.0, prior=0.1)
        try:
            update_scan(probe, (1.5, 1.5, 0.0), [0.0], [math.inf], self.sensor, self.ism, **self.ism_options)
        except (TypeError, ValueError) as err:
            raise type(err)(f"ism_options {self.ism_options!r} do not suit ism={self.ism!r}: {err}") from None

    @property
    def sim(self) -> BeamModel:
        """The beam model that simulates readings."""
        return self.sensor if self.sim_sensor is None else self.sim_sensor

    @classmethod
    def from_kwargs(cls, config: EnvConfig | dict | None = None, **overrides: Any) -> EnvConfig:
        """A config from a base (a config, a dict or None for the defaults) and keyword overrides."""
        base: dict[str, Any] = {}
        if isinstance(config, EnvConfig):
            base = {f.name: getattr(config, f.name) for f in fields(cls)}
        elif isinstance(config, dict):
            base = dict(config)
        elif config is not None:
            raise TypeError(f"config must be an EnvConfig, a dict or None, got {type(config).__name__}")
        merged = {**base, **overrides}
        check_keys(merged, [f.name for f in fields(cls)], "env setting(s)")
        return cls(**merged)
