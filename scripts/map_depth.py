"""Build voxel maps from recorded depth images (a TUM RGB-D sequence or an .npz) with one or more update methods.

The command line of :mod:`agents.commands.map_depth` (its docstring, and ``--help``, give the usage).
"""

from agents.commands.map_depth import main

if __name__ == "__main__":
    raise SystemExit(main())
