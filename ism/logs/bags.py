"""Reading ROS bags: laser scans and the poses they were taken from, as an :class:`ism.logs.carmen.LaserLog`.

ROS 1 bags (a ``.bag`` file) and ROS 2 bags (a folder with ``metadata.yaml``, or its single
``.db3`` (sqlite3) or ``.mcap`` file) are read with the pure-Python ``rosbags`` package; no ROS
install is needed. A bag maps as a CARMEN log does: :func:`read_bag` returns the same
:class:`~ism.logs.carmen.LaserLog` that :func:`ism.logs.carmen.read_carmen` does, and
:mod:`ism.logs.logmap` maps either.

- **Scans**: ``sensor_msgs/msg/LaserScan`` on a named topic. The bearings are
  ``angle_min + i angle_increment``; ``range_min``, ``range_max`` and the angles come from the
  messages and must be the same in every scan, as must the number of ranges. NaN, ``+-inf`` and
  readings outside ``[range_min, range_max)`` become max readings (``inf``), as slam_gmapping
  does (REP 117's NaN and ``+-inf`` codes, and drivers that write ``range_max`` or 0 for no
  return). A scan's time is its header stamp (its first beam; the motion during one sweep is
  neglected, as gmapping does).
- **Poses**: either ``nav_msgs/msg/Odometry`` on a named topic (the pose of its
  ``child_frame_id`` in its header's frame), or ``/tf`` (``tf2_msgs/msg/TFMessage``) from a
  fixed frame down to a named base frame, through any chain of transforms. Each transform is
  read in the plane (x, y and the heading of its x axis); a chain is composed in SE(2).
- **Matching**: every transform that changes over time is interpolated at each scan's stamp,
  linearly in x and y and on the circle in heading (the shorter way round). A scan outside the
  time span of the poses is skipped with a warning (tf refuses to extrapolate too).
- **The laser's mounting**: the transform from the base frame to the scan's ``frame_id`` (or a
  named laser frame), from ``/tf_static`` (or ``/tf``); the poses in the log are the laser's.

Bad input is a ``ValueError`` that names the option and what is allowed: a missing topic (the
bag's topics are listed), a topic of another type, a bag without poses, time stamps that go
back on a topic, scans of different lengths or angles, a missing frame, a corrupt or truncated
file.

**Layering.** ``ism`` imports numpy and numba only (``design.md``); this module is the one
place that reads a third-party file format, and it keeps ``rosbags`` out of ``import ism``:
the package is imported inside :func:`read_bag` and :func:`bag_topics` only, so the kernels,
the envs and their worker processes never load it. The module lives in ``ism`` beside
:mod:`ism.logs.carmen` because a bag is a laser log like a CARMEN file and the library (not a script)
must be able to read it. ``rosbags`` is a core dependency of the distribution (pure Python; its
own dependencies are small), so ``pip install -e .`` can map a bag.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ism.logs.carmen import MAX_BEAMS, LaserLog

__all__ = ["BAG_SUFFIXES", "BagError", "bag_topics", "interpolate_poses", "is_bag", "read_bag", "yaw_from_quaternion"]

#: File suffixes of a bag: ROS 1, and the two ROS 2 storage formats (sqlite3, MCAP).
BAG_SUFFIXES = (".bag", ".db3", ".mcap")
SCAN_TYPE = "sensor_msgs/msg/LaserScan"
ODOM_TYPE = "nav_msgs/msg/Odometry"
#: /tf's types: tf2's, and ROS 1's older tf (the same fields).
TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")


class BagError(ValueError):
    """A bag that cannot be mapped as asked: the message names the option or topic and what is allowed."""


def is_bag(path: str | os.PathLike) -> bool:
    """Whether ``path`` names a ROS bag: a ``.bag``, ``.db3`` or ``.mcap`` file, or a folder (a ROS 2 bag)."""
    path = Path(path)
    return path.is_dir() or path.suffix.lower() in BAG_SUFFIXES


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """The heading (radians, in ``[-pi, pi]``) of the x axis of the rotation ``(x, y, z, w)`` seen from above.

    ``atan2(R[1, 0], R[0, 0])`` of the rotation matrix, written without dividing by the norm, so
    a quaternion that is not quite unit gives the same heading.
    """
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def _wrap(theta: np.ndarray) -> np.ndarray:
    """Angles into ``[-pi, pi]``; angles already there are returned unchanged, bit for bit."""
    theta = np.asarray(theta, dtype=np.float64)
    out = np.abs(theta) > math.pi
    return np.where(out, np.remainder(theta + math.pi, 2.0 * math.pi) - math.pi, theta)


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The planar transform ``a * b`` of ``(..., 3)`` arrays ``(x_m, y_m, heading_rad)``, ``b`` in ``a``'s frame."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    return np.stack([x, y, _wrap(a[..., 2] + b[..., 2])], axis=-1)


def interpolate_poses(times_ns: np.ndarray, poses: np.ndarray, query_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses at ``query_ns``, linear in x and y and on the circle in heading, from poses at ``times_ns``.

    :param times_ns: ``(n,)`` increasing integer stamps (nanoseconds).
    :param poses: ``(n, 3)`` poses ``(x_m, y_m, heading_rad)`` at those stamps.
    :param query_ns: ``(m,)`` integer stamps.
    :returns: ``(m, 3)`` poses, and an ``(m,)`` mask of the stamps inside ``[times_ns[0],
        times_ns[-1]]`` (the others' rows are NaN). A stamp equal to one of ``times_ns`` gets that
        pose exactly; the heading goes the shorter way round between two poses.
    """
    times_ns = np.asarray(times_ns, dtype=np.int64)
    poses = np.asarray(poses, dtype=np.float64)
    query_ns = np.asarray(query_ns, dtype=np.int64)
    if times_ns.ndim != 1 or times_ns.size < 1 or poses.shape != (times_ns.size, 3):
        raise ValueError(f"times_ns must be (n,) with n >= 1 and poses (n, 3), got {times_ns.shape} and {poses.shape}")
    if np.any(np.diff(times_ns) <= 0):
        raise ValueError("times_ns must be strictly increasing")
    inside = (query_ns >= times_ns[0]) & (query_ns <= times_ns[-1])
    out = np.full((query_ns.size, 3), np.nan)
    k = np.clip(np.searchsorted(times_ns, query_ns, side="right") - 1, 0, times_ns.size - 1)
    exact = inside & (times_ns[k] == query_ns)
    out[exact] = poses[k[exact]]
    between = inside & ~exact
    if np.any(between):
        k0 = k[between]
        p0, p1 = poses[k0], poses[k0 + 1]
        # Integer differences first: stamps since 1970 in float64 would lose the nanoseconds.
        alpha = ((query_ns[between] - times_ns[k0]) / (times_ns[k0 + 1] - times_ns[k0]))[:, None]
        step = p1 - p0
        step[:, 2] = _wrap(step[:, 2])
        out[between] = p0 + alpha * step
        out[between, 2] = _wrap(out[between, 2])
    return out, inside


@dataclass
class _Series:
    """One transform over time (a pose series), or a constant one (``static``)."""

    where: str  # the topic it came from, for messages
    times_ns: list
    poses: list
    static: bool = False
    flipped: bool = False  # a transform that turns the z axis down (seen once is enough to refuse)

    def add(self, t_ns: int, pose: tuple, number: int) -> None:
        if self.times_ns and t_ns < self.times_ns[-1]:
            raise BagError(
                f"{self.where}: the stamp of message {number} ({t_ns * 1e-9:.9f} s) is earlier than the one "
                f"before it ({self.times_ns[-1] * 1e-9:.9f} s); time stamps on a topic must not go back"
            )
        if self.times_ns and t_ns == self.times_ns[-1]:  # the same stamp again: the later message holds
            self.poses[-1] = pose
            return
        self.times_ns.append(t_ns)
        self.poses.append(pose)

    def at(self, query_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The transform at ``query_ns`` and the mask of the stamps it covers."""
        poses = np.array(self.poses, dtype=np.float64)
        if self.static:
            return np.broadcast_to(poses[-1], (query_ns.size, 3)).copy(), np.ones(query_ns.size, dtype=bool)
        if len(self.times_ns) == 1:  # one pose covers its own stamp only
            inside = query_ns == self.times_ns[0]
            return np.where(inside[:, None], poses[0], np.nan), inside
        return interpolate_poses(np.array(self.times_ns, dtype=np.int64), poses, query_ns)


def _stamp_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _frame(name: str) -> str:
    return name.lstrip("/")  # ROS 1 frames are often written "/base_link"; tf2 drops the slash


def _planar(transform, where: str) -> tuple[tuple[float, float, float], bool]:
    """``(x, y, heading)`` of a ``geometry_msgs`` pose or transform, and whether it turns the z axis down."""
    p = transform.translation if hasattr(transform, "translation") else transform.position
    q = transform.rotation if hasattr(transform, "rotation") else transform.orientation
    vals = (p.x, p.y, q.x, q.y, q.z, q.w)
    if not all(math.isfinite(v) for v in vals) or q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w < 1e-12:
        raise BagError(f"{where}: a pose must have a finite position and a non-zero quaternion, got {vals}")
    # R[2, 2], the z component of the rotated z axis: below zero, a laser in that frame scans
    # clockwise in the parent's plane and its bearings would be mirrored.
    z_up = q.w * q.w - q.x * q.x - q.y * q.y + q.z * q.z
    return (float(p.x), float(p.y), yaw_from_quaternion(q.x, q.y, q.z, q.w)), z_up < 0.0


class _TfTree:
    """The transforms of ``/tf`` and ``/tf_static``: each frame's parent and the transform to it."""

    def __init__(self) -> None:
        self.edges: dict[str, tuple[str, _Series]] = {}  # child -> (parent, transform parent -> child)

    def add(self, msg, topic: str, number: int, static: bool) -> None:
        for tf in msg.transforms:
            parent, child = _frame(tf.header.frame_id), _frame(tf.child_frame_id)
            where = f"{topic} ({parent} -> {child})"
            known = self.edges.get(child)
            if known is None:
                known = (parent, _Series(where, [], [], static))
                self.edges[child] = known
            elif known[0] != parent:
                raise BagError(f"{topic}: frame {child!r} has two parents, {known[0]!r} and {parent!r}")
            pose, flipped = _planar(tf.transform, where)
            known[1].flipped |= flipped
            if static:  # a latched transform: the last one published holds at every time
                known[1].times_ns[:] = [0]
                known[1].poses[:] = [pose]
                known[1].static = True
            else:
                known[1].add(_stamp_ns(tf.header), pose, number)

    def describe(self) -> str:
        return ", ".join(f"{p} -> {c}" for c, (p, _) in sorted(self.edges.items())) or "none"

    def root(self, frame: str) -> str:
        seen = {frame}
        while frame in self.edges:
            frame = self.edges[frame][0]
            if frame in seen:
                raise BagError(f"/tf: the frames form a loop through {frame!r}")
            seen.add(frame)
        return frame

    def chain(self, ancestor: str, frame: str, what: str) -> list[_Series]:
        """The transforms from ``ancestor`` down to ``frame``, in that order."""
        chain: list[_Series] = []
        node = frame
        while node != ancestor:
            if node not in self.edges or len(chain) > len(self.edges):
                raise BagError(
                    f"{what}: no chain of transforms from frame {ancestor!r} down to frame {frame!r} in /tf or "
                    f"/tf_static (their transforms: {self.describe()})"
                )
            parent, series = self.edges[node]
            chain.append(series)
            node = parent
        if sum(series.flipped for series in chain) % 2:
            raise BagError(
                f"{what}: the transforms from {ancestor!r} to {frame!r} turn it upside down (its z axis points "
                "down), which mirrors the scan; not supported"
            )
        return chain[::-1]


def _evaluate(chain: list[_Series], query_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The composed pose of a chain of transforms at ``query_ns``, and where every link of it is known."""
    pose = np.zeros((query_ns.size, 3))
    known = np.ones(query_ns.size, dtype=bool)
    for series in chain:
        step, ok = series.at(query_ns)
        pose, known = compose(pose, step), known & ok
    return pose, known


def _open_reader(path: Path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    if not path.exists():
        raise BagError(f"bag {str(path)!r} does not exist")
    if not is_bag(path):
        raise BagError(f"bag {str(path)!r} must be a ROS 1 .bag file, a ROS 2 bag folder, or a .db3 or .mcap file")
    # Bags that embed their message definitions (ROS 1, ROS 2 from Iron on) are read with them;
    # older ROS 2 bags with the standard definitions of Humble.
    return AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))


def _messages(reader, topics: dict, topic: str, option: str, msgtypes: tuple) -> Iterator[tuple[int, Any]]:
    """``(number, message)`` for each message on ``topic`` (1-based), after checking that it is there."""
    if topic not in topics:
        listed = ", ".join(f"{name} ({info.msgtype})" for name, info in sorted(topics.items())) or "none"
        raise BagError(f"{option} {topic!r} is not a topic of the bag; its topics: {listed}")
    if topics[topic].msgtype not in msgtypes:
        raise BagError(f"{option} {topic!r} must carry {' or '.join(msgtypes)}, but it carries {topics[topic].msgtype}")
    connections = [c for c in reader.connections if c.topic == topic]
    for number, (connection, _, raw) in enumerate(reader.messages(connections=connections), start=1):
        yield number, reader.deserialize(raw, connection.msgtype)


@dataclass
class _Scans:
    """The scans of a topic as they are read, with the fields every scan must share."""

    topic: str
    stamps_ns: list
    ranges: list
    numbers: list
    frame: str = ""
    geometry: tuple = ()  # (n_ranges, angle_min, angle_increment, range_min, range_max), from the first scan

    def add(self, number: int, msg) -> None:
        where = f"scan_topic {self.topic!r}, message {number}"
        ranges = np.asarray(msg.ranges, dtype=np.float32)
        geometry = (ranges.size, msg.angle_min, msg.angle_increment, msg.range_min, msg.range_max)
        if not self.geometry:
            self._check_geometry(geometry, where)
            self.geometry, self.frame = geometry, _frame(msg.header.frame_id)
        elif _frame(msg.header.frame_id) != self.frame:
            raise BagError(
                f"{where}: frame_id {msg.header.frame_id!r}, but the first scan's is {self.frame!r}; "
                "one scan topic must come from one laser"
            )
        elif ranges.size != self.geometry[0]:
            raise BagError(f"{where}: {ranges.size} ranges, but the first scan has {self.geometry[0]}")
        elif geometry != self.geometry:
            raise BagError(
                f"{where}: angle_min, angle_increment, range_min, range_max are {geometry[1:]}, but the first "
                f"scan's are {self.geometry[1:]}; every scan must share them"
            )
        t = _stamp_ns(msg.header)
        if self.stamps_ns and t < self.stamps_ns[-1]:
            raise BagError(
                f"{where}: stamp {t * 1e-9:.9f} s is earlier than the scan before it "
                f"({self.stamps_ns[-1] * 1e-9:.9f} s); time stamps on a topic must not go back"
            )
        self.stamps_ns.append(t)
        self.ranges.append(ranges)
        self.numbers.append(number)

    @staticmethod
    def _check_geometry(geometry: tuple, where: str) -> None:
        n, angle_min, increment, range_min, range_max = geometry
        if not 1 <= n <= MAX_BEAMS:
            raise BagError(f"{where}: a scan must have 1 to {MAX_BEAMS} ranges (ism.logs.carmen.MAX_BEAMS), got {n}")
        if not (math.isfinite(angle_min) and math.isfinite(increment) and (increment != 0.0 or n == 1)):
            raise BagError(
                f"{where}: angle_min and angle_increment must be finite and angle_increment non-zero, "
                f"got {angle_min}, {increment}"
            )
        if not (math.isfinite(range_min) and math.isfinite(range_max) and 0.0 <= range_min < range_max):
            raise BagError(f"{where}: need 0 <= range_min < range_max, both finite; got {range_min}, {range_max}")

    def log_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The ranges in metres with every invalid reading a max reading (``inf``), and the bearings."""
        n, angle_min, increment, range_min, range_max = self.geometry
        r = np.vstack(self.ranges).astype(np.float64)
        with np.errstate(invalid="ignore"):
            valid = np.isfinite(r) & (r >= range_min) & (r < range_max)
        r[~valid] = np.inf
        return r, float(angle_min) + np.arange(n) * float(increment)


def _odometry(reader, topics: dict, topic: str) -> tuple[_Series, str]:
    """The pose series of an Odometry topic and its child frame (the base frame)."""
    series = _Series(f"odom_topic {topic!r}", [], [])
    child = None
    for number, msg in _messages(reader, topics, topic, "odom_topic", (ODOM_TYPE,)):
        frame = _frame(msg.child_frame_id)
        if child is None:
            child = frame
        elif frame != child:
            raise BagError(f"odom_topic {topic!r}, message {number}: child_frame_id {frame!r}, earlier {child!r}")
        pose, _ = _planar(msg.pose.pose, f"odom_topic {topic!r}, message {number}")
        series.add(_stamp_ns(msg.header), pose, number)
    if child is None:
        raise BagError(f"odom_topic {topic!r} holds no message: the bag has no poses there")
    return series, child


def _tf_tree(reader, topics: dict, tf_topic: str, tf_static_topic: str) -> _TfTree:
    tree = _TfTree()
    for topic, static, option in ((tf_static_topic, True, "tf_static_topic"), (tf_topic, False, "tf_topic")):
        if topic in topics:
            for number, msg in _messages(reader, topics, topic, option, TF_TYPES):
                tree.add(msg, topic, number, static)
    return tree


def bag_topics(path: str | os.PathLike) -> dict[str, str]:
    """The topics of a bag and their message types (``{"/scan": "sensor_msgs/msg/LaserScan", ...}``)."""
    path = Path(path)
    with _BagReading(path) as reader:
        return {name: info.msgtype for name, info in sorted(reader.topics.items())}


class _BagReading:
    """Open a bag for reading. Any failure of the file itself (rosbags raises many kinds of error for
    a damaged or truncated file, some of them ValueErrors) becomes a :class:`BagError` naming it;
    this module's own BagErrors pass through."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.reader: Any = None

    def _damaged(self, err: BaseException) -> BagError:
        return BagError(f"cannot read bag {str(self.path)!r}: {type(err).__name__}: {err}")

    def __enter__(self):
        try:
            self.reader = _open_reader(self.path)
            self.reader.open()
        except BagError:
            raise
        except Exception as err:
            raise self._damaged(err) from err
        return self.reader

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.reader.close()
        except Exception as err:
            if exc is None:
                raise self._damaged(err) from err
        if exc is not None and not isinstance(exc, BagError) and isinstance(exc, Exception):
            raise self._damaged(exc) from exc


def _check_names(**names: str | None) -> None:
    for name, value in names.items():
        if value is not None and (not isinstance(value, str) or not value.strip("/")):
            raise BagError(f"{name} must be a non-empty name, got {value!r}")


def read_bag(
    path: str | os.PathLike,
    scan_topic: str = "/scan",
    *,
    odom_topic: str | None = None,
    base_frame: str | None = None,
    laser_frame: str | None = None,
    fixed_frame: str | None = None,
    tf_topic: str = "/tf",
    tf_static_topic: str = "/tf_static",
) -> LaserLog:
    """Read the laser scans of a ROS bag and the laser's pose at each (see the module's docstring).

    Give the poses' source as exactly one of ``odom_topic`` and ``base_frame``.

    :param path: a ROS 1 ``.bag`` file, a ROS 2 bag folder, or a ROS 2 ``.db3``/``.mcap`` file.
    :param scan_topic: the ``sensor_msgs/msg/LaserScan`` topic.
    :param odom_topic: a ``nav_msgs/msg/Odometry`` topic: the poses of its ``child_frame_id``.
    :param base_frame: the robot's frame, whose poses come from ``tf_topic``.
    :param laser_frame: the laser's frame (default: the scans' ``header.frame_id``); its mounting
        on the base frame comes from ``tf_static_topic`` (or ``tf_topic``).
    :param fixed_frame: with ``base_frame``, the frame the poses are given in (default: the root
        of the base frame's tree, e.g. ``map`` above ``odom``).
    :returns: a :class:`~ism.logs.carmen.LaserLog` of the scans inside the poses' time span: the laser's
        poses, ranges with max readings as ``inf``, ``times_s`` the scans' stamps, ``line_numbers``
        their message numbers on ``scan_topic``, ``range_min_m``/``range_max_m`` the messages'.
    :raises ValueError: for any bad input (see the module's docstring).
    """
    _check_names(
        scan_topic=scan_topic,
        odom_topic=odom_topic,
        base_frame=base_frame,
        laser_frame=laser_frame,
        fixed_frame=fixed_frame,
        tf_topic=tf_topic,
        tf_static_topic=tf_static_topic,
    )
    if (odom_topic is None) == (base_frame is None):
        raise BagError(
            "give the poses' source as exactly one of odom_topic (a nav_msgs/msg/Odometry topic) and base_frame "
            f"(a frame whose poses are on {tf_topic}), got odom_topic={odom_topic!r}, base_frame={base_frame!r}"
        )
    if fixed_frame is not None and base_frame is None:
        raise BagError("fixed_frame goes with base_frame (poses from /tf); an Odometry topic names its own frame")
    path = Path(path)
    with _BagReading(path) as reader:
        topics = reader.topics
        scans = _Scans(scan_topic, [], [], [])
        for number, msg in _messages(reader, topics, scan_topic, "scan_topic", (SCAN_TYPE,)):
            scans.add(number, msg)
        if not scans.stamps_ns:
            raise BagError(f"scan_topic {scan_topic!r} holds no message")
        tree = _tf_tree(reader, topics, tf_topic, tf_static_topic)
        odometry = _odometry(reader, topics, odom_topic) if odom_topic is not None else None
    return _assemble(path, scans, tree, odometry, base_frame, laser_frame, fixed_frame)


def _assemble(path, scans: _Scans, tree: _TfTree, odometry, base_frame, laser_frame, fixed_frame) -> LaserLog:
    """The laser's poses at the scans' stamps, and the log of the scans they cover."""
    stamps = np.array(scans.stamps_ns, dtype=np.int64)
    laser = _frame(laser_frame) if laser_frame is not None else scans.frame
    laser_from = "laser_frame" if laser_frame is not None else "the scans' header.frame_id"
    if odometry is not None:
        series, base = odometry
        base_from = "the odometry's child_frame_id"
        base_pose, known = series.at(stamps)
    else:
        base, base_from = _frame(base_frame), "base_frame"
        fixed = _frame(fixed_frame) if fixed_frame is not None else tree.root(base)
        chain = tree.chain(fixed, base, "fixed_frame/base_frame")
        if all(link.static for link in chain):
            raise BagError(
                f"base_frame {base!r} has no moving transform on /tf below frame {fixed!r}: the bag has no poses "
                f"of it (its transforms: {tree.describe()})"
            )
        base_pose, known = _evaluate(chain, stamps)
    what = f"the laser's mount (base frame {base!r}: {base_from}; laser frame {laser!r}: {laser_from})"
    mount, mounted = _evaluate(tree.chain(base, laser, what), stamps)
    known &= mounted
    if not np.any(known):
        raise BagError(
            f"no scan falls within the time span of the poses: the scans run from {stamps[0] * 1e-9:.3f} s to "
            f"{stamps[-1] * 1e-9:.3f} s"
        )
    if not np.all(known):
        warnings.warn(
            f"{path.name}: {int(np.sum(~known))} of {stamps.size} scans lie outside the poses' time span; skipped",
            stacklevel=3,
        )
    ranges, bearings = scans.log_arrays()
    poses = compose(base_pose[known], mount[known])
    _, _, _, range_min, range_max = scans.geometry
    return LaserLog(
        ranges[known],
        poses,
        bearings,
        stamps[known] * 1e-9,
        np.array(scans.numbers, dtype=np.int64)[known],
        path.name,
        range_min_m=float(range_min),
        range_max_m=float(range_max),
    )
