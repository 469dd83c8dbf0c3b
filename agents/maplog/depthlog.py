"""Recorded depth images and the camera's poses, as ``scripts/map_depth.py`` reads them: a TUM
RGB-D sequence folder or one ``.npz`` file, as a :class:`DepthSequence`.

- **A TUM RGB-D sequence** (the benchmark of Sturm et al., 2012, and any folder in its form):
  ``depth.txt`` (``timestamp filename`` per line, ``#`` comments), the 16-bit PNG depth images it
  names (``depth_scale`` units per metre, 5000 in the benchmark; 0 for no depth), and
  ``groundtruth.txt`` (``timestamp tx ty tz qx qy qz qw``: the optical frame's pose in the world,
  x right, y down, z along the view). Each image's pose is the ground truth's at its stamp,
  linear in position and spherical (scipy's ``Slerp``) in rotation between the two nearest poses; an image
  outside the ground truth's span is skipped and counted. The intrinsics are not in the folder:
  pass them (``fx, fy, cx, cy``), or take the benchmark's default, (525, 525, 319.5, 239.5).
- **An .npz file** with ``depth_m`` (``(n, height, width)`` metres, 0, NaN or inf for no depth),
  ``poses`` (``(n, 4, 4)`` world-from-optical transforms, or ``(n, 7)`` rows ``tx ty tz qx qy qz
  qw``), ``intrinsics`` (``fx, fy, cx, cy``) and optionally ``times_s``.

Images are read one at a time (a sequence of 800 images of 640 x 480 is 490 MB as uint16). Bad
input is a ``ValueError`` naming the file, the line or the key and what is allowed; nothing is
mapped from a sequence that fails its checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from envs.loaders import open_image
from ism.camera import MAX_PIXELS

__all__ = ["TUM_DEFAULT_INTRINSICS", "TUM_DEPTH_SCALE", "DepthSequence", "read_depth_sequence"]

#: 16-bit depth units per metre in the TUM RGB-D benchmark's PNGs.
TUM_DEPTH_SCALE = 5000.0
#: The benchmark's default intrinsics ``fx, fy, cx, cy`` (its "ROS default" for uncalibrated Kinects).
TUM_DEFAULT_INTRINSICS = (525.0, 525.0, 319.5, 239.5)


@dataclass(frozen=True)
class DepthSequence:
    """Depth images with their poses (the module's docstring).

    :param name: the sequence's name (its folder's or file's stem).
    :param width: pixels per row; ``height`` rows.
    :param intrinsics: ``(fx, fy, cx, cy)`` in pixels.
    :param times_s: ``(n,)`` stamps.
    :param poses: ``(n, 4, 4)`` world-from-optical transforms (x right, y down, z along the view).
    :param skipped: images left out (outside the ground truth's time span).
    """

    name: str
    width: int
    height: int
    intrinsics: tuple[float, float, float, float]
    times_s: np.ndarray
    poses: np.ndarray
    skipped: int = 0
    _files: tuple[Path, ...] = field(default=(), repr=False)
    _depth_scale: float = field(default=TUM_DEPTH_SCALE, repr=False)
    _array: np.ndarray | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return int(self.times_s.size)

    def depth_m(self, i: int) -> np.ndarray:
        """Image ``i``'s depth in metres, float64 ``(height, width)``, NaN where it holds none."""
        if self._array is not None:
            depth = np.asarray(self._array[i], dtype=np.float64)
        else:
            path = self._files[i]
            try:
                with open_image(path) as im:
                    if im.size != (self.width, self.height):  # read from the header: nothing is decoded
                        raise ValueError(f"{path}: {im.size[0]} x {im.size[1]} pixels, not the first image's "
                                         f"{self.width} x {self.height}")  # fmt: skip
                    raw = np.asarray(im)
            except OSError as err:
                raise ValueError(f"{path}: not a readable depth image ({err})") from None
            if raw.ndim != 2 or raw.dtype.kind not in "ui":
                raise ValueError(
                    f"{path}: a depth image must be a {self.width} x {self.height} 16-bit grey PNG as the first "
                    f"image is, got {raw.dtype} of shape {raw.shape}"
                )
            depth = raw.astype(np.float64) / self._depth_scale
        return np.where((depth > 0.0) & np.isfinite(depth), depth, np.nan)


def _check_rows(rows: np.ndarray, where: str) -> None:
    if not np.all(np.isfinite(rows)) or np.any(np.linalg.norm(rows[:, -4:], axis=1) < 1e-9):
        raise ValueError(f"{where}: every pose must be finite with a nonzero quaternion")


def _transforms(positions: np.ndarray, rotations: Rotation) -> np.ndarray:
    out = np.tile(np.eye(4), (positions.shape[0], 1, 1))
    out[:, :3, :3] = rotations.as_matrix()
    out[:, :3, 3] = positions
    return out


def _poses(rows: np.ndarray, where: str) -> np.ndarray:
    """``(n, 4, 4)`` transforms of rows ``tx ty tz qx qy qz qw`` (scipy's quaternion order)."""
    _check_rows(rows, where)
    return _transforms(rows[:, :3], Rotation.from_quat(rows[:, 3:]))


def _table(path: Path, columns: int, what: str) -> list[list[str]]:
    """The rows of a TUM text file: whitespace-separated fields, ``#`` comments and blank lines skipped."""
    if not path.is_file():
        raise ValueError(f"{path.parent}: a TUM RGB-D sequence needs {path.name} ({what})")
    rows = []
    for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        fields = text.split()
        if len(fields) != columns:
            raise ValueError(f"{path}:{number}: expected {columns} fields ({what}), got {len(fields)}: {line!r}")
        rows.append(fields)
    if not rows:
        raise ValueError(f"{path}: no {what}")
    return rows


def _floats(rows: list[list[str]], path: Path) -> np.ndarray:
    try:
        return np.array(rows, dtype=np.float64)
    except ValueError:
        raise ValueError(f"{path}: every field must be a number") from None


def _check_intrinsics(intrinsics: object) -> tuple[float, float, float, float]:
    try:
        values = [float(v) for v in intrinsics]  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        values = []
    if len(values) != 4 or not all(math.isfinite(v) for v in values) or values[0] <= 0 or values[1] <= 0:
        raise ValueError(f"intrinsics must be four numbers fx, fy, cx, cy with fx, fy > 0, got {intrinsics!r}")
    return values[0], values[1], values[2], values[3]


def _read_tum(folder: Path, intrinsics: tuple[float, float, float, float], depth_scale: float) -> DepthSequence:
    depth_path, truth_path = folder / "depth.txt", folder / "groundtruth.txt"
    images = _table(depth_path, 2, "timestamp filename")
    truth = _floats(_table(truth_path, 8, "timestamp tx ty tz qx qy qz qw"), truth_path)
    try:
        stamps = np.array([float(t) for t, _ in images])
    except ValueError:
        raise ValueError(f"{depth_path}: every timestamp must be a number") from None
    if np.any(np.diff(stamps) <= 0) or np.any(np.diff(truth[:, 0]) <= 0):
        raise ValueError(f"{folder}: the timestamps of depth.txt and groundtruth.txt must increase")
    inside = (stamps >= truth[0, 0]) & (stamps <= truth[-1, 0])
    if not inside.any():
        raise ValueError(f"{folder}: no depth image lies within groundtruth.txt's time span")
    _check_rows(truth[:, 1:], str(truth_path))
    t = stamps[inside]
    # Position linear, rotation spherical (scipy's Slerp) between the ground truth's poses.
    position = np.stack([np.interp(t, truth[:, 0], truth[:, 1 + i]) for i in range(3)], axis=1)
    if truth.shape[0] == 1:
        rotations = Rotation.from_quat(np.repeat(truth[:, 4:], t.size, axis=0))
    else:
        rotations = Slerp(truth[:, 0], Rotation.from_quat(truth[:, 4:]))(t)
    poses = _transforms(position, rotations)
    files = tuple(folder / name for (_, name), keep in zip(images, inside, strict=True) if keep)
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise ValueError(f"{depth_path} names {len(missing)} image(s) that are not there, the first {missing[0]}")
    try:
        with open_image(files[0]) as im:
            width, height = im.size
    except OSError as err:
        raise ValueError(f"{files[0]}: not a readable depth image ({err})") from None
    if width * height > MAX_PIXELS:
        raise ValueError(f"{files[0]}: {width} x {height} pixels is more than a depth camera's {MAX_PIXELS:,}")
    return DepthSequence(folder.name, width, height, intrinsics, t, poses, int((~inside).sum()), files, depth_scale)


def _read_npz(path: Path, intrinsics: tuple[float, float, float, float] | None) -> DepthSequence:
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as err:
        raise ValueError(f"{path}: not a readable .npz file ({err})") from None
    with data:
        missing = [k for k in ("depth_m", "poses") if k not in data.files]
        if intrinsics is None and "intrinsics" not in data.files:
            missing.append("intrinsics")
        if missing:
            raise ValueError(f"{path}: a depth .npz needs the keys depth_m, poses and intrinsics; missing {missing}")
        depth = data["depth_m"]
        poses = np.asarray(data["poses"], dtype=np.float64)
        given = _check_intrinsics(data["intrinsics"] if intrinsics is None else intrinsics)
        times = np.asarray(data["times_s"], dtype=np.float64) if "times_s" in data.files else None
    if depth.ndim != 3 or depth.dtype.kind != "f" or depth.shape[0] < 1:
        raise ValueError(f"{path}: depth_m must be float (n, height, width) metres, got {depth.dtype} {depth.shape}")
    n, height, width = depth.shape
    if width * height > MAX_PIXELS:
        raise ValueError(f"{path}: {width} x {height} pixels is more than a depth camera's {MAX_PIXELS:,}")
    if np.any(depth < 0.0):
        raise ValueError(f"{path}: depth_m must be >= 0 (0, NaN or inf for no depth)")
    if poses.shape == (n, 7):
        poses = _poses(poses, f"{path}: poses")
    elif poses.shape != (n, 4, 4) or not np.all(np.isfinite(poses)):
        raise ValueError(f"{path}: poses must be ({n}, 4, 4) finite transforms or ({n}, 7) rows, got {poses.shape}")
    if times is None:
        times = np.arange(n, dtype=np.float64)
    elif times.shape != (n,) or not np.all(np.isfinite(times)):
        raise ValueError(f"{path}: times_s must be {n} finite stamps, got shape {times.shape}")
    return DepthSequence(path.stem, width, height, given, times, poses, 0, _array=depth)


def read_depth_sequence(
    path: str | Path, intrinsics: tuple[float, float, float, float] | None = None, depth_scale: float = TUM_DEPTH_SCALE
) -> DepthSequence:
    """The depth images and poses of a TUM RGB-D sequence folder or an ``.npz`` file (the module's docstring).

    :param path: the folder or the file.
    :param intrinsics: ``(fx, fy, cx, cy)``; None: the .npz file's, or the TUM default.
    :param depth_scale: a TUM sequence's PNG units per metre.
    """
    path = Path(path)
    if not math.isfinite(depth_scale) or depth_scale <= 0:
        raise ValueError(f"depth_scale must be a positive number of units per metre, got {depth_scale!r}")
    if path.is_dir():
        return _read_tum(path, _check_intrinsics(intrinsics or TUM_DEFAULT_INTRINSICS), float(depth_scale))
    if path.suffix.lower() == ".npz" and path.is_file():
        return _read_npz(path, None if intrinsics is None else _check_intrinsics(intrinsics))
    raise ValueError(f"{path}: a depth sequence is a TUM RGB-D folder (depth.txt, groundtruth.txt) or an .npz file")
