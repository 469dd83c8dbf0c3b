"""The settings of a log mapping (:func:`agents.maplog.mapping.map_log_files`) and of a depth
sequence's (:func:`agents.maplog.depthmap.map_depth_files`), light: the parsers of
``scripts/map_log.py`` and ``scripts/map_depth.py`` read their defaults, so this module loads no
numpy, numba or envs."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from agents.common.configs import RunConfig, as_path

__all__ = ["DepthMapConfig", "MapLogConfig"]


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
    :param max_range_m: the beam model's ``z_max``; None: :func:`ism.logs.logmap.z_max_for_log` (a
        log's 30 m, a bag's ``range_max`` unless it lies far beyond every return).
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


@dataclass(frozen=True)
class DepthMapConfig:
    """The settings of ``scripts/map_depth.py`` (:mod:`agents.maplog.depthmap`).

    :param path: a TUM RGB-D sequence folder or a depth ``.npz`` file.
    :param methods: update methods (:data:`ism.METHODS3D`).
    :param resolution_m: the voxel side.
    :param out: the output folder.
    :param every: map every ``every``-th image.
    :param pixel_stride: take every ``pixel_stride``-th pixel of a row and every such row.
    :param max_range_m: the beam model's maximum range.
    :param prior: every voxel's prior; None: the first author's obstacle density at the voxel side.
    :param intrinsics: ``(fx, fy, cx, cy)``; None: the file's, or the TUM default.
    :param depth_scale: a TUM sequence's PNG units per metre.
    :param max_voxels: refuse a grid of more voxels than this.
    :param progress: a progress bar (one line per stage off a terminal).
    """

    path: Path
    methods: tuple[str, ...] = ("exact",)
    resolution_m: float = 0.05
    out: Path = Path("results/depth")
    every: int = 1
    pixel_stride: int = 4
    max_range_m: float = 4.5
    prior: float | None = None
    intrinsics: tuple[float, float, float, float] | None = None
    depth_scale: float = 5000.0  # TUM RGB-D's
    max_voxels: int = 2**27  # 1 GB of float64 probabilities
    progress: bool = True

    def __post_init__(self) -> None:
        from ism.grid3d import MAX_VOXELS  # deferred: ism loads numba, and --help reads this class
        from ism.scan3d import METHODS3D

        if not self.methods or any(m not in METHODS3D for m in self.methods):
            raise ValueError(f"methods must be a non-empty list of {sorted(METHODS3D)}, got {list(self.methods)}")
        for name in ("resolution_m", "max_range_m"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a positive number of metres, got {value!r}")
        for name in ("every", "pixel_stride", "max_voxels"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.max_voxels > MAX_VOXELS:
            raise ValueError(
                f"max_voxels must be at most {MAX_VOXELS:,} (ism.grid3d.MAX_VOXELS), got {self.max_voxels}"
            )
        if self.prior is not None and not 0.0 < self.prior < 1.0:
            raise ValueError(f"prior must lie in (0, 1), got {self.prior!r}")

    @property
    def map_prior(self) -> float:
        """The prior the maps start at."""
        from ism import density_prior  # deferred: ism loads numba, and --help reads this class

        return self.prior if self.prior is not None else density_prior(self.resolution_m)
