"""Reproduce the experiments of Kaufman et al. (ACC 2016) and write a report beside the paper's figures.

The command line of :mod:`agents.commands.reproduce_paper` (its docstring, and ``--help``, give the usage).
"""

from agents.commands.reproduce_paper import main

if __name__ == "__main__":
    raise SystemExit(main())
