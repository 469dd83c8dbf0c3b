"""Hypothesis settings of the stateful machines and the long property tests.

In CI (the default) every budget is small and the examples are derandomized: the same examples
every run, so a failure reproduces and the suite's time is bounded. For a long run, set
``EXACTMAP_FUZZ`` to a multiplier: the budgets grow by that factor and hypothesis draws at random
(its example database keeps what failed), e.g.::

    EXACTMAP_FUZZ=100 pytest -p no:randomly tests -k "fuzz or spinning"
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

__all__ = ["FUZZ_SCALE", "fuzz_settings"]


def _scale() -> int:
    text = os.environ.get("EXACTMAP_FUZZ", "")
    if not text:
        return 0
    if not text.isdigit() or int(text) < 1:
        raise ValueError(
            f"EXACTMAP_FUZZ must be a positive integer (a multiplier of the example budgets), got {text!r}"
        )
    return int(text)


#: The multiplier of a long run (0: CI).
FUZZ_SCALE = _scale()


def fuzz_settings(max_examples: int, stateful_step_count: int = 50) -> settings:
    """Settings with ``max_examples`` examples (and ``stateful_step_count`` rules per machine run) in CI,
    ``EXACTMAP_FUZZ`` times as many, drawn at random, in a long run."""
    long_run = FUZZ_SCALE > 0
    return settings(
        max_examples=max_examples * max(FUZZ_SCALE, 1),
        stateful_step_count=stateful_step_count * (2 if long_run else 1),
        derandomize=not long_run,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
        database=settings.default.database if long_run else None,
        print_blob=True,
    )
