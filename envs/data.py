"""Where the example data lives: one place for every script, test and documented command.

``$EXACTMAP_DATA`` names a folder laid out as ``maps/dungeon/`` (the DungeonMaps floor plans) and
``data/carmen/{intel,aces}/`` (CARMEN laser logs). Unset, it is ``exactmap`` in the user's data
folder (``$XDG_DATA_HOME``, by default ``~/.local/share``), which works the same for a clone and an
installed wheel; nothing is downloaded, and the commands and tests that need the data say where
they looked and skip or stop when it is absent.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["DATA_ENV", "data_dir"]

#: The environment variable that points at the example data.
DATA_ENV = "EXACTMAP_DATA"


def data_dir() -> Path:
    """``$EXACTMAP_DATA``, or ``$XDG_DATA_HOME/exactmap`` (``~/.local/share/exactmap``)."""
    given = os.environ.get(DATA_ENV)
    if given:
        return Path(given)
    return Path(os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share") / "exactmap"
