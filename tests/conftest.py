"""Settings shared by the test suite."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from envs.data import DATA_ENV

# Kernels compile on first use; keep hypothesis deterministic and free of deadline flakes.
settings.register_profile(
    "exactmap", deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow], max_examples=150
)
settings.load_profile("exactmap")

# The project's machines keep the example data (design.md: "Data in ../shared") beside the
# repository; the tests read it there by path unless $EXACTMAP_DATA says otherwise. A user's clone
# has neither, and the tests that need the data skip.
_SHARED = Path(__file__).resolve().parents[2] / "shared"
if not os.environ.get(DATA_ENV) and _SHARED.is_dir():
    os.environ[DATA_ENV] = str(_SHARED)

#: The fixtures that hand a test the example data (each skips its test when the data is absent).
DATA_FIXTURES = {"dungeon_dir", "regression_dir"}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark ``data`` every test that reads the example data through a data fixture, so that
    ``-m "not data"`` selects what a user's clone runs."""
    for item in items:
        if DATA_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.data)
