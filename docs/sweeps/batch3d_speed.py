"""The native 3-D batch against one env in one run, as docs/voxels.md reports it: native batches
of exactmap/Explore3D-v0 of 1 (one env's step, on the serial kernel), 2, 4, 8 and 16 slots on one
and on two of numba's threads, under seeded random actions, with the benchmark's own timer
(agents.benchmark.steps), six passes interleaved, the best of each; then the machine's parallel
capacity for a kernel that only computes (no memory traffic), on the same threads::

    python docs/sweeps/batch3d_speed.py > docs/sweeps/batch3d_speed.md
"""

import math
import time

import envs  # noqa: F401  (registers the ids)
import gymnasium as gym
import numba
import numpy as np
from agents.benchmark.steps import _best_batch_seconds

ENV_ID, SIZES, THREADS = "exactmap/Explore3D-v0", (1, 2, 4, 8, 16), (1, 2)
batches = {n: gym.make_vec(ENV_ID, num_envs=n) for n in SIZES}
best = {(n, t): math.inf for n in SIZES for t in THREADS}
for _ in range(6):
    for t in THREADS:
        numba.set_num_threads(t)
        for n, venv in batches.items():
            steps = 320 // n
            best[n, t] = min(best[n, t], _best_batch_seconds(venv, steps, 1) / (steps * n))
one = best[1, 1]
header = (
    "| slots | env-steps/s, 1 thread | env-steps/s, 2 threads | 2 threads over 1 slot on 1 thread | 2 threads over 1 |"
)
print(header)
print("|---:|---:|---:|---:|---:|")
for n in SIZES:
    rates = f"{1 / best[n, 1]:.0f} | {1 / best[n, 2]:.0f}"
    print(f"| {n} | {rates} | {one / best[n, 2]:.2f}x | {best[n, 1] / best[n, 2]:.2f}x |")


@numba.njit(parallel=True)
def compute_only(n: int, k: int) -> np.ndarray:
    out = np.zeros(n)
    for i in numba.prange(n):
        s = 0.0
        for j in range(k):
            s += np.sqrt(j + i * 1.0)
        out[i] = s
    return out


compute_only(2, 10)
seconds = {}
for t in THREADS:
    numba.set_num_threads(t)
    seconds[t] = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        compute_only(16, 5_000_000)
        seconds[t] = min(seconds[t], time.perf_counter() - t0)
print()
print(f"A kernel that only computes, 16 iterations: 2 threads over 1: {seconds[1] / seconds[2]:.2f}x")
