"""The settings of a benchmark run (:class:`BenchmarkConfig`, what :func:`agents.benchmark.run.run_benchmark`
takes). Light on purpose: ``scripts/benchmark.py``'s parser reads its defaults here."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from agents.common.configs import RunConfig, as_path

__all__ = ["BenchmarkConfig"]


@dataclass(frozen=True)
class BenchmarkConfig(RunConfig):
    """What the benchmark measures and where it writes (every default defined here once).

    :param json_path: also write the figures to this JSON file.
    :param quick: short timing rounds (for smoke tests).
    :param parallel_only: only the parallel evaluation, Ray and parallel-capacity figures.
    :param no_parallel: everything but the figures of ``parallel_only`` (a shorter run).
    """

    json_path: Path | None = None
    quick: bool = False
    parallel_only: bool = False
    no_parallel: bool = False

    WHAT = "benchmark setting(s)"

    def __post_init__(self) -> None:
        if self.json_path is not None:
            object.__setattr__(self, "json_path", as_path(self.json_path, "json_path"))
        for name in ("quick", "parallel_only", "no_parallel"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.parallel_only and self.no_parallel:
            raise ValueError("parallel_only and no_parallel exclude each other")
