"""A ROS bag made from a CARMEN log maps as the log does by default: the bag's range_max, a
no-return code far beyond every return (as a bag of the Intel log states 81.83 m), is not taken
for the sensor's reach, and map_log.py says which z_max it used and why."""

from __future__ import annotations

import numpy as np
import pytest

from agents.maplog.config import MapLogConfig
from agents.maplog.mapping import map_log_files
from envs.env import ActiveMappingEnv
from ism.logs.logmap import read_log
from tests.ism.bagfiles import PERIOD_NS, T0_NS, BagSpec, write_bag

CODE = 81.83  # the Intel log's no-return reading


@pytest.fixture(scope="module")
def log_and_bag(tmp_path_factory):
    """An episode's 181-beam scans written as a CARMEN log (no return: CODE) and as a ROS 2 bag
    with the log's bearings and ``range_max`` = CODE, as a converter would write it."""
    folder = tmp_path_factory.mktemp("logbag")
    env = ActiveMappingEnv(sensor={"preset": "lidar", "n_rays": 181, "fov_rad": np.pi, "max_range_m": 6.0})
    env.reset(seed=2)
    rng = np.random.default_rng(2)
    poses, scans = [], []
    for _ in range(40):
        readings = np.where(env.readings_m >= 6.0, CODE, np.round(env.readings_m, 3))
        poses.append(np.array(env.pose))
        scans.append(readings)
        env.step(int(rng.integers(3)))
    lines = []
    for k, (pose, readings) in enumerate(zip(poses, scans, strict=True)):
        r = " ".join(f"{v:.3f}" for v in readings)
        x, y, th = pose
        pose_text = f"{x:.6f} {y:.6f} {th:.6f}"
        lines.append(f"FLASER 181 {r} {pose_text} {pose_text} {k * 0.1:.1f} test {k * 0.1:.1f}\n")
    log_path = folder / "drive.log"
    log_path.write_text("".join(lines))
    log = read_log(log_path, no_return_m=None)
    stamps = [T0_NS + PERIOD_NS * k for k in range(len(poses))]
    step = float(log.bearings_rad[1] - log.bearings_rad[0])
    ranges = [np.asarray(s, dtype=np.float64) for s in scans]
    first = float(log.bearings_rad[0])
    spec = BagSpec(stamps, ranges, stamps, log.poses, angle_min=first, angle_increment=step, range_min=0.1,
                   range_max=CODE)  # fmt: skip
    bag = write_bag(folder / "drive_bag", "sqlite3", spec)
    return log_path, bag, folder


def heldout(path, folder, name, capsys, **settings):
    config = MapLogConfig(path, methods=("exact",), out=folder / name, heldout_every=5, odom_topic="/odom"
                          if path.is_dir() else None, **settings)  # fmt: skip
    figures = map_log_files(config)
    return figures, capsys.readouterr().out


def test_a_bag_of_a_log_gives_the_logs_held_out_figures_by_default(log_and_bag, capsys):
    log_path, bag, folder = log_and_bag
    from_log, log_out = heldout(log_path, folder, "log", capsys)
    from_bag, bag_out = heldout(bag, folder, "bag", capsys)
    assert from_log["sensor"]["z_max_m"] == from_bag["sensor"]["z_max_m"] == 30.0
    assert "z_max 30 m (a log's default)" in log_out
    assert "z_max 30 m (a log's default: the bag's range_max 81.83 m lies beyond 1.5 times" in bag_out
    assert "grid " in bag_out.split("sensor:")[1].splitlines()[0]  # the grid's size, before any map
    a = from_log["models"]["exact"]["heldout_loglik_per_ray"]
    b = from_bag["models"]["exact"]["heldout_loglik_per_ray"]
    assert abs(a - b) < 0.02, (a, b)
    # The mechanism: the bag's range_max as z_max clears every no-return ray 82 m long, and scores otherwise.
    stated, out = heldout(bag, folder, "stated", capsys, max_range_m=CODE)
    assert "(--max-range-m)" in out
    assert abs(stated["models"]["exact"]["heldout_loglik_per_ray"] - a) > 0.02
