"""Decisions per second of the view env, the same seeded valid slots on whatever tree is on
``sys.path``: Explore-v0's generated rooms, and those mixed one in two with the DungeonMaps (the
mixed-source view agent's training env); the best of two rounds of DECISIONS decisions each,
printed as one JSON line. It uses only what the view env had before issue 25, so that two commits
compare back to back (docs: view-agent.md, "Where it stands")::

    git worktree add ../before cb5e09b
    (cd ../before && PYTHONPATH=. python ../main/docs/sweeps/view_speed.py "$EXACTMAP_DATA" 300)
    PYTHONPATH=. python docs/sweeps/view_speed.py "$EXACTMAP_DATA" 300
"""

import json
import sys
import time

import envs  # noqa: F401
import gymnasium as gym
import numpy as np

DATA = sys.argv[1]
DECISIONS = int(sys.argv[2])
MIX = {
    "base_id": "exactmap/ExploreFolder-v0",
    "map_dir": f"{DATA}/maps/dungeon",
    "map_dir_kwargs": {"pixel_m": 0.05, "resolution_m": 0.1, "threshold": 160.0},
}


def rate(kwargs):
    env = gym.make("exactmap/ExploreViews-v0", **kwargs)
    rng = np.random.default_rng(0)
    seed = 0
    env.reset(seed=seed)

    def step():
        nonlocal seed
        mask = env.unwrapped.action_masks()
        _, _, term, trunc, _ = env.step(int(rng.choice(np.flatnonzero(mask))))
        if term or trunc:
            seed += 1
            env.reset(seed=seed)

    step()  # compiles
    t0 = time.perf_counter()
    for _ in range(DECISIONS):
        step()
    return DECISIONS / (time.perf_counter() - t0)


out = {}
for name, kwargs in (("explore", {}), ("mixed", {"mix_with": MIX})):
    out[name] = max(rate(kwargs) for _ in range(2))
print(json.dumps({"tree": envs.__file__, **out}))
