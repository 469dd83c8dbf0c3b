"""Build occupancy maps from a CARMEN laser log or a ROS bag with one or more scan-update methods.

The command line of :mod:`agents.commands.map_log` (its docstring, and ``--help``, give the usage).
"""

from agents.commands.map_log import main

if __name__ == "__main__":
    raise SystemExit(main())
