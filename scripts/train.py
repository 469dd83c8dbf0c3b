"""Train a Stable-Baselines3 baseline on an exactmap env.

The command line of :mod:`agents.commands.train` (its docstring, and ``--help``, give the usage).
"""

from agents.commands.train import main

if __name__ == "__main__":
    raise SystemExit(main())
