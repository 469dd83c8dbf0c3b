"""Soak every registered env: long runs that check the env's invariants at every step.

The command line of :mod:`agents.commands.soak` (its docstring, and ``--help``, give the usage).
"""

from agents.commands.soak import main

if __name__ == "__main__":
    raise SystemExit(main())
