"""What the agents package and the scripts save through: the atomic writes of :mod:`ism.files`
(re-exported here) and a CSV writer built on them."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ism.files import write_atomic, write_text_atomic

__all__ = ["write_atomic", "write_csv_atomic", "write_text_atomic"]


def _cell(value: Any) -> Any:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return f"{value:.6g}" if isinstance(value, float) else value


def write_csv_atomic(path: str | Path, fieldnames: list[str], rows: Iterable[dict[str, Any]]) -> Path:
    """A CSV of ``rows`` with these columns, atomically: floats to 6 significant digits, None and NaN empty."""

    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=fieldnames)
            writer.writeheader()
            for row in rows:
                writer.writerow({k: _cell(row.get(k)) for k in fieldnames})

    return write_atomic(path, write)
