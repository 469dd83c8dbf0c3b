"""Settings shared by the test suite."""

from __future__ import annotations

from hypothesis import HealthCheck, settings

# Kernels compile on first use; keep hypothesis deterministic and free of deadline flakes.
settings.register_profile(
    "exactmap", deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow], max_examples=150
)
settings.load_profile("exactmap")
