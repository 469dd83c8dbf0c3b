"""Settings shared by the test suite."""

from __future__ import annotations

import os
from pathlib import Path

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
