"""Where the shared example data lives: one place for every script, test and README command.

``$EXACTMAP_DATA`` names a folder laid out as ``maps/dungeon/`` (the DungeonMaps floor plans) and
``data/carmen/{intel,aces}/`` (CARMEN laser logs). Unset, it is ``../shared`` beside the
repository, where the project's machines keep it; a user's clone has none, and the tests that
need it skip.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["DATA_ENV", "data_dir"]

#: The environment variable that points at the shared data.
DATA_ENV = "EXACTMAP_DATA"


def data_dir() -> Path:
    """``$EXACTMAP_DATA``, or ``../shared`` beside the repository."""
    return Path(os.environ.get(DATA_ENV) or Path(__file__).resolve().parents[2] / "shared")
