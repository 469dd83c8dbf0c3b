"""Measure the core kernels in one run: ns per ray-cell of every scan-update method, the plain
NumPy version of the exact update, brute-force enumeration against Proposition 1, the step
rate of the environments, and the planners (time per decision, candidate views per second).

    python scripts/benchmark.py [--json PATH] [--quick]

It also measures the native vector env (``gymnasium.make_vec``, 32 slots) against the single env,
profiles one batched step, times PPO training through the SB3 adapter over the batch and through
SB3's ``DummyVecEnv``, and the start-up times: every script's ``--help``, a planner-only evaluation
worker, ``import ism``, ``envs`` and ``agents`` (each in a fresh interpreter; :mod:`agents.benchmark`).

Figures are ratios measured in the same process on the same inputs; absolute times depend on
the machine. No test asserts on them.
"""

from __future__ import annotations

from agents.benchmark.config import BenchmarkConfig
from agents.cli.arguments import ArgumentParser, HelpFormatter, output_file
from agents.common.interrupt import interruptible

__all__ = ["build_parser", "main"]


def build_parser() -> ArgumentParser:
    """The parser of ``scripts/benchmark.py``; its defaults are :class:`BenchmarkConfig`'s."""
    default = BenchmarkConfig.default
    parser = ArgumentParser(description=(__doc__ or "").split("\n\n")[0], formatter_class=HelpFormatter)
    parser.add_argument(
        "--json", type=output_file, default=default("json_path"), help="also write the figures to this JSON file"
    )
    parser.add_argument("--quick", action="store_true", help="short timing rounds (for smoke tests)")
    parser.add_argument(
        "--parallel-only", action="store_true", help="only the parallel evaluation, Ray and parallel-capacity figures"
    )
    parser.add_argument(
        "--no-parallel", action="store_true", help="everything but the figures of --parallel-only (a shorter run)"
    )
    return parser


@interruptible("benchmark.py", "nothing is kept, the timings run again")
def main(argv: list[str] | None = None) -> int:
    """``scripts/benchmark.py``: parse ``argv`` into a :class:`BenchmarkConfig` and run the benchmark."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.parallel_only and args.no_parallel:
        parser.error("--parallel-only and --no-parallel exclude each other")
    config = BenchmarkConfig(
        json_path=args.json, quick=args.quick, parallel_only=args.parallel_only, no_parallel=args.no_parallel
    )
    # Deferred for start-up time: the benchmark loads numba, the envs, torch and SB3.
    from agents.benchmark.run import run_benchmark

    run_benchmark(config)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
