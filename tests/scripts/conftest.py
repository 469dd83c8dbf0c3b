"""The library module of a script of scripts/ (``agents.commands.<name>``), so that tests call its
``main()`` in-process; the scripts themselves run end to end in a few tests (tests/scripts/test_help.py,
tests/scripts/test_interrupt.py)."""

from __future__ import annotations

import importlib
from types import ModuleType

import pytest


@pytest.fixture
def command_of():
    def load(name: str) -> ModuleType:
        return importlib.import_module(f"agents.commands.{name}")

    return load
