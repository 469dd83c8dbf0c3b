"""Soak every registered env: long runs that check the env's invariants at every step.

Usage::

    python scripts/soak.py [--ids exactmap/Explore-v0,...] [--steps 100000] [--steps-for ID=N ...]
                           [--planner-steps N] [--modes random,planner,vector] [--num-envs 16] [--threads N]
                           [--agent frontier] [--seed 0] [--map-dir DIR] [--json soak.json]

For every id it runs the single env under random actions, the single env driven by a planner,
and the native vector env under random actions (``agents.evaluation.soak``), checking the belief, the
robot's pose, the info, the running sums and the per-episode reward ledger, and sampling the
resident memory. It prints a table and writes a JSON report (``steps``, ``violations`` with the
first few described, ``rss_start_mb``, ``rss_end_mb``, ``rss_growth_mb`` per id, and every run).
``exactmap/ExploreFolder-v0`` runs on ``--map-dir`` or, without it, on a temporary folder of
generated rooms maps. The exit status is 1 when any check failed.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agents.cli.arguments import ArgumentParser, HelpFormatter, input_folder, output_file, positive_int
from agents.common.configs import RunConfig, as_path, check_choice, check_positive
from agents.common.interrupt import interruptible
from agents.common.progress import progress_bar
from agents.registry import AGENTS

__all__ = ["FOLDER_ID", "SoakConfig", "build_parser", "generated_folder", "main", "run", "summarise", "table"]

FOLDER_ID = "exactmap/ExploreFolder-v0"


def _env_ids() -> tuple[str, ...]:
    # Deferred for start-up time: the registered ids load with the envs package (its kernels).
    import envs

    return tuple(envs.ENV_IDS)


def _modes() -> tuple[str, ...]:
    from agents.evaluation.soak import MODES  # deferred for start-up time (it loads the envs)

    return tuple(MODES)


def id_list(text: str) -> list[str]:
    ids = [t.strip() for t in text.split(",") if t.strip()]
    known = _env_ids()
    bad = [t for t in ids if t not in known]
    if not ids or bad:
        raise argparse.ArgumentTypeError(f"--ids takes names from {list(known)}, got {text!r}")
    return ids


def mode_list(text: str) -> list[str]:
    modes = [t.strip() for t in text.split(",") if t.strip()]
    known = _modes()
    if not modes or any(m not in known for m in modes):
        raise argparse.ArgumentTypeError(f"--modes takes names from {known}, got {text!r}")
    return modes


def steps_for(text: str) -> tuple[str, int]:
    env_id, sep, n = text.partition("=")
    known = _env_ids()
    if not sep or env_id not in known:
        raise argparse.ArgumentTypeError(f"--steps-for takes ID=N with ID from {list(known)}, got {text!r}")
    return env_id, positive_int(n)


#: The agents a planner run may use.
PLANNER_AGENTS = sorted(set(AGENTS) - {"random", "ppo"})


@dataclass(frozen=True)
class SoakConfig(RunConfig):
    """The settings of a soak (every default defined here once; ``scripts/soak.py`` shows them).

    :param ids: the env ids (None: every registered id).
    :param steps: steps of the random and vector runs.
    :param steps_for: steps for some ids, over ``steps``.
    :param planner_steps: steps of the planner run (None: a tenth of the id's steps).
    :param modes: the runs of each id (None: every mode of :data:`agents.evaluation.soak.MODES`).
    :param num_envs: slots of the vector env.
    :param threads: numba threads of the vector env (None: numba's own count).
    :param agent: the planner run's agent.
    :param seed: seeds the actions; episode ``i`` is reset with ``seed + i``.
    :param map_dir: the map folder of ``exactmap/ExploreFolder-v0`` (None: generated rooms maps).
    :param json_path: where the report is written (after every id).
    :param command: the command line, recorded in the report.
    """

    ids: tuple[str, ...] | None = None
    steps: int = 100_000
    steps_for: dict[str, int] = field(default_factory=dict)
    planner_steps: int | None = None
    modes: tuple[str, ...] | None = None
    num_envs: int = 16
    threads: int | None = None
    agent: str = "frontier"
    seed: int = 0
    map_dir: Path | None = None
    json_path: Path | None = None
    command: str | None = None

    WHAT = "soak setting(s)"

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: the normalised values are set once, here
        for name in ("ids", "modes"):
            value = getattr(self, name)
            if value is not None:
                if not isinstance(value, (list, tuple)) or not value:
                    raise ValueError(f"{name} must be a non-empty list of names or None, got {value!r}")
                set_(self, name, tuple(value))
        for name in ("map_dir", "json_path"):
            if getattr(self, name) is not None:
                set_(self, name, as_path(getattr(self, name), name))
        for name in ("steps", "num_envs"):
            check_positive(getattr(self, name), name)
        for name in ("planner_steps", "threads"):
            check_positive(getattr(self, name), name, optional=True)
        if not isinstance(self.steps_for, dict):
            raise TypeError(f"steps_for must be a dict of env id -> steps, got {type(self.steps_for).__name__}")
        set_(self, "steps_for", dict(self.steps_for))
        for env_id, steps in self.steps_for.items():
            check_positive(steps, f"steps_for[{env_id!r}]")
        check_choice(self.agent, "agent", PLANNER_AGENTS)


def build_parser() -> ArgumentParser:
    """The parser of ``scripts/soak.py``; its defaults are :class:`SoakConfig`'s."""
    default = SoakConfig.default
    parser = ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument(
        "--ids", type=id_list, default=default("ids"), help="comma-separated ids (None: every registered id)"
    )
    parser.add_argument(
        "--steps", type=positive_int, default=default("steps"), help="steps of the random and vector runs"
    )
    parser.add_argument(
        "--steps-for", type=steps_for, action="append", default=[], metavar="ID=N", help="steps for one id"
    )
    parser.add_argument(
        "--planner-steps",
        type=positive_int,
        default=default("planner_steps"),
        help="steps of the planner run (None: a tenth of --steps)",
    )
    parser.add_argument(
        "--modes",
        type=mode_list,
        default=default("modes"),
        help="comma-separated modes (None: every one of agents.evaluation.soak.MODES)",
    )
    parser.add_argument("--num-envs", type=positive_int, default=default("num_envs"), help="slots of the vector env")
    parser.add_argument(
        "--threads",
        type=positive_int,
        default=default("threads"),
        help="numba threads of the vector env (None: numba's own count)",
    )
    parser.add_argument("--agent", choices=PLANNER_AGENTS, default=default("agent"), help="the planner run's agent")
    parser.add_argument(
        "--seed", type=int, default=default("seed"), help="seeds the actions; episode i is reset with seed + i"
    )
    parser.add_argument("--map-dir", type=input_folder, default=default("map_dir"), help=f"map folder for {FOLDER_ID}")
    parser.add_argument("--json", type=output_file, default=default("json_path"), help="write the report here")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def generated_folder(path: Path, n: int = 8, seed: int = 0) -> Path:
    """``n`` generated rooms maps as images of 5 cm pixels (what ExploreFolder-v0 resamples to 10 cm)."""
    import numpy as np  # deferred for start-up time, as the envs below

    from envs.generators import rooms_map
    from envs.loaders import save_image_map

    rng = np.random.default_rng(seed)
    for k in range(n):
        save_image_map(rooms_map(rng, shape=(128, 128), resolution_m=0.05), path / f"rooms_{k}.png")
    return path


def summarise(env_id: str, runs: list[Any]) -> dict:
    """The report of one id: totals over its runs (:class:`agents.evaluation.soak.SoakResult`), and each run."""
    return {
        "steps": sum(r.steps for r in runs),
        "violations": sum(r.violations for r in runs),
        "first_violations": [f"{r.mode}: {v}" for r in runs for v in r.first_violations][:5],
        "rss_start_mb": runs[0].rss_start_mb,
        "rss_end_mb": runs[-1].rss_end_mb,
        # Each run's growth is measured from the end of its own warm-up; the id's is the largest.
        "rss_growth_mb": max(r.rss_growth_mb for r in runs),
        "runs": {r.mode: r.to_dict() for r in runs},
    }


def table(report: dict) -> str:
    lines = [
        "| id | mode | steps | episodes | violations | RSS start (MB) | RSS growth (MB) | steps/s |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for env_id, entry in report["ids"].items():
        for mode, r in entry["runs"].items():
            name = f"{mode} ({r['agent']})" if r["agent"] else mode
            lines.append(
                f"| `{env_id}` | {name} | {r['steps']} | {r['episodes']} | {r['violations']} | "
                f"{r['rss_start_mb']:.0f} | {r['rss_growth_mb']:+.1f} | {r['steps_per_s']:.0f} |"
            )
    return "\n".join(lines)


def run(config: SoakConfig, progress: bool = True) -> dict:
    """Soak every id of ``config``; print the table and the violations; return the report.

    :raises ValueError: for a ``threads`` count above numba's pool.
    """
    # Deferred for start-up time: the soak loads numba and the envs.
    import numba

    from agents.common.files import write_text_atomic
    from agents.evaluation.soak import MODES, soak

    if config.threads is not None:
        try:
            numba.set_num_threads(config.threads)
        except ValueError as err:  # more than numba's pool
            raise ValueError(f"--threads {config.threads}: {err}") from None
    ids = list(config.ids) if config.ids is not None else list(_env_ids())
    modes = list(config.modes) if config.modes is not None else list(MODES)
    report: dict = {
        "command": config.command,
        "seed": config.seed,
        "num_envs": config.num_envs,
        "numba_threads": numba.get_num_threads(),
        "ids": {},
    }
    with tempfile.TemporaryDirectory(prefix="soak-maps-") as tmp:
        map_dir = config.map_dir
        if FOLDER_ID in ids and map_dir is None:
            map_dir = generated_folder(Path(tmp))
        for env_id in ids:
            steps = config.steps_for.get(env_id, config.steps)
            kwargs = {"map_dir": str(map_dir)} if env_id == FOLDER_ID else {}
            runs = []
            for mode in modes:
                n = (config.planner_steps or max(1, steps // 10)) if mode == "planner" else steps
                with progress_bar(n, f"{env_id} {mode}", "step", enabled=progress) as bar:
                    runs.append(
                        soak(
                            env_id,
                            mode,
                            n,
                            seed=config.seed,
                            num_envs=config.num_envs,
                            agent=config.agent,
                            env_kwargs=kwargs,
                            progress=bar.update,
                        )
                    )
            report["ids"][env_id] = summarise(env_id, runs)
            if config.json_path is not None:  # after every id, so an interrupted soak keeps what it finished
                config.json_path.parent.mkdir(parents=True, exist_ok=True)
                write_text_atomic(config.json_path, json.dumps(report, indent=2) + "\n")
    print(table(report))
    total = sum(e["violations"] for e in report["ids"].values())
    print(f"{total} violations" + (f"; report in {config.json_path}" if config.json_path else ""))
    for env_id, entry in report["ids"].items():
        for v in entry["first_violations"]:
            print(f"  {env_id}: {v}")
    return report


@interruptible("soak.py", "the soak starts again")
def main(argv: list[str] | None = None) -> int:
    """``scripts/soak.py``: parse ``argv`` into a :class:`SoakConfig` and :func:`run` it; 1 when a check failed."""
    parser = build_parser()
    args = parser.parse_args(argv)
    config = SoakConfig(
        ids=None if args.ids is None else tuple(args.ids),
        steps=args.steps,
        steps_for=dict(args.steps_for),
        planner_steps=args.planner_steps,
        modes=None if args.modes is None else tuple(args.modes),
        num_envs=args.num_envs,
        threads=args.threads,
        agent=args.agent,
        seed=args.seed,
        map_dir=args.map_dir,
        json_path=args.json,
        command="python scripts/soak.py " + shlex.join(sys.argv[1:] if argv is None else argv),
    )
    try:
        report = run(config, progress=not args.no_progress)
    except ValueError as err:
        parser.error(str(err))
    return 1 if sum(e["violations"] for e in report["ids"].values()) else 0


if __name__ == "__main__":
    raise SystemExit(main())
