"""How many threads torch and numba may start in a process that shares the CPUs with others."""

from __future__ import annotations

import os
import sys

__all__ = ["limit_threads"]


def limit_threads(threads: int) -> None:
    """Let torch and numba use at most ``threads`` threads in this process.

    Workers that share the CPUs must not each start a pool as large as the machine: a small
    convolution is about 100x slower when one of torch's threads waits for a descheduled one
    (``agents.rl.training.default_torch_threads``). A worker that has not imported torch (a
    planner-only evaluation) does not import it here: ``OMP_NUM_THREADS``, which torch reads when it
    is first imported, carries the limit to a learned agent made later in the process.
    """
    import numba

    threads = max(1, int(threads))
    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)
    else:
        os.environ["OMP_NUM_THREADS"] = str(threads)
