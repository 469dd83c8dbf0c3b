"""scripts/map_log.py maps a ROS bag in one command, as it maps a CARMEN log."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from ism import OccupancyGrid
from ism.logs.logmap import grid_for_log, map_log, sensor_for_log, split_scans
from tests.ism.bagfiles import direct_log, simulated_episode, spec_of, write_bag


@pytest.fixture(scope="module")
def episode():
    return simulated_episode()


def test_map_log_maps_a_ros2_bag_in_one_command(tmp_path, capsys, command_of, episode):
    path = write_bag(tmp_path / "episode", "mcap", spec_of(episode))
    out = tmp_path / "out"
    argv = [str(path), "--scan-topic", "/scan", "--odom-topic", "/odom", "--ism", "exact,logodds"]
    code = command_of("map_log").main([*argv, "--heldout-every", "5", "--out", str(out), "--json", str(out / "r.json")])
    assert code == 0
    data = json.loads((out / "r.json").read_text())
    assert data["sensor"]["z_max_m"] == 3.0  # the messages' range_max
    for method in ("exact", "logodds"):
        entry = data["models"][method]
        assert entry["n_scans_mapped"] == 20 and entry["n_scans_heldout"] == 5
        assert entry["heldout_loglik_per_ray"] > data["prior_heldout_loglik_per_ray"]
    assert "episode: 25 scans of 90 beams" in capsys.readouterr().out
    # The saved map is the map of the episode's own readings, with the same scans held out.
    direct = replace(direct_log(episode), range_min_m=float(np.float32(0.1)), range_max_m=3.0)
    sensor = sensor_for_log(direct)
    grid = grid_for_log(direct, 0.05, sensor)
    map_log(direct, "exact", grid, sensor, split_scans(len(direct), 5)[0])
    np.testing.assert_array_equal(OccupancyGrid.load(out / "episode_exact.npz").prob, grid.prob)


def test_map_log_names_the_missing_topic_and_lists_the_bag_topics(tmp_path, capsys, command_of, episode):
    path = write_bag(tmp_path / "b.bag", "ros1", spec_of(episode))
    with pytest.raises(SystemExit):
        command_of("map_log").main([str(path), "--odom-topic", "/wheel_odom", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert "odom_topic '/wheel_odom' is not a topic of the bag" in err and "/odom (nav_msgs/msg/Odometry)" in err
    with pytest.raises(SystemExit):
        command_of("map_log").main([str(path), "--out", str(tmp_path / "o")])
    assert "exactly one of odom_topic" in capsys.readouterr().err


def test_bag_options_with_a_carmen_log_are_refused(tmp_path, capsys, command_of):
    path = tmp_path / "one.log"
    path.write_text("FLASER 3 1.0 2.0 3.0 0 0 0 0 0 0 0 host 0\n")
    with pytest.raises(SystemExit):
        command_of("map_log").main([str(path), "--odom-topic", "/odom"])
    assert "odom_topic apply to ROS bags only" in capsys.readouterr().err


def test_a_bag_has_no_no_return_code_to_find(tmp_path, capsys, command_of, episode):
    """A robot standing still repeats its top reading in every scan, which in a CARMEN log marks the
    no-return code; a bag states range_max instead, so no code is looked for and no return is lost."""
    poses, readings = episode[0], episode[1]
    spec = spec_of(episode, ranges=[readings[0]] * len(readings), base_poses=np.repeat(poses[:1], len(poses), axis=0))
    path = write_bag(tmp_path / "still", "sqlite3", spec)
    out = tmp_path / "out"
    assert (
        command_of("map_log").main(
            [str(path), "--odom-topic", "/odom", "--out", str(out), "--json", str(out / "r.json")]
        )
        == 0
    )
    data = json.loads((out / "r.json").read_text())
    assert data["no_return_m"] is None and not data["no_return_found"]
    assert "(code none, the bag states range_max)" in capsys.readouterr().out
