"""Atomic writes for everything the agents package saves: results, reports, models."""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

__all__ = ["write_atomic", "write_csv_atomic", "write_text_atomic"]


def write_atomic(path: str | Path, write: Callable[[Path], object]) -> Path:
    """``write(tmp)`` to a temporary file beside ``path``, then rename it over ``path``.

    The temporary name keeps the suffix (``name.tmp.png``), so writers that choose a format or
    append an extension from it (matplotlib, Pillow, numpy, SB3) behave as for ``path`` itself.
    A reader never sees a half-written file.
    """
    path = Path(path)
    tmp = path.with_name(f"{path.stem}.tmp{path.suffix}")
    write(tmp)
    os.replace(tmp, path)
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """``path.write_text(text)``, atomically."""
    return write_atomic(path, lambda tmp: tmp.write_text(text))


def _cell(value: Any) -> Any:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return f"{value:.6g}" if isinstance(value, float) else value


def write_csv_atomic(path: str | Path, fieldnames: list[str], rows: Iterable[dict[str, Any]]) -> Path:
    """A CSV of ``rows`` with these columns, atomically: floats to 6 significant digits, None and NaN empty."""

    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=fieldnames)
            writer.writeheader()
            for row in rows:
                writer.writerow({k: _cell(row.get(k)) for k in fieldnames})

    return write_atomic(path, write)
