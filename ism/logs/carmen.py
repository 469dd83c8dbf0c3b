"""Reading real laser logs: CARMEN ``FLASER`` messages (plain or gzip-compressed); ROS bags are
read into the same :class:`LaserLog` by :mod:`ism.logs.bags`.

A CARMEN log is one message per line. ``FLASER n r_1 .. r_n x y theta odom_x odom_y odom_theta
ipc_timestamp ipc_hostname logger_timestamp`` is a front laser scan: ``n`` ranges in metres and
the robot pose (in the GMapping-corrected logs, ``x y theta`` is the corrected pose). Every
other message (``ODOM``, ``PARAM``, ``NEFF``, comments) is skipped.

Bearings are not stored: CARMEN's front laser covers 180 deg, the first beam at the robot's
right, counter-clockwise. With ``n`` odd (181, 361) the beams run from -90 deg to +90 deg
inclusive, ``-pi/2 + i pi/(n-1)``; with ``n`` even (180, 360) they are ``-pi/2 + i pi/n``
(-90 deg to +89 deg for 180 beams), which gives the sharper map on the logs we checked.
"""

from __future__ import annotations

import gzip
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ism._checks import check_finite_scalar

__all__ = ["MAX_BEAMS", "MAX_LINE_CHARS", "LaserLog", "carmen_bearings", "read_carmen"]

_TRAILER = 9  # x y theta odom_x odom_y odom_theta ipc_timestamp ipc_hostname logger_timestamp
#: The longest line a log may have. A FLASER line of 1081 beams is about 8,000 characters; a
#: longer line is refused as soon as this much of it has been read, never held whole in memory.
MAX_LINE_CHARS = 1 << 20
#: The most beams a FLASER scan may have (real scanners have up to a few thousand).
MAX_BEAMS = 1 << 16


def carmen_bearings(n_beams: int) -> np.ndarray:
    """Beam bearings (radians, relative to the heading) of a CARMEN front laser with ``n_beams`` beams."""
    if isinstance(n_beams, bool) or not isinstance(n_beams, (int, np.integer)) or n_beams < 2:
        raise ValueError(f"n_beams must be an integer >= 2, got {n_beams!r}")
    step = math.pi / (n_beams - 1) if n_beams % 2 else math.pi / n_beams
    return -0.5 * math.pi + np.arange(n_beams) * step


@dataclass(frozen=True, eq=False)
class LaserLog:
    """The scans of a laser log.

    :param ranges_m: ``(n_scans, n_beams)`` readings; no-return codes are ``inf``.
    :param poses: ``(n_scans, 3)`` sensor poses ``(x_m, y_m, heading_rad)``.
    :param bearings_rad: ``(n_beams,)`` beam angles relative to the heading.
    :param times_s: ``(n_scans,)`` logger timestamps, in file order (not sorted).
    :param line_numbers: ``(n_scans,)`` the 1-based line of each scan in the file (in a ROS bag,
        :mod:`ism.logs.bags`, the scan's 1-based message number on its topic).
    :param name: the file's name.
    :param range_min_m: the scanner's shortest valid reading, where the log states it (a ROS
        ``LaserScan`` does; a CARMEN log does not: None).
    :param range_max_m: the scanner's longest valid reading, where the log states it.
    """

    ranges_m: np.ndarray
    poses: np.ndarray
    bearings_rad: np.ndarray
    times_s: np.ndarray
    line_numbers: np.ndarray
    name: str
    range_min_m: float | None = None
    range_max_m: float | None = None

    def __len__(self) -> int:
        return self.ranges_m.shape[0]

    @property
    def no_return_fraction(self) -> float:
        """Fraction of readings that are no-return codes."""
        return float(np.mean(np.isinf(self.ranges_m)))


def _open(path: Path):
    with open(path, "rb") as f:
        gz = f.read(2) == b"\x1f\x8b"
    return (
        gzip.open(path, "rt", encoding="ascii", errors="replace")
        if gz
        else open(path, encoding="ascii", errors="replace")
    )


def _bounded_lines(handle):
    """The lines of a text handle, each read at most ``MAX_LINE_CHARS + 1`` characters at a time: a
    longer line comes out cut at that length (the caller refuses it) instead of being read whole."""
    while True:
        line = handle.readline(MAX_LINE_CHARS + 1)
        if not line:
            return
        yield line


def read_carmen(path: str | os.PathLike, no_return_m: float | None = 50.0) -> LaserLog:
    """Read the ``FLASER`` scans of a CARMEN log (gzip-compressed or plain, told apart by content).

    :param path: the log file.
    :param no_return_m: readings at or above this are the scanner's no-return code and become
        ``inf`` (max readings). The default 50 m suits the SICK scanners of the Radish logs: the
        Intel log writes 81.83 m, the ACES log 50.00 m, and neither has a real return above
        49.91 m. None keeps every reading as it is.
    :raises ValueError: for a malformed ``FLASER`` line (with its line number), a line longer than
        :data:`MAX_LINE_CHARS`, more than :data:`MAX_BEAMS` beams, scans of different beam counts,
        or a file with no scan.
    """
    path = Path(path)
    if no_return_m is not None:
        no_return_m = check_finite_scalar(no_return_m, "no_return_m", positive=True)
    ranges, poses, times, lines = [], [], [], []
    n_beams: int | None = None
    try:
        handle = _open(path)
    except OSError as err:
        raise ValueError(f"cannot read laser log {str(path)!r}: {err}") from err
    with handle:
        try:
            for number, line in enumerate(_bounded_lines(handle), start=1):
                if len(line) > MAX_LINE_CHARS:
                    raise ValueError(
                        f"{path.name}:{number}: line longer than {MAX_LINE_CHARS} characters "
                        "(ism.logs.carmen.MAX_LINE_CHARS); not a CARMEN log"
                    )
                tokens = line.split()
                if not tokens or tokens[0] != "FLASER":
                    continue
                where = f"{path.name}:{number}"
                try:
                    n = int(tokens[1])
                except (IndexError, ValueError):
                    raise ValueError(f"{where}: FLASER must be followed by the beam count, got {line[:60]!r}") from None
                if n > MAX_BEAMS:
                    raise ValueError(
                        f"{where}: FLASER with {n} beams, more than the {MAX_BEAMS} allowed (ism.logs.carmen.MAX_BEAMS)"
                    )
                if n < 2 or len(tokens) != 2 + n + _TRAILER:
                    raise ValueError(
                        f"{where}: FLASER with {n} beams must have {2 + n + _TRAILER} fields, got {len(tokens)}"
                    )
                if n_beams is None:
                    n_beams = n
                elif n != n_beams:
                    raise ValueError(f"{where}: {n} beams, but earlier scans have {n_beams}")
                try:
                    values = np.array(tokens[2 : 2 + n + 3], dtype=np.float64)
                    t = float(tokens[-1])
                except ValueError:
                    raise ValueError(f"{where}: FLASER fields must be numbers") from None
                if not np.all(np.isfinite(values)) or not math.isfinite(t):
                    raise ValueError(f"{where}: FLASER fields must be finite numbers")
                if np.any(values[:n] < 0.0):
                    raise ValueError(f"{where}: ranges must be >= 0")
                ranges.append(values[:n])
                poses.append(values[n:])
                times.append(t)
                lines.append(number)
        except (OSError, EOFError, UnicodeDecodeError) as err:
            raise ValueError(f"cannot read laser log {str(path)!r}: {err}") from err
    if not ranges:
        raise ValueError(f"laser log {str(path)!r} holds no FLASER scan")
    assert n_beams is not None  # set by the first scan, and there is one
    r = np.vstack(ranges)
    if no_return_m is not None:
        r[r >= no_return_m] = np.inf
    return LaserLog(
        r, np.vstack(poses), carmen_bearings(n_beams), np.array(times), np.array(lines, dtype=np.int64), path.name
    )
