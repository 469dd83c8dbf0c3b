"""Regenerate the figures and tables under docs/ that the README shows (a separate step on purpose).

Usage::

    python scripts/regenerate_docs.py
        [--only paper,logs,default,explore-v0,dungeon,lookahead,lookahead-sweep,protocol,protocol-mixed,teams,
               teams-dungeon,explore3d,views]
        [--workers N] [--dry-run]

The README's own commands write into ``results/``; this script is the one place that writes into
``docs/``. Each job runs the README's command into ``results/`` (so an interrupted job resumes:
evaluations keep their finished episodes), then copies what the README shows into ``docs/``
(the reports and pictures, not the per-step traces). The logs and the DungeonMaps are read from
``$EXACTMAP_DATA`` (:func:`envs.data.data_dir`). The evaluations take minutes to an hour here.
"""

from __future__ import annotations

import json
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

from agents.cli.arguments import ArgumentParser, HelpFormatter, positive_int, say
from agents.commands.evaluate import ENV3D_IDS
from agents.common.interrupt import interruptible
from agents.registry import TEAM_AGENTS

__all__ = ["ROOT", "build_parser", "copy_into_docs", "jobs", "main", "run"]

#: The repository's root (a checkout: the jobs run its scripts/ and write its docs/).
ROOT = Path(__file__).resolve().parents[2]
#: How the DungeonMaps' images are read (envs.registration's ExploreFolder-v0 settings).
DUNGEON_SPLIT = {"pixel_m": 0.05, "resolution_m": 0.1, "threshold": 160.0}
#: The lookahead settings of the sweep job (classes of docs/sweeps/lookahead.py).
SWEEP = ("Depth2Budget150", "Depth2Beam8Budget1200", "Depth3Budget1200", "Depth4Budget1600")


def jobs(data: Path) -> dict[str, list[tuple[list[str], dict[str, str]]]]:
    """Job -> its commands (the script and its arguments) and the files each copies into docs/
    (``{source in results/: target in docs/}``, a folder's report files when the source is a folder)."""
    intel = str(data / "data/carmen/intel/intel.gfs.log")
    aces = str(data / "data/carmen/aces/aces-corrected.log.gz")
    four = "exact,sequential,logodds,approx"
    logs = []
    for name, log in (("intel", intel), ("aces", aces)):
        stem = Path(log).name.split(".")[0]
        logs += [
            (["map_log.py", log, "--ism", four, "--heldout-every", "10", "--out", "results/logs",
              "--json", f"results/logs/{name}.json"], {f"results/logs/{name}.json": f"docs/logs/{name}.json"}),
            (["map_log.py", log, "--ism", "exact,logodds", "--out", "results/logs-pictures"],
             {f"results/logs-pictures/{stem}_side_by_side.png": f"docs/logs/{name}.png"}),
        ]  # fmt: skip
    everyone = "random,frontier,explore-lite,infogain,infogain-exact,ppo,ppo-unguarded"
    return {
        "paper": [(["reproduce_paper.py", "--out", "results/paper"], {"results/paper": "docs/paper"})],
        "logs": logs,
        "default": [(["evaluate.py", "--out", "results/default"], {"results/default": "docs/results/default"})],
        "explore-v0": [
            (["evaluate.py", "--agents", everyone, "--episodes", "50", "--out", "results/explore-v0"],
             {"results/explore-v0": "docs/results/explore-v0"}),
        ],
        "dungeon": [
            (["evaluate.py", "--env", "exactmap/ExploreFolder-v0", "--map-dir", str(data / "maps/dungeon"), "--agents",
              "random,frontier,explore-lite,infogain,ppo,ppo-unguarded", "--episodes", "50",
              "--out", "results/dungeon"],
             {"results/dungeon": "docs/results/dungeon"}),
        ],
        "lookahead": [  # the lookahead planner against the information-gain planner, on the validation seeds
            (["evaluate.py", "--agents", "infogain,lookahead", "--episodes", "50", "--seed", "20000", "--out",
              "results/lookahead-explore-v0"], {"results/lookahead-explore-v0": "docs/results/lookahead-explore-v0"}),
            (["evaluate.py", "--env", "exactmap/ExploreFolder-v0", "--map-dir", str(data / "maps/dungeon"), "--agents",
              "infogain,lookahead", "--episodes", "50", "--seed", "20000", "--out", "results/lookahead-dungeon"],
             {"results/lookahead-dungeon": "docs/results/lookahead-dungeon"}),
        ],
        "lookahead-sweep": [  # the lookahead planner at other depths and budgets, beside the lookahead job's rows
            (["evaluate.py", "--agents", ",".join(f"docs/sweeps/lookahead.py:{name}" for name in SWEEP),
              "--episodes", "50", "--seed", "20000", "--compare-with", "docs/results/lookahead-explore-v0",
              "--out", "results/lookahead-sweep"], {"results/lookahead-sweep": "docs/results/lookahead-sweep"}),
        ],
        "protocol": [  # the protocol's test tables, every shipped agent
            (["evaluate.py", "--protocol", "exactmap-v1", "--agents",
              "random,frontier,explore-lite,infogain,lookahead,ppo,ppo-views", "--out", "results/protocol-v1"],
             {f"results/protocol-v1/{name}": f"docs/results/protocol-v1/{name}"
              for name in ("generated", "dungeon", "protocol.md", "protocol.json")}),
        ],
        "protocol-mixed": [  # the models trained on mixed sources, beside the protocol job's rows
            (["evaluate.py", "--protocol", "exactmap-v1", "--agents", "ppo-mixed,ppo-views-mixed",
              "--compare-with", "docs/results/protocol-v1", "--out", "results/protocol-v1-mixed"],
             {f"results/protocol-v1-mixed/{name}": f"docs/results/protocol-v1-mixed/{name}"
              for name in ("generated", "dungeon", "protocol.md", "protocol.json")}),
        ],
        "teams": [  # every team planner, and the shipped PPO model one per robot, at 1, 2 and 4 robots on Explore-v0
            (["evaluate.py", "--robots", "1,2,4", "--agents", ",".join([*TEAM_AGENTS, "ppo"]), "--episodes", "50",
              "--out", "results/teams-explore-v0"],
             {f"results/teams-explore-v0/{name}": f"docs/results/teams-explore-v0/{name}"
              for name in ("k1", "k2", "k4", "teams.md")}),
            # the animation of four coordinated robots: the table's episode 0 (the same seed), replayed
            (["evaluate.py", "--robots", "4", "--agents", "infogain-coord", "--episodes", "1", "--gif", "--out",
              "results/teams-explore-v0-gif"],
             {"results/teams-explore-v0-gif/episode0_infogain-coord.gif":
              "docs/results/teams-explore-v0/k4/episode0_infogain-coord.gif"}),
        ],
        "teams-dungeon": [  # every team planner on the DungeonMaps' training plans (the issue's team goals)
            (["evaluate.py", "--env", "exactmap/ExploreFolder-v0", "--map-dir", str(data / "maps/dungeon"),
              "--env-kwargs", json.dumps({"map_dir_kwargs": {**DUNGEON_SPLIT, "files": [0, 80]}}),
              "--robots", "1,2,4", "--episodes", "50", "--seed", "20000",
              "--out", "results/teams-dungeon-validation"],
             {f"results/teams-dungeon-validation/{name}": f"docs/results/teams-dungeon-validation/{name}"
              for name in ("k1", "k2", "k4", "teams.md")}),
        ],
        "explore3d": [  # the 3-D agents on both 3-D ids' generated worlds (docs: voxels.md)
            (["evaluate.py", "--env", env_id, "--episodes", "50", "--out", f"results/{name}"],
             {f"results/{name}/{f}": f"docs/results/{name}/{f}" for f in
              ("summary.md", "summary.csv", "episodes.csv", "entropy.png", "coverage.png", "final_maps.png")})
            for env_id, name in (("exactmap/Explore3D-v0", "explore3d-v0"), ("exactmap/ExploreDrone-v0", "drone-v0"))
        ],
        "views": [  # the learned view agent against the planners, and an animation of every agent
            (["evaluate.py", "--agents", "frontier,infogain,ppo-views", "--episodes", "50", "--out",
              "results/views-explore-v0"], {"results/views-explore-v0": "docs/results/views-explore-v0"}),
            (["evaluate.py", "--env", "exactmap/ExploreFolder-v0", "--map-dir", str(data / "maps/dungeon"), "--agents",
              "frontier,infogain,ppo-views", "--episodes", "50", "--gif", "--out", "results/views-dungeon"],
             {"results/views-dungeon": "docs/results/views-dungeon"}),
        ],
    }  # fmt: skip


def copy_into_docs(source: Path, target: Path) -> None:
    """A file, or a folder's files without its ``traces/`` (the per-step curves stay in results/)."""
    if source.is_file():
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source, target)
        return
    target.mkdir(parents=True, exist_ok=True)
    for f in source.iterdir():
        if f.is_file():
            shutil.copy2(f, target / f.name)


def build_parser() -> ArgumentParser:
    """The parser of ``scripts/regenerate_docs.py``."""
    parser = ArgumentParser(description=(__doc__ or "").split("\n\n")[0], formatter_class=HelpFormatter)
    parser.add_argument(
        "--only",
        default=None,
        help=(
            "comma-separated jobs (paper, logs, default, explore-v0, dungeon, lookahead, lookahead-sweep, protocol, "
            "protocol-mixed, teams, teams-dungeon, explore3d, views)"
        ),
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        help="passed to every evaluate.py job: its episodes run in N local processes (the results do not depend on it)",
    )
    parser.add_argument("--dry-run", action="store_true", help="print the commands and copies, run nothing")
    return parser


def run(chosen: list[str] | None, workers: int = 1, dry_run: bool = False) -> None:
    """Run the jobs ``chosen`` (None: all) and copy what the README shows into docs/.

    :raises ValueError: for a name that is no job.
    """
    # Deferred for start-up time: the data folder's default comes with the envs package.
    from envs.data import data_dir

    table = jobs(data_dir())
    chosen = list(table) if chosen is None else chosen
    bad = [j for j in chosen if j not in table]
    if bad or not chosen:
        raise ValueError(f"--only takes names from {list(table)}, got {','.join(chosen)!r}")
    for job in chosen:
        for command, copies in table[job]:
            if command[0] == "evaluate.py" and workers > 1 and not set(command) & set(ENV3D_IDS):  # 3-D: one process
                command = [*command, "--workers", str(workers)]
            line = shlex.join(["python", f"scripts/{command[0]}", *command[1:]])
            say(f"[{job}] {line}")
            if not dry_run:
                subprocess.run([sys.executable, str(ROOT / "scripts" / command[0]), *command[1:]], cwd=ROOT, check=True)
            for source, target in copies.items():
                say(f"[{job}] copy {source} -> {target}")
                if not dry_run:
                    copy_into_docs(ROOT / source, ROOT / target)


@interruptible("regenerate_docs.py", "the scripts it runs keep what they finished")
def main(argv: list[str] | None = None) -> int:
    """``scripts/regenerate_docs.py``: parse ``argv`` and :func:`run` the jobs."""
    parser = build_parser()
    args = parser.parse_args(argv)
    chosen = None if args.only is None else [j.strip() for j in args.only.split(",") if j.strip()]
    try:
        run(chosen, args.workers, args.dry_run)
    except ValueError as err:
        parser.error(str(err))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
