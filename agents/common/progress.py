"""Progress on long runs: a tqdm bar on a terminal, one line per stage elsewhere.

A tqdm bar redraws itself with carriage returns; written to a file or a pipe (a CI log, ``>
run.log``) that is thousands of updates on one line. :func:`progress_bar` gives the bar when
stderr is a terminal and, elsewhere, :class:`StageLines`: one line when the stage starts and one
when it ends, with its count, time and the last status.
"""

from __future__ import annotations

import sys
import time
from typing import Any

from tqdm import tqdm

__all__ = ["StageLines", "progress_bar"]


class StageLines:
    """A progress bar's interface (``update``, ``set_postfix_str``, ``close``, ``n``) that prints one
    line to stderr when the stage starts and one when it is closed.

    :param total: the stage's size, or None.
    :param desc: what the stage is.
    :param unit: what it counts.
    :param initial: what was done before (a resumed run).
    """

    def __init__(self, total: int | None, desc: str, unit: str, initial: int = 0) -> None:
        self.total, self.desc, self.unit, self.n = total, desc, unit, initial
        self._start, self._postfix, self._closed = initial, "", False
        self._t0 = time.perf_counter()
        of = f" of {total}" if total is not None else ""
        done = f", {initial} done before" if initial else ""
        print(f"{desc}: {unit}s{of}{done} ...", file=sys.stderr, flush=True)

    def update(self, n: float = 1) -> None:
        self.n += int(n)

    def set_postfix_str(self, text: str = "", refresh: bool = True) -> None:
        self._postfix = text

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        of = f"/{self.total}" if self.total is not None else ""
        status = f"; {self._postfix}" if self._postfix else ""
        seconds = time.perf_counter() - self._t0
        print(f"{self.desc}: {self.n}{of} {self.unit}s in {seconds:.0f} s{status}", file=sys.stderr, flush=True)

    def __enter__(self) -> StageLines:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def progress_bar(
    total: int | None = None, desc: str = "", unit: str = "it", initial: int = 0, enabled: bool = True
) -> Any:
    """A tqdm bar on stderr when it is a terminal, :class:`StageLines` elsewhere, nothing (a
    disabled bar) without ``enabled``."""
    if not enabled:
        return tqdm(total=total, disable=True)
    if sys.stderr.isatty():
        return tqdm(total=total, initial=initial, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True)
    return StageLines(total, desc, unit, initial)
