"""Compare exploration policies on the same seeded episodes: the main job of exactmap.

    python scripts/evaluate.py [--env exactmap/Explore-v0] [--agents random,frontier,infogain,ppo]
                               [--episodes 20] [--seed 0] [--out results/default]
                               [--map FILE | --map-dir DIR] [--pixel-m M] [--env-kwargs JSON]
                               [--ppo-model RUN_DIR] [--views-model RUN_DIR]

With no arguments it runs the default comparison (four agents, 20 episodes of Explore-v0, about
two minutes here) into ``results/default``. It writes ``episodes.csv`` (one row per agent and
episode), ``summary.csv`` and ``summary.md`` (mean and 95 % confidence interval per agent and
metric), ``entropy.png``, ``coverage.png``, ``final_maps.png`` and the curves of every episode
(``traces/``). Results are written as each episode finishes; rerunning an interrupted command
continues where it stopped. Agents: see ``agents.evaluation.runner.AGENTS``.

Your own maps: ``--map room.yaml`` (a ROS map_server file), ``--map plan.png --pixel-m 0.05`` (an
image and its scale), ``--map-dir DIR`` (a folder of images or of ROS YAML files); the run says
which loader read them.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import gymnasium as gym

import envs  # noqa: F401  (registers the ids)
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
from agents.evaluation.animation import episode_gifs
from agents.evaluation.report import write_report
from agents.evaluation.runner import EpisodesFailed, evaluate
from agents.registry import AGENTS, SHIPPED_PPO, SHIPPED_VIEWS
from envs.unwrapped import base_env


def agent_list(text: str) -> list[str]:
    names = [a.strip() for a in text.split(",") if a.strip()]
    bad = [a for a in names if a not in AGENTS]
    if not names or bad or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"--agents takes distinct names from {sorted(AGENTS)}, got {text!r}")
    return names


@interruptible("evaluate.py", "the finished episodes are kept")
def main(argv: list[str] | None = None) -> int:
    parser = ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
    parser.add_argument("--env", default="exactmap/Explore-v0", help="a registered env id")
    parser.add_argument(
        "--agents",
        type=agent_list,
        default="random,frontier,infogain,ppo",
        help=f"comma-separated names from {', '.join(AGENTS)}",
    )
    parser.add_argument("--episodes", type=positive_int, default=20, help="episodes per agent")
    parser.add_argument("--seed", type=int, default=0, help="episode i uses seed SEED + i")
    parser.add_argument("--out", type=output_folder, default=Path("results/default"), help="the results folder")
    parser.add_argument("--env-kwargs", type=json_object, default=None, help="JSON settings for gymnasium.make")
    parser.add_argument(
        "--ppo-model",
        type=input_folder,
        default=SHIPPED_PPO,
        help="a run folder of scripts/train.py, for the ppo agents",
    )
    parser.add_argument(
        "--views-model",
        type=input_folder,
        default=SHIPPED_VIEWS,
        help="a run folder of scripts/train.py --algo maskable-ppo, for ppo-views",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--gif",
        action="store_true",
        help="also write episode0_<agent>.gif: episode 0 of every agent replayed as an animation (belief, truth, path)",
    )
    parallel = parser.add_argument_group("parallel and distributed runs (README: Parallel and distributed evaluation)")
    parallel.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="local backend: worker processes (default: 1, every episode in this process); ray: the CPUs of the "
        "local Ray instance, or on a cluster the episodes at once (default: every CPU)",
    )
    parallel.add_argument(
        "--backend",
        default="local",
        choices=["local", "ray"],
        help="local: this machine's processes; ray: one Ray task per episode (pip install -e '.[ray]')",
    )
    parallel.add_argument(
        "--ray-address",
        default=None,
        help="with --backend ray: 'auto' or ray://HOST:PORT joins a running cluster (default: start a local "
        "Ray instance)",
    )
    add_map_arguments(parser)
    args = parser.parse_args(argv)
    if args.ray_address is not None and args.backend != "ray":
        parser.error("--ray-address needs --backend ray")
    try:
        kwargs = map_settings(args, args.env, args.env_kwargs)
    except ValueError as err:
        parser.error(str(err))
    command = "python scripts/evaluate.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    failed = None
    try:
        rows = evaluate(
            args.out,
            env_id=args.env,
            agents=args.agents,
            episodes=args.episodes,
            seed=args.seed,
            env_kwargs=kwargs,
            ppo_model=args.ppo_model,
            views_model=args.views_model,
            progress=not args.no_progress,
            command=command,
            log=say,
            workers=args.workers,
            backend=args.backend,
            ray_address=args.ray_address,
        )
    except EpisodesFailed as err:  # the others are written: report them, then list the failures and fail
        rows, failed = err.rows, err
    except (ValueError, TypeError, FileNotFoundError, gym.error.Error) as err:
        parser.error(str(err))
    budget = base_env(gym.make(args.env, **kwargs)).config.max_steps
    wanted = sorted(
        (r for r in rows if r["agent"] in args.agents and r["episode"] < args.episodes),
        key=lambda r: (args.agents.index(r["agent"]), r["episode"]),
    )
    paths = write_report(args.out, wanted, budget, title=f"{args.env}, {args.episodes} episodes, seed {args.seed}")
    print(paths["summary_md"].read_text())
    print(f"results in {args.out}/: " + ", ".join(p.name for p in paths.values()) + ", episodes.csv")
    if args.gif:
        gifs = episode_gifs(args.out, args.env, args.agents, kwargs, args.seed, args.ppo_model, args.views_model)
        print("animations: " + ", ".join(p.name for p in gifs))
    if failed is not None:
        say(str(failed))
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
