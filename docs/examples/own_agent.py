"""An agent of your own in the harness: the same seeded episodes and metrics as every shipped agent."""

import numpy as np

from agents import Agent


class WallBouncer(Agent):
    """Drive straight; after a bump turn left or right at random (the agent's own seeded rng)."""

    def reset(self, seed=None):
        super().reset(seed)  # self.rng: reseeded with each episode's seed
        self.turns_left = 0

    def act(self, obs, info=None):
        if info is not None and info.get("collided"):
            self.turns_left = int(self.rng.integers(1, 6))
        if self.turns_left:
            self.turns_left -= 1
            return 1  # turn left
        return 0  # forward


if __name__ == "__main__":  # the harness imports this file for the agent; this part runs it
    from agents.evaluation.runner import evaluate

    mine = f"{__file__}:WallBouncer"  # or "package.module:WallBouncer" for an importable module
    rows = evaluate("results/own-agent", agents=[mine, "frontier"], episodes=6, progress=False, log=None)
    for label, name in (("WallBouncer", mine), ("frontier", "frontier")):
        auc = np.mean([r["entropy_auc"] for r in rows if r["agent"] == name])
        coverage = np.mean([r["coverage"] for r in rows if r["agent"] == name])
        print(f"{label:<12} entropy AUC {auc:.3f}  coverage {coverage:.3f}")
