"""Reading a training run's learning curve (``learning_curve.csv``): torch-free, for the reports."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

__all__ = ["read_learning_curve"]


def read_learning_curve(run_dir: str | Path) -> dict[str, np.ndarray]:
    """``learning_curve.csv`` of a run as arrays (``timesteps``, ``mean_return``, ``std_return``, ``mean_length``)."""
    with open(Path(run_dir) / "learning_curve.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {key: np.array([float(r[key]) for r in rows]) for key in rows[0]} if rows else {}
