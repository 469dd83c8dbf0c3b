"""Measure the core kernels, the envs, training, the planners and the start-up times in one run.

The command line of :mod:`agents.commands.benchmark` (its docstring, and ``--help``, give the usage).
"""

from agents.commands.benchmark import main

if __name__ == "__main__":
    raise SystemExit(main())
