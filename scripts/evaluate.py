"""Compare exploration policies on the same seeded episodes: the main job of exactmap.

The command line of :mod:`agents.commands.evaluate` (its docstring, and ``--help``, give the usage).
"""

from agents.commands.evaluate import main

if __name__ == "__main__":
    raise SystemExit(main())
