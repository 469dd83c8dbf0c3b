"""How calibrated an episode's final belief is against the truth: a reliability diagram and the
expected calibration error (ECE), inside the env's region and outside it.

At the end of every episode :func:`agents.rollout.calibration_counts` bins the cells the belief has moved off
the prior by their predicted probability (ten bins of 0.1) and keeps, per bin, how many cells it
holds, how many of them are truly occupied and the sum of their predictions, for the region (the
reachable free cells and the obstacles bordering them, where the env's metrics are kept) and for
the rest of the map; the trace of the episode holds the counts (``calibration``). The report sums
them over an agent's episodes: :func:`expected_calibration_error` is the mean gap between the
mean prediction and the frequency of occupied cells, weighted by the bins' cells, and
:func:`plot_reliability` draws the frequency against the mean prediction of each bin.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agents.common.figures import save_figure, subplots

__all__ = ["calibration_markdown", "expected_calibration_error", "plot_reliability"]


def expected_calibration_error(counts: np.ndarray) -> float:
    """``sum_b n_b / N |mean prediction_b - occupied frequency_b|`` of one part's ``(3, bins)``
    counts (NaN when no cell moved off the prior)."""
    n, occupied, predicted = counts
    total = n.sum()
    if total == 0:
        return float("nan")
    used = n > 0
    return float(np.sum(np.abs(predicted[used] - occupied[used])) / total)


def calibration_markdown(counts_by_agent: dict[str, np.ndarray]) -> str:
    """The summary's calibration table: per agent, the ECE and the cells moved off the prior, in
    the region and outside it (the counts summed over its episodes)."""
    lines = [
        "**Calibration** of the final belief (cells moved off the prior, summed over the episodes): the "
        "expected calibration error over ten bins of the predicted probability, in the region and outside "
        "it (0 is calibrated; reliability.png draws the bins).",
        "",
        "| belief of | ECE, region | cells, region | ECE, outside | cells, outside |",
        "|---|---|---|---|---|",
    ]
    for agent, c in counts_by_agent.items():
        cells = [f"{_fmt(expected_calibration_error(c[k]))} | {int(c[k, 0].sum()):,}" for k in (0, 1)]
        lines.append(f"| {agent} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"


def _fmt(ece: float) -> str:
    return "-" if np.isnan(ece) else f"{ece:.4f}"


def plot_reliability(counts_by_agent: dict[str, np.ndarray], path: Path, title: str = "") -> Path:
    """``reliability.png``: per agent, each bin's frequency of occupied cells against its mean
    prediction, in the region (left) and outside it (right), the diagonal a calibrated belief's."""
    fig, axes = subplots(1, 2, figsize=(9.0, 4.4), sharey=True)
    for k, (ax, part) in enumerate(zip(axes, ("in the region", "outside the region"), strict=True)):
        ax.plot([0, 1], [0, 1], color="0.6", linestyle="--", linewidth=1, label="calibrated")
        for agent, c in counts_by_agent.items():
            n, occupied, predicted = c[k]
            used = n > 0
            if used.any():
                ece = expected_calibration_error(c[k])
                ax.plot(predicted[used] / n[used], occupied[used] / n[used], marker="o", markersize=3,
                        label=f"{agent} (ECE {ece:.3f})")  # fmt: skip
        if not any(c[k, 0].sum() for c in counts_by_agent.values()):
            ax.text(0.5, 0.5, "no cell here moved off the prior", ha="center", va="center", fontsize=9, color="0.4")
        ax.set_title(part)
        ax.set_xlabel("mean predicted P(occupied) in the bin")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    axes[0].set_ylabel("fraction of the bin's cells truly occupied")
    fig.suptitle(title or "reliability of the final belief", fontsize=10)
    fig.text(0.01, 0.01, "Cells the belief moved off the prior, in ten bins of the predicted probability, "
             "summed over each agent's episodes; the middle bins hold few cells, so their points scatter.",
             fontsize=7, color="0.3")  # fmt: skip
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    save_figure(fig, path, format="png", dpi=110)
    return path
