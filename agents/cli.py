"""Argument types shared by the command-line scripts (``scripts/train.py``, ``scripts/evaluate.py``)."""

from __future__ import annotations

import argparse
import json

__all__ = ["json_object", "positive_int"]


def positive_int(text: str) -> int:
    """An integer >= 1; underscores are allowed (``500_000``)."""
    try:
        value = int(text.replace("_", ""))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def json_object(text: str) -> dict:
    """A JSON object, e.g. the settings ``--env-kwargs '{"max_steps": 200}'`` passes to ``gymnasium.make``."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise argparse.ArgumentTypeError(f"must be a JSON object: {err}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object, got {text}")
    return value
