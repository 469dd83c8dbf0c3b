"""The CARMEN reader on excerpts written from the format, and on the shared logs by path."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pytest

from envs.data import data_dir
from ism.logs.carmen import carmen_bearings, read_carmen

SHARED = data_dir() / "data" / "carmen"  # $EXACTMAP_DATA, or ../shared beside the repository


def flaser(ranges, pose=(1.0, 2.0, 0.5), t=10.0) -> str:
    r = " ".join(f"{v:g}" for v in ranges)
    x, y, th = pose
    return f"FLASER {len(ranges)} {r} {x} {y} {th} {x} {y} {th} {t} pippo {t}\n"


def write(path: Path, lines: list[str], gz: bool = False) -> Path:
    text = "".join(lines)
    if gz:
        with gzip.open(path, "wt") as f:
            f.write(text)
    else:
        path.write_text(text)
    return path


HEADER = ["# message formats defined: PARAM SYNC ODOM FLASER\n", "PARAM robot_use_laser on nohost 0\n"]


def test_bearings_follow_the_carmen_rules():
    b180, b181 = carmen_bearings(180), carmen_bearings(181)
    assert b180[0] == -math.pi / 2 and b180[-1] == pytest.approx(math.radians(89))
    assert b181[0] == -math.pi / 2 and b181[-1] == pytest.approx(math.pi / 2)
    assert np.diff(b180) == pytest.approx(np.full(179, math.radians(1)))
    assert carmen_bearings(360)[1] - carmen_bearings(360)[0] == pytest.approx(math.radians(0.5))
    with pytest.raises(ValueError, match="n_beams"):
        carmen_bearings(1)


@pytest.mark.parametrize("gz", [False, True])
def test_scans_poses_and_no_return_codes(tmp_path, gz):
    lines = [*HEADER, "ODOM 0 0 0 0 0 0 0.1 pippo 0.1\n", flaser([1.0, 81.83, 2.5, 0.3], t=5.0), "NEFF 30\n"]
    lines.append(flaser([4.0, 5.0, 49.9, 50.0], pose=(-1.0, 0.0, -3.0), t=4.5))  # time steps back: file order kept
    log = read_carmen(write(tmp_path / ("a.log.gz" if gz else "a.log"), lines, gz))
    assert len(log) == 2 and log.ranges_m.shape == (2, 4)
    np.testing.assert_array_equal(log.ranges_m[0], [1.0, np.inf, 2.5, 0.3])
    np.testing.assert_array_equal(log.ranges_m[1], [4.0, 5.0, 49.9, np.inf])
    np.testing.assert_array_equal(log.poses, [[1.0, 2.0, 0.5], [-1.0, 0.0, -3.0]])
    np.testing.assert_array_equal(log.times_s, [5.0, 4.5])
    np.testing.assert_array_equal(log.line_numbers, [4, 6])
    np.testing.assert_allclose(log.bearings_rad, -math.pi / 2 + np.arange(4) * math.pi / 4)
    kept = read_carmen(tmp_path / ("a.log.gz" if gz else "a.log"), no_return_m=None)
    assert kept.ranges_m[0, 1] == 81.83 and log.no_return_fraction == 0.25


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        ("FLASER\n", "beam count"),
        ("FLASER x 1 2\n", "beam count"),
        ("FLASER 4 1 2 3 0 0 0 0 0 0 1 pippo 1\n", "must have 15 fields, got 14"),
        ("FLASER 3 1 2 abc 0 0 0 0 0 0 1 pippo 1\n", "must be numbers"),
        ("FLASER 3 1 2 nan 0 0 0 0 0 0 1 pippo 1\n", "finite"),
        ("FLASER 3 1 -2 3 0 0 0 0 0 0 1 pippo 1\n", ">= 0"),
        (flaser([1.0, 2.0]), "2 beams, but earlier scans have 3"),
    ],
)
def test_malformed_lines_are_reported_with_their_line_number(tmp_path, bad, match):
    path = write(tmp_path / "m.log", [*HEADER, flaser([1.0, 2.0, 3.0]), bad])
    with pytest.raises(ValueError, match=match) as err:
        read_carmen(path)
    assert "m.log:4" in str(err.value)


def test_a_log_without_scans_or_a_missing_file_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="holds no FLASER scan"):
        read_carmen(write(tmp_path / "e.log", [*HEADER, "ODOM 0 0 0 0 0 0 0.1 pippo 0.1\n"]))
    with pytest.raises(ValueError, match="cannot read"):
        read_carmen(tmp_path / "missing.log")
    with pytest.raises(ValueError, match="no_return_m"):
        read_carmen(tmp_path / "e.log", no_return_m=-1.0)


@pytest.mark.data
def test_the_shared_logs_read_as_their_source_describes():
    if not SHARED.is_dir():
        pytest.skip(f"the CARMEN logs {SHARED} are absent (set EXACTMAP_DATA to the shared data folder)")
    intel = read_carmen(SHARED / "intel" / "intel.gfs.log")
    assert len(intel) == 910 and intel.ranges_m.shape[1] == 180
    assert np.isinf(intel.ranges_m).sum() == 4172  # the 81.83 m code, SOURCE.txt
    aces = read_carmen(SHARED / "aces" / "aces-corrected.log.gz")
    assert len(aces) == 440 and np.isinf(aces.ranges_m).sum() == 620  # the 50.00 m code
    assert aces.poses[:, 0].min() == pytest.approx(-21.06, abs=0.01)
