"""The settings of a log mapping (:func:`agents.maplog.mapping.map_log_files`), light: the parser of
``scripts/map_log.py`` reads their defaults, so this module loads no numpy, numba or envs."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from agents.common.configs import RunConfig, as_path

__all__ = ["MapLogConfig"]


@dataclass(frozen=True)
class MapLogConfig(RunConfig):
    """The settings of a log mapping (every default defined here once; ``scripts/map_log.py`` shows them).

    :param log: a CARMEN log (plain or .gz) with FLASER lines, or a ROS bag (a ROS 1 ``.bag`` file,
        a ROS 2 bag folder or its ``.db3``/``.mcap`` file).
    :param methods: the scan-update methods (names of :data:`ism.METHODS`).
    :param resolution_m: the cell side in metres.
    :param out: the output folder.
    :param heldout_every: keep every K-th scan out of the maps (None: map every scan).
    :param json_path: also write the figures to this JSON file.
    :param no_return: a CARMEN log's no-return code in metres, or ``"auto"``: the commonest top reading.
    :param max_range_m: the beam model's ``z_max``; None: a bag's ``range_max``, else 30.
    :param prior: prior occupancy of every cell.
    :param calibrate: also fit the beam model and the prior to the mapping scans, and map with both models.
    :param scan_topic: a bag's ``sensor_msgs/LaserScan`` topic; None: ``/scan``.
    :param odom_topic: a bag's poses from this ``nav_msgs/Odometry`` topic.
    :param base_frame: or: the poses of this frame from ``/tf``.
    :param laser_frame: the laser's frame; None: the scans' ``frame_id``.
    :param fixed_frame: with ``base_frame``, the poses' frame; None: the root of its tf tree.
    """

    log: Path
    methods: tuple[str, ...] = ("exact", "logodds")
    resolution_m: float = 0.05
    out: Path = Path("results/logs")
    heldout_every: int | None = None
    json_path: Path | None = None
    no_return: str | float = "auto"
    max_range_m: float | None = None
    prior: float = 0.1
    calibrate: bool = False
    scan_topic: str | None = None
    odom_topic: str | None = None
    base_frame: str | None = None
    laser_frame: str | None = None
    fixed_frame: str | None = None

    WHAT = "map-log setting(s)"

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: the normalised values are set once, here
        set_(self, "log", as_path(self.log, "log"))
        set_(self, "out", as_path(self.out, "out"))
        if self.json_path is not None:
            set_(self, "json_path", as_path(self.json_path, "json_path"))
        methods = list(self.methods) if isinstance(self.methods, (list, tuple)) else []
        if not methods or not all(isinstance(m, str) for m in methods):
            raise ValueError(f"methods must be a non-empty list of method names, got {self.methods!r}")
        set_(self, "methods", tuple(methods))
        if self.no_return != "auto" and not (
            isinstance(self.no_return, (int, float)) and 0.0 < self.no_return < float("inf")
        ):
            raise ValueError(f"no_return must be 'auto' or a positive number of metres, got {self.no_return!r}")
