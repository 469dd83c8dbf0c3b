"""Compare exploration policies on the same seeded episodes: the main job of exactmap.

Usage::

    python scripts/evaluate.py [--env ID] [--agents A,B,...] [--episodes N] [--seed S] [--out DIR]
                               [--map FILE | --map-dir DIR] [--pixel-m M] [--env-kwargs JSON]
                               [--ppo-model RUN_DIR] [--views-model RUN_DIR] [--compare-with DIR]

Every default is :class:`agents.evaluation.config.EvalConfig`'s (``--help`` shows them).

With no arguments it runs the default comparison (four agents, 20 episodes of Explore-v0, about
two minutes here) into ``results/default``. It writes ``episodes.csv`` (one row per agent and
episode), ``summary.csv`` and ``summary.md`` (mean and 95 % confidence interval per agent and
metric), ``entropy.png``, ``coverage.png``, ``final_maps.png`` and the curves of every episode
(``traces/``). Results are written as each episode finishes; rerunning an interrupted command
continues where it stopped. Agents: see ``agents.registry.AGENTS``.

Your own maps: ``--map room.yaml`` (a ROS map_server file), ``--map plan.png --pixel-m 0.05`` (an
image and its scale), ``--map-dir DIR`` (a folder of images or of ROS YAML files); the run says
which loader read them. Your own agent: ``--agents my_agent.py:MyAgent`` (:mod:`agents.registry`).

A protocol: ``--protocol exactmap-v1 [--split test|validation] [--sets generated,dungeon]
[--map-dir DIR]`` runs the protocol's map sets, each into ``OUT/<set>/``, and gathers their tables
in ``OUT/protocol.md`` (:mod:`agents.evaluation.protocol`).

Against published rows: ``--compare-with DIR`` adds the other agents' rows of a results folder of
the same settings to the tables, paired with this run's, without running them again
(:mod:`agents.evaluation.compare`); with ``--protocol``, ``DIR/<set>`` for each set, e.g.
``--compare-with docs/results/protocol-v1``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn, cast

from agents.cli.arguments import (
    ArgumentParser,
    HelpFormatter,
    add_map_arguments,
    input_folder,
    json_object,
    map_settings,
    output_folder,
    positive_int,
    say,
)
from agents.common.interrupt import interruptible
from agents.evaluation.config import BACKENDS, DEFAULT_AGENTS, EvalConfig
from agents.evaluation.protocol import PROTOCOLS, SPLITS
from agents.registry import (
    AGENTS,
    AGENTS3D_NAMES,
    OWN_AGENT_FORM,
    SHIPPED_PPO,
    TEAM_AGENTS,
    check_agent_names,
    is_agent_name,
)

__all__ = ["agent_list", "build_parser", "main", "run", "run_protocol"]


def agent_list(text: str) -> list[str]:
    names = [a.strip() for a in text.split(",") if a.strip()]
    known = (*TEAM_AGENTS, *AGENTS3D_NAMES)
    if names and len(set(names)) == len(names) and all(n in known or is_agent_name(n) for n in names):
        return names  # team or 3-D planners among them: the run checks that its env takes them
    try:
        return check_agent_names(names, "--agents")
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def robot_counts(text: str) -> list[int]:
    """``--robots``: one team size, or several distinct ones, comma-separated (``1,2,4``)."""
    try:
        counts = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        counts = []
    if not counts or any(c < 1 for c in counts) or len(set(counts)) != len(counts):
        raise argparse.ArgumentTypeError(f"--robots takes distinct team sizes of at least 1, K or 1,2,4; got {text!r}")
    return counts


def build_parser() -> ArgumentParser:
    """The parser of ``scripts/evaluate.py``; its defaults are :class:`EvalConfig`'s."""
    default = EvalConfig.default
    parser = ArgumentParser(description=(__doc__ or "").split("\n\n")[0], formatter_class=HelpFormatter)
    parser.add_argument("--env", default=default("env_id"), help="a registered env id")
    parser.add_argument(
        "--agents",
        type=agent_list,
        default=",".join(default("agents")),
        help=f"comma-separated names from {', '.join(AGENTS)}, or agents of your own as {OWN_AGENT_FORM} "
        "(an agents.Agent subclass, or a function act(obs, info) -> action)",
    )
    parser.add_argument("--episodes", type=positive_int, default=default("episodes"), help="episodes per agent")
    parser.add_argument("--seed", type=int, default=default("seed"), help="episode i uses seed SEED + i")
    parser.add_argument("--out", type=output_folder, default=default("out"), help="the results folder")
    parser.add_argument("--env-kwargs", type=json_object, default=None, help="JSON settings for gymnasium.make")
    parser.add_argument(
        "--ppo-model",
        type=input_folder,
        default=default("ppo_model"),
        help="a run folder of scripts/train.py, for the ppo agents (with a 3-D --env: a run on a 3-D id)",
    )
    parser.add_argument(
        "--views-model",
        type=input_folder,
        default=default("views_model"),
        help="a run folder of scripts/train.py --algo maskable-ppo, for ppo-views",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--compare-with",
        type=Path,
        default=None,
        metavar="DIR",
        help="a results folder of the same settings (e.g. docs/results/protocol-v1, with --protocol one folder per "
        "map set): its other agents' rows join the tables, paired with this run's, not run again",
    )
    parser.add_argument(
        "--robots",
        type=robot_counts,
        default=default("robots"),
        metavar="K",
        help=f"a team of K robots on one shared map with --env's settings (docs: teams.md); the agents are team "
        f"planners, {', '.join(TEAM_AGENTS)} (default: all of them), or single-robot agents (ppo, your own), one per "
        "robot. Several sizes (1,2,4): each into OUT/k<K>/, and OUT/teams.md compares them",
    )
    parser.add_argument(
        "--gif",
        action="store_true",
        help="also write episode0_<agent>.gif: episode 0 of every agent replayed as an animation (belief, truth, path; "
        "with --robots every robot, numbered)",
    )
    parallel = parser.add_argument_group("parallel and distributed runs (docs: parallel.md)")
    parallel.add_argument(
        "--workers",
        type=positive_int,
        default=default("workers"),
        help="local backend: worker processes (default: 1, every episode in this process); ray: the CPUs of the "
        "local Ray instance, or on a cluster the episodes at once (default: every CPU)",
    )
    parallel.add_argument(
        "--backend",
        default=default("backend"),
        choices=list(BACKENDS),
        help="local: this machine's processes; ray: one Ray task per episode (pip install -e '.[ray]')",
    )
    parallel.add_argument(
        "--ray-address",
        default=default("ray_address"),
        help="with --backend ray: 'auto' or ray://HOST:PORT joins a running cluster (default: start a local "
        "Ray instance)",
    )
    add_map_arguments(parser)
    protocol = parser.add_argument_group("a named protocol (docs: evaluation.md)")
    protocol.add_argument(
        "--protocol",
        choices=sorted(PROTOCOLS),
        default=None,
        help="run a versioned protocol's map sets (its envs, maps, splits, seeds and budgets; --env, --episodes, "
        "--seed, --env-kwargs and --map are its own), one results folder and table per set",
    )
    protocol.add_argument(
        "--split", choices=list(SPLITS), default="test", help="with --protocol: the tables' split, or validation"
    )
    protocol.add_argument(
        "--sets",
        default=None,
        help="with --protocol: comma-separated map sets to run (default: every set; 'folder' needs --map-dir)",
    )
    return parser


#: The flags a protocol fixes itself, with their parser defaults.
_PROTOCOL_FIXES = {"env": "--env", "episodes": "--episodes", "seed": "--seed", "env_kwargs": "--env-kwargs",
                   "map": "--map"}  # fmt: skip


def config_of(args: argparse.Namespace, parser: ArgumentParser, command: str, **fields: Any) -> EvalConfig:
    """The :class:`EvalConfig` of the parsed arguments that every run takes (agents, models,
    workers, backend) and of ``fields``; a refused value ends the command with its message."""
    try:
        return EvalConfig(
            agents=tuple(args.agents),
            ppo_model=args.ppo_model,
            views_model=args.views_model,
            command=command,
            workers=args.workers,
            backend=args.backend,
            ray_address=args.ray_address,
            **{"robots": None if args.robots is None else args.robots[0], **fields},
        )
    except (ValueError, TypeError) as err:
        parser.error(str(err))


def run_protocol(args: argparse.Namespace, parser: ArgumentParser, command: str) -> int:
    """``--protocol``: each map set evaluated by :func:`run` into ``OUT/<set>/``, then ``OUT/protocol.md``."""
    from agents.evaluation.protocol import write_protocol_report
    from envs.data import data_dir

    fixed = [flag for key, flag in _PROTOCOL_FIXES.items() if getattr(args, key) != parser.get_default(key)]
    if fixed:
        parser.error(f"--protocol {args.protocol} fixes {', '.join(fixed)} itself; drop them")
    protocol = PROTOCOLS[args.protocol]
    sets = [s.strip() for s in args.sets.split(",") if s.strip()] if args.sets is not None else None
    try:
        own = map_settings(args, "exactmap/ExploreFolder-v0", None) if args.map_dir is not None else {}
        own_folder = own.pop("map_dir", None)
        runs = protocol.runs(args.split, sets, own_folder, data_dir(), own)
    except ValueError as err:
        parser.error(str(err))
    done, status = [], 0
    for map_set, settings in runs:
        say(f"protocol {protocol.name}, {args.split} split, map set {map_set.name!r}: {map_set.about}")
        config = config_of(args, parser, command, out=args.out / map_set.name, **settings)
        compare = None if args.compare_with is None else args.compare_with / map_set.name
        status = max(
            status,
            run(config, gif=args.gif, progress=not args.no_progress, on_refusal=parser.error, compare_with=compare),
        )
        done.append((map_set, config.out))
    path = write_protocol_report(args.out, protocol, args.split, done, list(args.agents), command)
    print(f"protocol {protocol.name} ({args.split} split): {path}")
    return status


def run(
    config: EvalConfig,
    gif: bool = False,
    progress: bool = True,
    log: Callable[[str], None] | None = say,
    on_refusal: Callable[[str], NoReturn] | None = None,
    compare_with: Path | None = None,
) -> int:
    """Evaluate ``config``, write its report (and with ``gif`` the animations of episode 0), print the summary.

    :param compare_with: a results folder of the same settings whose other agents' rows join the
        report's tables (:mod:`agents.evaluation.compare`).

    :param on_refusal: called with the message of settings the evaluation refuses (``ValueError``,
        ``TypeError``, ``FileNotFoundError``, a Gymnasium error); None: they are raised.
    :return: 0, or 1 when some episodes failed (the others are reported, the failures listed on stderr).
    """
    # Deferred for start-up time: the harness loads the envs' kernels, the report matplotlib.
    import gymnasium as gym

    from agents.evaluation.report import write_report
    from agents.evaluation.runner import EpisodesFailed, evaluate
    from envs.unwrapped import base_env

    failed = None
    try:
        rows = evaluate(config, progress=progress, log=log)
    except EpisodesFailed as err:  # the others are written: report them, then list the failures and fail
        rows, failed = err.rows, err
    except (ValueError, TypeError, FileNotFoundError, gym.error.Error) as err:
        if on_refusal is None:
            raise
        on_refusal(str(err))
    kwargs = config.env_settings()
    agents, episodes = list(config.agents), config.episodes
    budget = base_env(gym.make(config.env_id, **kwargs)).config.max_steps
    wanted = sorted(
        (r for r in rows if r["agent"] in agents and r["episode"] < episodes),
        key=lambda r: (agents.index(r["agent"]), r["episode"]),
    )
    team = "" if config.robots is None else f", teams of {config.robots} robot{'s' * (config.robots > 1)} on one map"
    title = f"{config.env_id}{team}, {episodes} episodes, seed {config.seed}"
    note = ""
    if compare_with is not None:
        from agents.evaluation.compare import compared_rows

        try:
            theirs = compared_rows(compare_with, config.out, agents, episodes)
        except (ValueError, FileNotFoundError) as err:
            if on_refusal is None:
                raise
            on_refusal(str(err))
        names = list(dict.fromkeys(r["agent"] for r in theirs))
        if names:
            note = (
                f"The rows of {', '.join(names)} are those of `{compare_with}` (the same settings and "
                "episodes, not run again); the curves show the agents run here."
            )
        wanted = theirs + wanted
    paths = write_report(config.out, wanted, budget, title=title, note=note)
    print(paths["summary_md"].read_text())
    print(f"results in {config.out}/: " + ", ".join(p.name for p in paths.values()) + ", episodes.csv")
    if gif:
        from agents.evaluation.animation import episode_gifs  # deferred: a team's recorder loads PettingZoo

        gifs = episode_gifs(
            config.out, config.env_id, agents, kwargs, config.seed, config.ppo_model, config.views_model, config.robots
        )
        print("animations: " + ", ".join(p.name for p in gifs))
    if failed is not None:
        say(str(failed))
        return 1
    return 0


@interruptible("evaluate.py", "the finished episodes are kept")
def main(argv: list[str] | None = None) -> int:
    """``scripts/evaluate.py``: parse ``argv`` into an :class:`EvalConfig` and :func:`run` it."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.ray_address is not None and args.backend != "ray":
        parser.error("--ray-address needs --backend ray")
    command = "python scripts/evaluate.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    if args.protocol is not None:
        if args.robots is not None and len(args.robots) > 1:
            parser.error("--robots with several team sizes does not go with --protocol; run one size per protocol")
        return run_protocol(args, parser, command)
    if args.sets is not None or args.split != parser.get_default("split"):
        parser.error("--split and --sets apply to --protocol only")
    if args.env in ENV3D_IDS:
        return run_3d(args, parser, command)
    try:
        kwargs = map_settings(args, args.env, args.env_kwargs)
    except ValueError as err:
        parser.error(str(err))
    fields = {"env_id": args.env, "episodes": args.episodes, "seed": args.seed, "env_kwargs": kwargs}
    if args.robots is not None and len(args.robots) > 1:
        return run_team_sizes(args, parser, command, fields)
    config = config_of(args, parser, command, out=args.out, **fields)
    return run(
        config, gif=args.gif, progress=not args.no_progress, on_refusal=parser.error, compare_with=args.compare_with
    )


#: The 3-D ids (:data:`envs.registration.VARIANTS3D`), spelt here so that ``--help`` loads no env.
ENV3D_IDS = ("exactmap/Explore3D-v0", "exactmap/ExploreDrone-v0")


def run_3d(args: argparse.Namespace, parser: ArgumentParser, command: str) -> int:
    """``--env`` a 3-D id: :func:`agents.evaluation.explore3d.evaluate3d` on its agents (all of
    them by default), the report as for 2-D; the options of 2-D runs are refused."""
    from agents.evaluation.explore3d import AGENTS3D, default_agents3d, evaluate3d  # deferred: it loads the envs
    from agents.evaluation.report import write_report

    given = [flag for flag, on in (("--robots", args.robots is not None), ("--gif", args.gif),
             ("--compare-with", args.compare_with is not None), ("--map", args.map is not None),
             ("--map-dir", args.map_dir is not None), ("--backend ray", args.backend != "local"),
             ("--workers", args.workers not in (None, 1))) if on]  # fmt: skip
    if given:
        parser.error(f"{', '.join(given)} do(es) not go with the 3-D env {args.env} (docs: voxels.md)")
    agents = default_agents3d(args.env) if tuple(args.agents) == DEFAULT_AGENTS else tuple(args.agents)
    bad = [a for a in agents if a not in AGENTS3D]
    if bad:
        parser.error(f"--agents for the 3-D envs are {', '.join(AGENTS3D)}, got {', '.join(bad)}")
    try:
        # The 2-D default model is not a 3-D one: the 3-D ppo takes its own shipped model unless given one.
        ppo_model = None if Path(args.ppo_model).resolve() == Path(SHIPPED_PPO).resolve() else args.ppo_model
        rows = evaluate3d(args.out, args.env, agents, args.episodes, args.seed, args.env_kwargs,
                          progress=not args.no_progress, ppo_model=ppo_model)  # fmt: skip
    except (ValueError, TypeError) as err:
        parser.error(str(err))
    import gymnasium as gym

    budget = cast(Any, gym.make(args.env, **(args.env_kwargs or {})).unwrapped).config.max_steps
    wanted = [r for r in rows if r["agent"] in agents and r["episode"] < args.episodes]
    title = f"{args.env}, {args.episodes} episodes, seed {args.seed}"
    paths = write_report(args.out, wanted, budget, title=title, note=f"Command: `{command}`.")
    print(paths["summary_md"].read_text())
    print(f"results in {args.out}/: " + ", ".join(p.name for p in paths.values()) + ", episodes.csv")
    return 0


def run_team_sizes(args: argparse.Namespace, parser: ArgumentParser, command: str, fields: dict[str, Any]) -> int:
    """``--robots 1,2,4``: each team size evaluated by :func:`run` into ``OUT/k<size>/``, then
    ``OUT/teams.md`` (:func:`agents.evaluation.teams.write_team_report`)."""
    from agents.evaluation.runner import read_episodes
    from agents.evaluation.teams import write_team_report

    if args.compare_with is not None:
        parser.error("--compare-with takes one team size")
    configs = [config_of(args, parser, command, out=args.out / f"k{k}", robots=k, **fields) for k in args.robots]
    status, runs = 0, {}
    for k, config in zip(args.robots, configs, strict=True):
        say(f"teams of {k} robot(s): {config.out}")
        status = max(status, run(config, gif=args.gif, progress=not args.no_progress, on_refusal=parser.error))
        agents = list(config.agents)
        rows = read_episodes(config.out / "episodes.csv")
        runs[k] = [r for r in rows if r["agent"] in agents and r["episode"] < config.episodes]
    title = f"{args.env}, {args.episodes} episodes, seed {args.seed}"
    path = write_team_report(args.out, runs, list(configs[0].agents), title, command)
    print(f"team sizes {','.join(str(k) for k in args.robots)}: {path}")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
