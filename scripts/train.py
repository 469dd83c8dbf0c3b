"""Train a Stable-Baselines3 baseline on an exactmap env.

    python scripts/train.py [--env exactmap/Explore-v0] [--algo ppo|dqn] [--steps 300000]
                            [--n-envs 8] [--seed 0] [--out runs/ppo] [--resume]
                            [--checkpoint-every 50000] [--eval-every 20000] [--eval-episodes 8]
                            [--map FILE | --map-dir DIR] [--pixel-m M] [--env-kwargs JSON]
                            [--tensorboard DIR] [--vec native|dummy] [--torch-threads N]

Writes the run folder described in :mod:`agents.training` (config, checkpoints, evaluations,
learning curve, final model) and a plot of the learning curve. ``--resume`` continues an
interrupted run from its newest checkpoint (and says which); a total at or below what is trained
is refused. The model loads with ``agents.SB3Agent.load(out, env)`` and evaluates with
``scripts/evaluate.py --agents ppo --ppo-model OUT``. ``--map`` / ``--map-dir`` train on your own
maps (README: Use your own map).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import gymnasium as gym

from agents.cli import HelpFormatter, add_map_arguments, json_object, map_settings, positive_int, say
from agents.report import plot_learning_curve
from agents.training import train


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
    parser.add_argument("--env", default="exactmap/Explore-v0", help="a registered env id")
    parser.add_argument("--algo", default="ppo", choices=["ppo", "dqn"], help="the SB3 algorithm")
    parser.add_argument("--steps", type=positive_int, default=300_000, help="total env steps, over all envs")
    parser.add_argument("--n-envs", type=positive_int, default=8, help="envs stepped together")
    parser.add_argument("--seed", type=int, default=0, help="seeds the model and the envs (env i: SEED + i)")
    parser.add_argument("--out", type=Path, default=Path("runs/ppo"), help="the run folder")
    parser.add_argument("--resume", action="store_true", help="continue from the newest checkpoint in --out")
    parser.add_argument("--checkpoint-every", type=positive_int, default=50_000, help="env steps between checkpoints")
    parser.add_argument("--eval-every", type=positive_int, default=20_000, help="env steps between evaluations")
    parser.add_argument("--eval-episodes", type=positive_int, default=8, help="episodes per evaluation")
    parser.add_argument("--env-kwargs", type=json_object, default=None, help="JSON settings for gymnasium.make")
    parser.add_argument("--tensorboard", default=None, help="TensorBoard log folder (pip install tensorboard)")
    parser.add_argument(
        "--vec",
        default="native",
        choices=["native", "dummy"],
        help="native: the batched env (one numba call per step); dummy: SB3's DummyVecEnv of single envs",
    )
    parser.add_argument(
        "--torch-threads",
        type=positive_int,
        default=None,
        help="torch threads (default: the CPUs numba's pool workers leave free with --vec native, at least 1; "
        "all CPUs with --vec dummy)",
    )
    parser.add_argument("--no-progress", action="store_true", help="plain progress lines instead of a bar")
    add_map_arguments(parser)
    args = parser.parse_args(argv)
    try:
        env_kwargs = map_settings(args, args.env, args.env_kwargs)
    except ValueError as err:
        parser.error(str(err))
    command = "python scripts/train.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    try:
        model = train(
            args.out,
            env_id=args.env,
            algo=args.algo,
            total_steps=args.steps,
            n_envs=args.n_envs,
            seed=args.seed,
            env_kwargs=env_kwargs,
            checkpoint_every=args.checkpoint_every,
            eval_every=args.eval_every,
            eval_episodes=args.eval_episodes,
            resume=args.resume,
            tensorboard_log=args.tensorboard,
            progress=not args.no_progress,
            command=command,
            vec=args.vec,
            torch_threads=args.torch_threads,
            log=say,
        )
    except (ValueError, TypeError, FileExistsError, FileNotFoundError, gym.error.Error) as err:
        parser.error(str(err))
    plot = plot_learning_curve(args.out)
    print(f"model: {model}")
    if plot is not None:
        print(f"learning curve: {plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
