"""Fixtures of the env tests: the shared DungeonMaps folder, read by path."""

from __future__ import annotations

from pathlib import Path

import pytest

from envs.data import data_dir

DUNGEON = data_dir() / "maps" / "dungeon"  # $EXACTMAP_DATA, or ../shared beside the repository


@pytest.fixture(scope="session")
def dungeon_dir() -> Path:
    """``$EXACTMAP_DATA/maps/dungeon``; the test is skipped when it is absent (a user's clone has none)."""
    if not DUNGEON.is_dir():
        pytest.skip(f"the DungeonMaps folder {DUNGEON} is absent (set EXACTMAP_DATA to the shared data folder)")
    return DUNGEON
