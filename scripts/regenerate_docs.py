"""Regenerate the figures and tables under docs/ that the README shows (a separate step on purpose).

The command line of :mod:`agents.commands.regenerate_docs` (its docstring, and ``--help``, give the usage).
"""

from agents.commands.regenerate_docs import main

if __name__ == "__main__":
    raise SystemExit(main())
