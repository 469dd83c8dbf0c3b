"""Fixtures of the env tests: the shared DungeonMaps folder, read by path."""

from __future__ import annotations

from pathlib import Path

import pytest

DUNGEON = Path(__file__).resolve().parents[3] / "shared" / "maps" / "dungeon"


@pytest.fixture(scope="session")
def dungeon_dir() -> Path:
    """../shared/maps/dungeon; the test is skipped when it is absent (a user's clone has no ../shared)."""
    if not DUNGEON.is_dir():
        pytest.skip(f"the DungeonMaps folder {DUNGEON} is absent (it lives in ../shared beside the repository)")
    return DUNGEON
