"""Fixtures shared by the agents tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.agents.parallel_cases import run_case


@pytest.fixture(scope="session")
def serial_case(tmp_path_factory) -> Path:
    """The results folder of :data:`tests.agents.parallel_cases.CASE` run in this process, the
    reference of every backend's test."""
    out = tmp_path_factory.mktemp("serial")
    run_case(out)
    return out
