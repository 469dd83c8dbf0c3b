"""ROS bags (ism.logs.bags): bags written from a simulated episode of the env map exactly as its readings do.

The bags are written by ``tests/ism/bagfiles.py`` with rosbags' own writers, in ROS 1 and in
ROS 2 (sqlite3 and MCAP), from an episode whose poses and readings are known.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import sys

import numpy as np
import pytest

from ism.logs.bags import BagError, bag_topics, compose, interpolate_poses, is_bag, read_bag, yaw_from_quaternion
from ism.logs.carmen import LaserLog
from ism.logs.logmap import grid_for_log, log_sensor, map_log, read_log, sensor_for_log
from tests.ism.bagfiles import KINDS, direct_log, planar_inverse, simulated_episode, spec_of, write_bag
from tests.ism.test_io import flaser


def bag_path(tmp_path, kind: str, name: str = "episode"):
    return tmp_path / (f"{name}.bag" if kind == "ros1" else name)


@pytest.fixture(scope="module")
def episode():
    return simulated_episode()


def mapped(log: LaserLog, method: str) -> np.ndarray:
    sensor = log_sensor(log.bearings_rad, max_range_m=3.0)
    grid = grid_for_log(log, 0.05, sensor)
    map_log(log, method, grid, sensor)
    return grid.prob


@pytest.mark.parametrize("kind", KINDS)
def test_a_bag_maps_bit_for_bit_as_its_readings_fed_directly(tmp_path, episode, kind):
    path = write_bag(bag_path(tmp_path, kind), kind, spec_of(episode))
    log = read_bag(path, "/scan", odom_topic="/odom")
    direct = direct_log(episode)
    np.testing.assert_array_equal(log.ranges_m, direct.ranges_m)
    np.testing.assert_array_equal(log.poses, direct.poses)
    np.testing.assert_array_equal(log.bearings_rad, direct.bearings_rad)
    np.testing.assert_allclose(log.bearings_rad, episode[2], atol=1e-6)  # float32 angles in the message
    np.testing.assert_array_equal(log.line_numbers, np.arange(len(direct)) + 1)
    assert log.range_min_m == pytest.approx(0.1) and log.range_max_m == 3.0 and log.name == path.name
    assert np.isinf(log.ranges_m).any() and np.isfinite(log.ranges_m).any()
    for method in ("exact", "logodds"):
        np.testing.assert_array_equal(mapped(log, method), mapped(direct, method))


@pytest.mark.parametrize("kind", ["ros1", "mcap"])
def test_poses_from_a_tf_chain_with_the_laser_mounted_off_centre(tmp_path, episode, kind):
    """map -> odom -> base_link on /tf, base_link -> laser on /tf_static: the log holds the laser's poses."""
    poses = episode[0]
    mount = np.array([0.25, -0.1, 0.5 * math.pi])  # the laser sideways, ahead and right of the centre
    map_to_odom = np.array([1.5, -2.0, 0.3])
    # The episode's poses are the laser's; the bag gets the base's poses in odom that produce them.
    base_in_odom = compose(planar_inverse(map_to_odom), compose(poses, planar_inverse(mount)))
    spec = spec_of(episode, base_poses=base_in_odom, poses_as="tf", mount=tuple(mount), map_to_odom=tuple(map_to_odom))
    path = write_bag(bag_path(tmp_path, kind), kind, spec)
    log = read_bag(path, "/scan", base_frame="base_link")
    np.testing.assert_allclose(log.poses[:, :2], poses[:, :2], atol=1e-12)
    np.testing.assert_allclose(np.angle(np.exp(1j * (log.poses[:, 2] - poses[:, 2]))), 0.0, atol=1e-12)
    # In odom instead of map, the same chain less map -> odom.
    in_odom = read_bag(path, "/scan", base_frame="base_link", fixed_frame="odom")
    np.testing.assert_allclose(in_odom.poses[:, :2], compose(planar_inverse(map_to_odom), poses)[:, :2], atol=1e-12)
    # An odometry topic with the same mount gives the same laser poses.
    spec = spec_of(episode, base_poses=compose(poses, planar_inverse(mount)), mount=tuple(mount))
    odom = read_bag(write_bag(bag_path(tmp_path, kind, "odom"), kind, spec), "/scan", odom_topic="/odom")
    np.testing.assert_allclose(odom.poses[:, :2], poses[:, :2], atol=1e-12)


def test_poses_are_interpolated_at_the_scan_stamps_and_headings_on_the_circle(tmp_path, episode):
    """Odometry 30 ms before and 30 ms after each scan, symmetric about its pose: the scan gets its pose."""
    poses = episode[0].copy()
    poses[:, 2] = math.pi - 0.01  # just below +pi: the poses after go across the cut to -pi
    stamps = episode[4]
    step = np.array([0.02, -0.01, 0.03])
    before, after = poses - step, poses + step
    odom_stamps = np.ravel(np.column_stack([stamps - 30_000_000, stamps + 30_000_000]))
    odom_poses = np.stack([before, after], axis=1).reshape(-1, 3)
    odom_poses[:, 2] = np.angle(np.exp(1j * odom_poses[:, 2]))  # headings as ROS writes them, in [-pi, pi]
    assert np.any(odom_poses[:, 2] < 0)
    spec = spec_of(episode, pose_stamps_ns=list(odom_stamps), base_poses=odom_poses)
    log = read_bag(write_bag(tmp_path / "interp", "mcap", spec), odom_topic="/odom")
    np.testing.assert_allclose(log.poses[:, :2], poses[:, :2], atol=1e-12)
    np.testing.assert_allclose(log.poses[:, 2], poses[:, 2], atol=1e-12)


def test_interpolate_poses_goes_the_short_way_round_and_hits_stamps_exactly():
    times = np.array([0, 10, 20], dtype=np.int64)
    poses = np.array([[0.0, 0.0, math.pi - 0.1], [1.0, 2.0, -math.pi + 0.1], [3.0, 2.0, -1.0]])
    out, inside = interpolate_poses(times, poses, np.array([-1, 0, 5, 10, 15, 20, 21]))
    np.testing.assert_array_equal(inside, [False, True, True, True, True, True, False])
    assert np.isnan(out[0]).all() and np.isnan(out[-1]).all()
    np.testing.assert_array_equal(out[[1, 3, 5]], poses)
    np.testing.assert_allclose(out[2], [0.5, 1.0, math.pi])  # across the cut, not through 0
    np.testing.assert_allclose(out[4], [2.0, 2.0, 0.5 * (-math.pi + 0.1 - 1.0)])
    with pytest.raises(ValueError, match="strictly increasing"):
        interpolate_poses(times[::-1], poses, times)
    with pytest.raises(ValueError, match=r"poses \(n, 3\)"):
        interpolate_poses(times, poses[:2], times)


def test_yaw_from_quaternion_matches_rotations_about_any_axis():
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        x, y, z, w = q
        r00, r10 = 1 - 2 * (y * y + z * z), 2 * (x * y + w * z)  # the rotation matrix's first column
        assert yaw_from_quaternion(x, y, z, w) == pytest.approx(math.atan2(r10, r00), abs=1e-12)
        assert yaw_from_quaternion(2 * x, 2 * y, 2 * z, 2 * w) == pytest.approx(math.atan2(r10, r00), abs=1e-12)


def test_nan_inf_and_out_of_range_readings_are_max_readings(tmp_path, episode):
    readings = [r.copy() for r in episode[1]]
    readings[0][:8] = [np.nan, np.inf, -np.inf, 0.0, 0.05, 3.0, 7.5, 0.1]
    readings[0][8] = 2.5
    log = read_bag(write_bag(tmp_path / "odd", "sqlite3", spec_of(episode, ranges=readings)), odom_topic="/odom")
    assert np.isinf(log.ranges_m[0, :7]).all() and (log.ranges_m[0, :7] > 0).all()
    assert log.ranges_m[0, 7] == np.float32(0.1)  # range_min itself is a valid reading
    assert log.ranges_m[0, 8] == 2.5


def test_scans_outside_the_poses_are_skipped_with_a_warning(tmp_path, episode):
    stamps = episode[4]
    spec = spec_of(episode, pose_stamps_ns=list(stamps[2:-3]), base_poses=episode[0][2:-3])
    with pytest.warns(UserWarning, match="5 of 25 scans lie outside"):
        log = read_bag(write_bag(tmp_path / "part", "mcap", spec), odom_topic="/odom")
    assert len(log) == 20
    np.testing.assert_array_equal(log.line_numbers, np.arange(3, 23))
    np.testing.assert_array_equal(log.poses, episode[0][2:-3])


def test_is_bag_and_topics(tmp_path, episode):
    path = write_bag(tmp_path / "t.bag", "ros1", spec_of(episode))
    assert is_bag(path) and is_bag(tmp_path) and is_bag("x.mcap") and is_bag("x.db3") and not is_bag("x.log")
    assert bag_topics(path) == {
        "/odom": "nav_msgs/msg/Odometry",
        "/scan": "sensor_msgs/msg/LaserScan",
        "/tf_static": "tf2_msgs/msg/TFMessage",
    }


# ---------------------------------------------------------------- bad input


def test_a_missing_topic_lists_the_topics_that_exist(tmp_path, episode):
    path = write_bag(tmp_path / "b.bag", "ros1", spec_of(episode))
    with pytest.raises(BagError, match=r"scan_topic '/laser' is not a topic .* /odom \(nav_msgs/msg/Odometry\)"):
        read_bag(path, "/laser", odom_topic="/odom")
    with pytest.raises(BagError, match=r"odom_topic '/odometry' is not a topic .*/scan \(sensor_msgs/msg/LaserScan\)"):
        read_bag(path, "/scan", odom_topic="/odometry")
    with pytest.raises(BagError, match=r"scan_topic '/odom' must carry sensor_msgs/msg/LaserScan"):
        read_bag(path, "/odom", odom_topic="/odom")


def test_a_bag_without_poses_is_refused(tmp_path, episode):
    no_odom = spec_of(episode, poses_as=None, extra_topics={"/odom": "nav_msgs/msg/Odometry"})
    path = write_bag(tmp_path / "none.bag", "ros1", no_odom)
    with pytest.raises(BagError, match=r"odom_topic '/odom' holds no message"):
        read_bag(path, odom_topic="/odom")
    # The tf tree holds the laser's mount only: nothing moves the base.
    with pytest.raises(BagError, match=r"base_frame 'base_link' has no moving transform on /tf"):
        read_bag(path, base_frame="base_link")
    with pytest.raises(ValueError, match="exactly one of odom_topic .* and base_frame"):
        read_bag(path)
    with pytest.raises(ValueError, match="exactly one of odom_topic"):
        read_bag(path, odom_topic="/odom", base_frame="base_link")


def test_a_missing_laser_mount_names_the_frames(tmp_path, episode):
    path = write_bag(tmp_path / "m.bag", "ros1", spec_of(episode, mount=None))
    with pytest.raises(
        BagError, match=r"laser's mount .*: no chain of transforms from frame 'base_link' down to frame 'laser'"
    ):
        read_bag(path, odom_topic="/odom")
    # Naming the base as the laser's frame says the laser sits at the centre.
    log = read_bag(path, odom_topic="/odom", laser_frame="base_link")
    np.testing.assert_array_equal(log.poses, episode[0])


def test_a_laser_mounted_upside_down_is_refused(tmp_path, episode):
    spec = spec_of(episode, mount_quaternion=(1.0, 0.0, 0.0, 0.0))  # half a turn about x
    with pytest.raises(BagError, match="upside down"):
        read_bag(write_bag(tmp_path / "flip.bag", "ros1", spec), odom_topic="/odom")


def test_time_stamps_out_of_order_are_refused(tmp_path, episode):
    stamps = list(episode[4])
    stamps[5], stamps[6] = stamps[6], stamps[5]
    with pytest.raises(BagError, match=r"scan_topic '/scan', message 7: stamp .* is earlier than the scan before"):
        read_bag(write_bag(tmp_path / "s.bag", "ros1", spec_of(episode, scan_stamps_ns=stamps)), odom_topic="/odom")
    with pytest.raises(BagError, match=r"odom_topic '/odom': the stamp of message 7 .* must not go back"):
        read_bag(write_bag(tmp_path / "o.bag", "ros1", spec_of(episode, pose_stamps_ns=stamps)), odom_topic="/odom")


def test_scans_of_another_length_or_geometry_are_refused(tmp_path, episode):
    ranges = list(episode[1])
    ranges[4] = ranges[4][:-1]
    with pytest.raises(BagError, match=r"scan_topic '/scan', message 5: 89 ranges, but the first scan has 90"):
        read_bag(write_bag(tmp_path / "n", "sqlite3", spec_of(episode, ranges=ranges)), odom_topic="/odom")
    increments = [2 * math.pi / 90] * 12 + [2 * math.pi / 91] * 13
    with pytest.raises(
        BagError, match=r"message 13: angle_min, angle_increment, range_min, range_max are .* every scan"
    ):
        read_bag(
            write_bag(tmp_path / "a.bag", "ros1", spec_of(episode, angle_increments=increments)), odom_topic="/odom"
        )
    with pytest.raises(BagError, match=r"need 0 <= range_min < range_max"):
        read_bag(write_bag(tmp_path / "r", "mcap", spec_of(episode, range_min=5.0)), odom_topic="/odom")


def test_ros1_frames_with_a_slash_and_the_older_tf_message(tmp_path, episode):
    """ROS 1 bags often write "/base_link" and may carry tf/tfMessage: both read as tf2 would."""
    spec = spec_of(episode, poses_as="tf", tf_msgtype="tf/msg/tfMessage", base_frame="/base_link", laser_frame="/laser")
    log = read_bag(write_bag(tmp_path / "old.bag", "ros1", spec), base_frame="base_link")
    np.testing.assert_array_equal(log.poses, episode[0])


def test_a_scan_topic_from_two_lasers_is_refused(tmp_path, episode):
    frames = ["laser"] * 10 + ["laser_rear"] * 15
    with pytest.raises(BagError, match=r"message 11: frame_id 'laser_rear', but the first scan's is 'laser'"):
        read_bag(write_bag(tmp_path / "two.bag", "ros1", spec_of(episode, frame_ids=frames)), odom_topic="/odom")


@pytest.mark.parametrize("kind", KINDS)
def test_a_truncated_or_corrupt_bag_is_refused_naming_the_file(tmp_path, episode, kind):
    path = write_bag(bag_path(tmp_path, kind), kind, spec_of(episode))
    files = [path] if kind == "ros1" else [p for p in path.iterdir() if p.suffix in (".db3", ".mcap")]
    data = files[0].read_bytes()
    files[0].write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError, match=r"cannot read bag '.*'"):
        read_bag(path, odom_topic="/odom")
    files[0].write_bytes(b"\x00garbage" * 64)
    with pytest.raises(BagError, match=r"cannot read bag '.*'"):
        read_bag(path, odom_topic="/odom")


def test_a_path_that_is_no_bag_is_refused(tmp_path, episode):
    with pytest.raises(BagError, match="does not exist"):
        read_bag(tmp_path / "nowhere.bag", odom_topic="/odom")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(BagError, match="must be a ROS 1 .bag file, a ROS 2 bag folder"):
        read_bag(tmp_path / "notes.txt", odom_topic="/odom")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagError, match=r"cannot read bag .*metadata"):
        read_bag(empty, odom_topic="/odom")
    path = write_bag(tmp_path / "ok", "mcap", spec_of(episode))
    shutil.copy(next(path.glob("*.mcap")), tmp_path / "single.mcap")  # a ROS 2 storage file on its own reads too
    assert len(read_bag(tmp_path / "single.mcap", odom_topic="/odom")) == len(episode[0])


def test_read_log_tells_bags_from_carmen_logs_and_the_sensor_takes_the_bag_limits(tmp_path, episode):
    path = write_bag(tmp_path / "r2", "sqlite3", spec_of(episode))
    log = read_log(path, odom_topic="/odom", scan_topic=None, base_frame=None)
    np.testing.assert_array_equal(log.ranges_m, direct_log(episode).ranges_m)
    sensor = sensor_for_log(log)
    assert sensor.z_max_m == 3.0 and sensor.z_min_m == float(np.float32(0.1))
    assert sensor_for_log(log, max_range_m=2.0).z_max_m == 2.0
    carmen = tmp_path / "one.log"
    carmen.write_text(flaser([1.0, 2.0, 3.0]))
    assert sensor_for_log(read_log(carmen)).z_max_m == 30.0  # a CARMEN log states no limits
    with pytest.raises(ValueError, match="odom_topic, scan_topic apply to ROS bags only"):
        read_log(carmen, scan_topic="/scan", odom_topic="/odom")


def test_import_ism_does_not_load_rosbags():
    """The layering rule (ism imports numpy and numba): rosbags is imported inside ism.logs.bags' functions only."""
    code = (
        "import sys, ism, ism.logs.bags, ism.logs.logmap, envs; "
        "print(sorted(m for m in sys.modules if m.startswith('rosbags')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
