"""Hostile CARMEN logs are refused without being read whole: a line of many megabytes, a scan of a
million readings, a beam count that no scanner has."""

from __future__ import annotations

import gzip
import tracemalloc

import pytest

from ism.logs.carmen import MAX_BEAMS, MAX_LINE_CHARS, read_carmen
from tests.ism.test_io import HEADER, flaser, write


@pytest.mark.parametrize("gz", [False, True])
def test_a_giant_line_is_refused_with_its_number_without_holding_it(tmp_path, gz):
    path = tmp_path / ("giant.log.gz" if gz else "giant.log")
    size = 12 * MAX_LINE_CHARS  # a 12 MB line with no newline, after two good scans
    opener = gzip.open if gz else open
    with opener(path, "wt") as fh:
        fh.write("".join(HEADER) + flaser([1.0] * 180) + flaser([2.0] * 180))
        fh.write("FLASER 180 " + "1.0 " * (size // 4))
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=rf"giant\.log(\.gz)?:5: line longer than {MAX_LINE_CHARS}"):
            read_carmen(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 6 * MAX_LINE_CHARS  # a few copies of the cut line at most, not the 12 MB line


def test_a_scan_of_a_million_readings_is_refused(tmp_path):
    wide = "FLASER 1000000 " + "1 " * 1_000_000 + "1 2 0.5 1 2 0.5 10 pippo 10\n"
    path = write(tmp_path / "wide.log", [*HEADER, flaser([1.0] * 180), wide])
    with pytest.raises(ValueError, match="wide.log:4: line longer than"):
        read_carmen(path)


def test_a_beam_count_no_scanner_has_is_refused(tmp_path):
    line = flaser([1.0] * 180).replace("FLASER 180", f"FLASER {MAX_BEAMS + 1}")
    path = write(tmp_path / "claims.log", [*HEADER, line])
    with pytest.raises(ValueError, match=f"claims.log:3: FLASER with {MAX_BEAMS + 1} beams, more than"):
        read_carmen(path)


def test_a_long_but_lawful_scan_still_reads(tmp_path):
    path = write(tmp_path / "hokuyo.log", [*HEADER, flaser([1.5] * 1081), flaser([2.5] * 1081)])
    log = read_carmen(path)
    assert log.ranges_m.shape == (2, 1081)
