"""The command lines: each module parses a script's arguments into a library config and calls one
function (``scripts/X.py`` and the ``exactmap-*`` entry points run its ``main``).

Every module's top imports only argparse, the standard library and light modules
(:mod:`agents.cli.arguments`, :mod:`agents.registry`, :mod:`agents.common.interrupt`, the config
classes), so that ``--help`` answers without numba, scipy, envs or torch; the work's imports are
deferred into the function that runs it, for start-up time.
"""
