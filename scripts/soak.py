"""Soak every registered env: long runs that check the env's invariants at every step.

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
from pathlib import Path

import numba
import numpy as np
from tqdm import tqdm

import envs
from agents.cli.arguments import ArgumentParser, HelpFormatter, input_folder, output_file, positive_int
from agents.common.files import write_text_atomic
from agents.common.interrupt import interruptible
from agents.evaluation.soak import MODES, SoakResult, soak
from agents.registry import AGENTS
from envs.generators import rooms_map
from envs.loaders import save_image_map

FOLDER_ID = "exactmap/ExploreFolder-v0"


def id_list(text: str) -> list[str]:
    ids = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in ids if t not in envs.ENV_IDS]
    if not ids or bad:
        raise argparse.ArgumentTypeError(f"--ids takes names from {list(envs.ENV_IDS)}, got {text!r}")
    return ids


def mode_list(text: str) -> list[str]:
    modes = [t.strip() for t in text.split(",") if t.strip()]
    if not modes or any(m not in MODES for m in modes):
        raise argparse.ArgumentTypeError(f"--modes takes names from {MODES}, got {text!r}")
    return modes


def steps_for(text: str) -> tuple[str, int]:
    env_id, sep, n = text.partition("=")
    if not sep or env_id not in envs.ENV_IDS:
        raise argparse.ArgumentTypeError(f"--steps-for takes ID=N with ID from {list(envs.ENV_IDS)}, got {text!r}")
    return env_id, positive_int(n)


def generated_folder(path: Path, n: int = 8, seed: int = 0) -> Path:
    """``n`` generated rooms maps as images of 5 cm pixels (what ExploreFolder-v0 resamples to 10 cm)."""
    rng = np.random.default_rng(seed)
    for k in range(n):
        save_image_map(rooms_map(rng, shape=(128, 128), resolution_m=0.05), path / f"rooms_{k}.png")
    return path


def summarise(env_id: str, runs: list[SoakResult]) -> dict:
    """The report of one id: totals over its runs, and each run."""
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


@interruptible("soak.py", "the soak starts again")
def main(argv: list[str] | None = None) -> int:
    parser = ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument("--ids", type=id_list, default=list(envs.ENV_IDS), help="comma-separated ids")
    parser.add_argument("--steps", type=positive_int, default=100_000, help="steps of the random and vector runs")
    parser.add_argument(
        "--steps-for", type=steps_for, action="append", default=[], metavar="ID=N", help="steps for one id"
    )
    parser.add_argument(
        "--planner-steps", type=positive_int, default=None, help="steps of the planner run (None: a tenth of --steps)"
    )
    parser.add_argument("--modes", type=mode_list, default=list(MODES), help=f"comma-separated, from {MODES}")
    parser.add_argument("--num-envs", type=positive_int, default=16, help="slots of the vector env")
    parser.add_argument(
        "--threads", type=positive_int, default=None, help="numba threads of the vector env (None: numba's own count)"
    )
    parser.add_argument(
        "--agent", choices=sorted(set(AGENTS) - {"random", "ppo"}), default="frontier", help="the planner run's agent"
    )
    parser.add_argument("--seed", type=int, default=0, help="seeds the actions; episode i is reset with seed + i")
    parser.add_argument("--map-dir", type=input_folder, default=None, help=f"map folder for {FOLDER_ID}")
    parser.add_argument("--json", type=output_file, default=None, help="write the report here")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.threads is not None:
        try:
            numba.set_num_threads(args.threads)
        except ValueError as err:  # more than numba's pool
            parser.error(f"--threads {args.threads}: {err}")
    overrides = dict(args.steps_for)
    report: dict = {
        "command": "python scripts/soak.py " + shlex.join(sys.argv[1:] if argv is None else argv),
        "seed": args.seed,
        "num_envs": args.num_envs,
        "numba_threads": numba.get_num_threads(),
        "ids": {},
    }
    with tempfile.TemporaryDirectory(prefix="soak-maps-") as tmp:
        map_dir = args.map_dir
        if FOLDER_ID in args.ids and map_dir is None:
            map_dir = generated_folder(Path(tmp))
        for env_id in args.ids:
            steps = overrides.get(env_id, args.steps)
            kwargs = {"map_dir": str(map_dir)} if env_id == FOLDER_ID else {}
            runs = []
            for mode in args.modes:
                n = (args.planner_steps or max(1, steps // 10)) if mode == "planner" else steps
                with tqdm(total=n, desc=f"{env_id} {mode}", unit="step", disable=args.no_progress) as bar:
                    runs.append(
                        soak(
                            env_id,
                            mode,
                            n,
                            seed=args.seed,
                            num_envs=args.num_envs,
                            agent=args.agent,
                            env_kwargs=kwargs,
                            progress=bar.update,
                        )
                    )
            report["ids"][env_id] = summarise(env_id, runs)
            if args.json is not None:  # after every id, so an interrupted soak keeps what it finished
                args.json.parent.mkdir(parents=True, exist_ok=True)
                write_text_atomic(args.json, json.dumps(report, indent=2) + "\n")
    print(table(report))
    total = sum(e["violations"] for e in report["ids"].values())
    print(f"{total} violations" + (f"; report in {args.json}" if args.json else ""))
    for env_id, entry in report["ids"].items():
        for v in entry["first_violations"]:
            print(f"  {env_id}: {v}")
    return 1 if total else 0


if __name__ == "__main__":
    raise SystemExit(main())
