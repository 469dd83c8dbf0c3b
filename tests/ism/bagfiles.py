"""Writing small ROS bags for the tests, with rosbags' own writers: ROS 1, ROS 2 sqlite3, ROS 2 MCAP;
and the simulated episode of the env they are written from.

A bag is written from arrays whose values are known, so that what :func:`ism.logs.bags.read_bag`
reads back can be compared with them: scans (``LaserScan``), poses as ``nav_msgs/Odometry`` or as
``/tf`` transforms, and a laser mount on ``/tf_static``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from envs.env import ActiveMappingEnv
from ism.logs.bags import yaw_from_quaternion
from ism.logs.carmen import LaserLog

#: The three kinds of bag: ROS 1, and ROS 2 in each storage format.
KINDS = ("ros1", "sqlite3", "mcap")
TF = "tf2_msgs/msg/TFMessage"
OLD_TF = "tf/msg/tfMessage"


def typestore(kind: str):
    """The message types of ROS 1 Noetic (with tf2's TFMessage, which rosbags' Noetic store lacks) or ROS 2 Humble."""
    if kind == "ros1":
        store = get_typestore(Stores.ROS1_NOETIC)
        for name in (TF, OLD_TF):  # tf2's and ROS 1's older tf, the same fields
            store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", name))
        return store
    return get_typestore(Stores.ROS2_HUMBLE)


def quaternion_for_yaw(yaw: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of the rotation by ``yaw`` about z, nudged by a few ulps of ``z`` where that makes
    it decode to ``yaw`` bit for bit: the float64 quaternion is the bag's own precision, and the test
    compares the bag's map with the map of the episode's exact poses."""
    z, w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    for dz, dw in sorted(itertools.product(range(-4, 5), repeat=2), key=lambda d: abs(d[0]) + abs(d[1])):
        qz, qw = _nudge(z, dz), _nudge(w, dw)
        if yaw_from_quaternion(0.0, 0.0, qz, qw) == yaw:
            return 0.0, 0.0, qz, qw
    return 0.0, 0.0, z, w


def _nudge(value: float, ulps: int) -> float:
    for _ in range(abs(ulps)):
        value = math.nextafter(value, math.copysign(math.inf, ulps))
    return value


def planar_inverse(p: np.ndarray) -> np.ndarray:
    """The inverse of the planar transforms ``(x, y, heading)``."""
    p = np.asarray(p, dtype=np.float64)
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    x = -(c * p[..., 0] + s * p[..., 1])
    y = s * p[..., 0] - c * p[..., 1]
    return np.stack([x, y, -p[..., 2]], axis=-1)


@dataclass
class BagSpec:
    """What a test bag holds.

    :param scan_stamps_ns: the scans' header stamps.
    :param ranges: one array of readings per scan (written as float32; lengths may differ on purpose).
    :param pose_stamps_ns: the stamps of the poses.
    :param base_poses: ``(n, 3)`` poses of ``base_frame`` in ``odom_frame`` at those stamps.
    :param poses_as: ``"odom"`` (an Odometry topic), ``"tf"`` (``odom -> base_frame`` on /tf) or None.
    :param mount: the laser's pose in ``base_frame`` on /tf_static (None writes no mount).
    :param map_to_odom: a constant ``map -> odom`` transform written on /tf at every pose stamp (None: none).
    :param mount_quaternion: the mount's quaternion, when the test wants a 3-D one (default: from ``mount``).
    """

    scan_stamps_ns: Sequence[int]
    ranges: Sequence[np.ndarray]
    pose_stamps_ns: Sequence[int]
    base_poses: np.ndarray
    poses_as: str | None = "odom"
    mount: tuple[float, float, float] | None = (0.0, 0.0, 0.0)
    map_to_odom: tuple[float, float, float] | None = None
    mount_quaternion: tuple[float, float, float, float] | None = None
    angle_min: float = -math.pi
    angle_increment: float = 2.0 * math.pi / 90
    range_min: float = 0.1
    range_max: float = 3.0
    scan_topic: str = "/scan"
    odom_topic: str = "/odom"
    base_frame: str = "base_link"
    laser_frame: str = "laser"
    odom_frame: str = "odom"
    extra_topics: dict = field(default_factory=dict)  # topic -> msgtype, written with no message
    tf_msgtype: str = TF  # /tf's type (ROS 1 bags may have the older tf's)
    frame_ids: Sequence[str] | None = None  # each scan's frame_id (default: laser_frame)
    angle_increments: Sequence[float] | None = None  # each scan's angle_increment (default: angle_increment)


class _Out:
    """One writer for any kind: connections by topic, messages serialised for the bag's ROS version."""

    def __init__(self, path: Path, kind: str) -> None:
        self.kind, self.store = kind, typestore(kind)
        self.writer: Writer1 | Writer2
        if kind == "ros1":
            self.writer = Writer1(path)
        else:
            plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
            self.writer = Writer2(path, version=9, storage_plugin=plugin)
        self.connections: dict = {}
        self.seq = 0

    def connect(self, topic: str, msgtype: str) -> None:
        self.connections[topic] = (self.writer.add_connection(topic, msgtype, typestore=self.store), msgtype)

    def header(self, stamp_ns: int, frame: str):
        types = self.store.types
        stamp = types["builtin_interfaces/msg/Time"](sec=int(stamp_ns // 10**9), nanosec=int(stamp_ns % 10**9))
        if self.kind == "ros1":
            self.seq += 1
            return types["std_msgs/msg/Header"](seq=self.seq, stamp=stamp, frame_id=frame)
        return types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def write(self, topic: str, record_ns: int, msg) -> None:
        connection, msgtype = self.connections[topic]
        if self.kind == "ros1":
            raw = self.store.serialize_ros1(msg, msgtype)
        else:
            raw = self.store.serialize_cdr(msg, msgtype)
        self.writer.write(connection, int(record_ns), raw)

    def pose_parts(self, pose, quaternion=None):
        t = self.store.types
        q = quaternion if quaternion is not None else quaternion_for_yaw(float(pose[2]))
        position = t["geometry_msgs/msg/Vector3"](x=float(pose[0]), y=float(pose[1]), z=0.0)
        rotation = t["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])
        return position, rotation

    def transform(self, stamp_ns, parent, child, pose, quaternion=None):
        t = self.store.types
        position, rotation = self.pose_parts(pose, quaternion)
        return t["geometry_msgs/msg/TransformStamped"](
            header=self.header(stamp_ns, parent),
            child_frame_id=child,
            transform=t["geometry_msgs/msg/Transform"](translation=position, rotation=rotation),
        )


def _scan(out: _Out, spec: BagSpec, stamp_ns: int, ranges: np.ndarray, frame: str, increment: float):
    return out.store.types["sensor_msgs/msg/LaserScan"](
        header=out.header(stamp_ns, frame),
        angle_min=spec.angle_min,
        angle_max=spec.angle_min + (len(ranges) - 1) * increment,
        angle_increment=increment,
        time_increment=0.0,
        scan_time=0.1,
        range_min=spec.range_min,
        range_max=spec.range_max,
        ranges=np.asarray(ranges, dtype=np.float32),
        intensities=np.zeros(0, dtype=np.float32),
    )


def _odometry(out: _Out, spec: BagSpec, stamp_ns: int, pose):
    t = out.store.types
    position, rotation = out.pose_parts(pose)
    point = t["geometry_msgs/msg/Point"](x=position.x, y=position.y, z=0.0)
    zero = t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    return t["nav_msgs/msg/Odometry"](
        header=out.header(stamp_ns, spec.odom_frame),
        child_frame_id=spec.base_frame,
        pose=t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](position=point, orientation=rotation), covariance=np.zeros(36)
        ),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)
        ),
    )


def write_bag(path: Path, kind: str, spec: BagSpec) -> Path:
    """Write ``spec`` as a bag of ``kind`` at ``path`` (a ``.bag`` file for ROS 1, a folder for ROS 2).

    Each message is recorded at the largest header stamp of its topic so far, so a stamp that goes
    back is seen by the reader as a bag recorder would store it (in arrival order).
    """
    out = _Out(path, kind)
    with out.writer:
        out.connect(spec.scan_topic, "sensor_msgs/msg/LaserScan")
        if spec.poses_as == "odom":
            out.connect(spec.odom_topic, "nav_msgs/msg/Odometry")
        if spec.poses_as == "tf" or spec.map_to_odom is not None:
            out.connect("/tf", spec.tf_msgtype)
        if spec.mount is not None:
            out.connect("/tf_static", TF)
        for topic, msgtype in spec.extra_topics.items():
            out.connect(topic, msgtype)
        first = min([*spec.scan_stamps_ns, *spec.pose_stamps_ns])
        if spec.mount is not None:
            mount = out.transform(first, spec.base_frame, spec.laser_frame, spec.mount, spec.mount_quaternion)
            out.write("/tf_static", first, out.store.types[TF](transforms=[mount]))
        latest = -1
        for stamp, pose in zip(spec.pose_stamps_ns, spec.base_poses):
            latest = max(latest, int(stamp))
            transforms = []
            if spec.map_to_odom is not None:
                transforms.append(out.transform(stamp, "map", spec.odom_frame, spec.map_to_odom))
            if spec.poses_as == "odom":
                out.write(spec.odom_topic, latest, _odometry(out, spec, stamp, pose))
            elif spec.poses_as == "tf":
                transforms.append(out.transform(stamp, spec.odom_frame, spec.base_frame, pose))
            if transforms:
                out.write("/tf", latest, out.store.types[spec.tf_msgtype](transforms=transforms))
        latest = -1
        frames = spec.frame_ids or [spec.laser_frame] * len(spec.ranges)
        increments = spec.angle_increments or [spec.angle_increment] * len(spec.ranges)
        for stamp, ranges, frame, increment in zip(spec.scan_stamps_ns, spec.ranges, frames, increments):
            latest = max(latest, int(stamp))
            out.write(spec.scan_topic, latest, _scan(out, spec, stamp, ranges, frame, increment))
    return path


T0_NS = 1_700_000_000 * 10**9  # stamps since 1970, as a robot's clock gives them
PERIOD_NS = 100_000_000  # 10 Hz scans


def simulated_episode() -> tuple:
    """A short episode of the default env with random actions: the sensor's poses, readings and angles."""
    env = ActiveMappingEnv()
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    poses, readings = [env.pose], [env.readings_m.copy()]
    for _ in range(24):
        env.step(int(rng.integers(3)))
        poses.append(env.pose)
        readings.append(env.readings_m.copy())
    sensor = env.config.sensor
    env.close()
    stamps = T0_NS + PERIOD_NS * np.arange(len(poses), dtype=np.int64)
    return np.array(poses), np.array(readings), env.angles_rad.copy(), sensor, stamps


def spec_of(episode, **changes) -> BagSpec:
    poses, readings, angles, sensor, stamps = episode
    fields = dict(
        scan_stamps_ns=list(stamps),
        ranges=list(readings),
        pose_stamps_ns=list(stamps),
        base_poses=poses,
        angle_min=float(angles[0]),
        angle_increment=float(angles[1] - angles[0]),
        range_min=sensor.z_min_m,
        range_max=sensor.z_max_m,
    )
    return BagSpec(**{**fields, **changes})


def direct_log(episode) -> LaserLog:
    """The episode's own readings and poses, fed straight to the mapper: the readings as a LaserScan
    holds them (float32), a reading at the sensor's maximum a max reading (inf), the bearings
    those of float32 ``angle_min`` and ``angle_increment``."""
    poses, readings, angles, sensor, stamps = episode
    ranges = readings.astype(np.float32).astype(np.float64)
    ranges[ranges >= np.float32(sensor.z_max_m)] = np.inf
    bearings = float(np.float32(angles[0])) + np.arange(angles.size) * float(np.float32(angles[1] - angles[0]))
    return LaserLog(ranges, poses, bearings, stamps * 1e-9, np.arange(len(poses)) + 1, "direct")
