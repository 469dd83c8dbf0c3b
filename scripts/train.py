"""Train a Stable-Baselines3 baseline on an exactmap env.

    python scripts/train.py [--env exactmap/Explore-v0] [--algo ppo|dqn] [--steps 300000]
                            [--n-envs 8] [--seed 0] [--out runs/ppo] [--resume]
                            [--checkpoint-every 50000] [--eval-every 20000] [--eval-episodes 8]
                            [--env-kwargs JSON] [--tensorboard DIR] [--vec native|dummy]
                            [--torch-threads N]

Writes the run folder described in :mod:`agents.training` (config, checkpoints, evaluations,
learning curve, final model) and a plot of the learning curve. ``--resume`` continues an
interrupted run from its newest checkpoint. The model loads with ``agents.SB3Agent.load(out, env)``
and evaluates with ``scripts/evaluate.py --agents ppo --ppo-model OUT``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from agents.cli import json_object, positive_int
from agents.training import read_learning_curve, train


def plot_learning_curve(run_dir: Path) -> Path | None:
    """``learning_curve.png``: mean evaluation return against env steps, with one std shaded."""
    curve = read_learning_curve(run_dir) if (run_dir / "learning_curve.csv").is_file() else {}
    if not curve:
        return None
    t, mean, std = curve["timesteps"], curve["mean_return"], curve["std_return"]
    fig, ax = plt.subplots(figsize=(6, 3.5), constrained_layout=True)
    ax.plot(t, mean, marker="o", ms=3)
    ax.fill_between(t, mean - std, mean + std, alpha=0.25)
    ax.set_xlabel("env steps")
    ax.set_ylabel("evaluation return")
    ax.set_title(f"learning curve: {run_dir.name}")
    ax.grid(alpha=0.3)
    path = run_dir / "learning_curve.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="exactmap/Explore-v0", help="a registered env id")
    parser.add_argument("--algo", default="ppo", choices=["ppo", "dqn"])
    parser.add_argument("--steps", type=positive_int, default=300_000, help="total env steps")
    parser.add_argument("--n-envs", type=positive_int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/ppo"))
    parser.add_argument("--resume", action="store_true", help="continue from the newest checkpoint in --out")
    parser.add_argument("--checkpoint-every", type=positive_int, default=50_000)
    parser.add_argument("--eval-every", type=positive_int, default=20_000)
    parser.add_argument("--eval-episodes", type=positive_int, default=8)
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
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    command = "python scripts/train.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    try:
        model = train(
            args.out,
            env_id=args.env,
            algo=args.algo,
            total_steps=args.steps,
            n_envs=args.n_envs,
            seed=args.seed,
            env_kwargs=args.env_kwargs,
            checkpoint_every=args.checkpoint_every,
            eval_every=args.eval_every,
            eval_episodes=args.eval_episodes,
            resume=args.resume,
            tensorboard_log=args.tensorboard,
            progress=not args.no_progress,
            command=command,
            vec=args.vec,
            torch_threads=args.torch_threads,
        )
    except (ValueError, FileExistsError, FileNotFoundError) as err:
        parser.error(str(err))
    plot = plot_learning_curve(args.out)
    print(f"model: {model}")
    if plot is not None:
        print(f"learning curve: {plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
