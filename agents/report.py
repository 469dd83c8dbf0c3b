"""Summaries and plots of an evaluation folder written by :func:`agents.evaluation.evaluate`.

- ``summary.csv``: per agent and metric the mean, the 95 % confidence interval of the mean
  (Student's t over episodes), the episode count; T90 is averaged over the episodes that reached
  90 % coverage, and ``reached_90`` says how many did.
- ``summary.md``: the same as a Markdown table (mean +- CI half-width), the best mean of each
  metric in bold (for T90 only among the agents that reached 90 % coverage most often), and a
  paired comparison of the entropy AUC (wins and a one-sided Wilcoxon test per pair of agents).
- ``entropy.png``: mean region entropy (fraction of the prior) against steps, with the 95 % band.
- ``coverage.png``: mean coverage against path length.
- ``final_maps.png``: the final belief of episode 0 of every agent, side by side.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from PIL import Image
from scipy import stats

from agents.files import write_atomic, write_csv_atomic, write_text_atomic

__all__ = ["METRICS", "summarize", "write_report"]

#: Metric -> (label, lower is better).
METRICS: dict[str, tuple[str, bool]] = {
    "final_entropy_bits": ("final entropy (bits)", True),
    "entropy_auc": ("entropy AUC", True),
    "coverage": ("coverage", False),
    "t90_steps": ("T90 (steps)", True),
    "t90_path_m": ("T90 path (m)", True),
    "brier": ("Brier", True),
    "log_loss_bits": ("log-loss (bits)", True),
    "collisions": ("collisions", True),
    "path_length_m": ("path (m)", True),
    "decision_ms": ("ms per step", True),
}


def mean_ci(values: list[float], level: float = 0.95) -> tuple[float, float, float, int]:
    """``(mean, low, high, n)``: Student's t interval of the mean; NaN bounds for fewer than 2 values."""
    x = np.asarray([v for v in values if v is not None and not math.isnan(v)], dtype=np.float64)
    n = int(x.size)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    m = float(x.mean())
    if n < 2:
        return m, math.nan, math.nan, n
    half = float(stats.t.ppf(0.5 + level / 2.0, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return m, m - half, m + half, n


def summarize(rows: list[dict[str, Any]], agents: list[str] | None = None) -> list[dict[str, Any]]:
    """One record per agent and metric: ``agent, metric, mean, ci95_low, ci95_high, n``."""
    names = agents or list(dict.fromkeys(r["agent"] for r in rows))
    out = []
    for name in names:
        mine = [r for r in rows if r["agent"] == name]
        if not mine:
            continue
        for metric in METRICS:
            m, lo, hi, n = mean_ci([r[metric] for r in mine])
            out.append({"agent": name, "metric": metric, "mean": m, "ci95_low": lo, "ci95_high": hi, "n": n})
        out.append(
            {
                "agent": name,
                "metric": "reached_90",
                "mean": float(sum(r["t90_steps"] is not None for r in mine)),
                "ci95_low": math.nan,
                "ci95_high": math.nan,
                "n": len(mine),
            }
        )
    return out


def _fmt(x: float, digits: int = 3) -> str:
    if x is None or math.isnan(x):
        return "-"
    if abs(x) >= 100:
        return f"{x:.0f}"
    return f"{x:.{digits}g}"


def markdown_table(summary: list[dict[str, Any]]) -> str:
    """Agents as rows, metrics as columns, ``mean +- half-width``; the best mean of each metric in bold."""
    agents = list(dict.fromkeys(s["agent"] for s in summary))
    cell = {(s["agent"], s["metric"]): s for s in summary}
    header = ["agent", "episodes"] + [METRICS[m][0] for m in METRICS] + ["reached 90 %"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    best = {}
    most = max(cell[(a, "reached_90")]["mean"] for a in agents)

    def ranked(a: str, metric: str) -> bool:
        # T90 is averaged over the episodes that reached 90 %: compare only agents that reached it most often.
        if metric in ("decision_ms", "path_length_m"):
            return False
        return not metric.startswith("t90") or cell[(a, "reached_90")]["mean"] == most

    for metric, (_, lower) in METRICS.items():
        means = [cell[(a, metric)]["mean"] for a in agents if ranked(a, metric)]
        means = [m for m in means if not math.isnan(m)]
        best[metric] = (min(means) if lower else max(means)) if means else None
    for a in agents:
        n = cell[(a, "reached_90")]["n"]
        parts = [a, str(n)]
        for metric in METRICS:
            s = cell[(a, metric)]
            text = _fmt(s["mean"])
            if not math.isnan(s["ci95_high"]):
                text += " ± " + _fmt(0.5 * (s["ci95_high"] - s["ci95_low"]), 2)
            if ranked(a, metric) and best[metric] is not None and s["mean"] == best[metric]:
                text = f"**{text}**"
            parts.append(text)
        parts.append(f"{int(cell[(a, 'reached_90')]['mean'])}/{n}")
        lines.append("| " + " | ".join(parts) + " |")
    return "\n".join(lines) + "\n"


def paired_table(rows: list[dict[str, Any]], metric: str = "entropy_auc") -> str:
    """Row agent against column agent on the same episodes: how often its ``metric`` was better
    (lower), and the one-sided Wilcoxon signed-rank p-value of "row is better"."""
    agents = list(dict.fromkeys(r["agent"] for r in rows))
    by = {(r["agent"], r["episode"]): r[metric] for r in rows if r[metric] is not None}
    lines = ["| better than → | " + " | ".join(agents) + " |", "|---|" + "---|" * len(agents)]
    for a in agents:
        parts = [a]
        for b in agents:
            pairs = [(by[(a, e)], by[(b, e)]) for (x, e) in by if x == a and (b, e) in by]
            if a == b or not pairs:
                parts.append("")
                continue
            d = np.array([y - x for x, y in pairs])
            wins = int(np.sum(d > 0))
            p = stats.wilcoxon(d, alternative="greater").pvalue if np.any(d != 0) and len(d) > 1 else math.nan
            parts.append(f"{wins}/{len(d)} (p {p:.1g})" if not math.isnan(p) else f"{wins}/{len(d)}")
        lines.append("| " + " | ".join(parts) + " |")
    return "\n".join(lines) + "\n"


def _save_figure(fig: plt.Figure, path: Path) -> None:
    write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)


def _curves(out: Path, rows: list[dict[str, Any]], agent: str, budget: int) -> tuple[np.ndarray, list]:
    """Entropy fraction per step (held to the budget) of every episode, and (path, coverage) pairs."""
    fracs, cov_paths = [], []
    for r in rows:
        if r["agent"] != agent:
            continue
        path = out / "traces" / agent / f"{r['episode']}.npz"
        if not path.is_file():
            continue
        with np.load(path, allow_pickle=False) as t:
            h = t["region_entropy_bits"] / max(float(t["prior_entropy_bits"]), 1e-300)
            held = np.concatenate([h, np.full(max(budget + 1 - h.size, 0), h[-1])])[: budget + 1]
            fracs.append(held)
            cov_paths.append((t["path_length_m"].copy(), t["coverage"].copy()))
    return (np.array(fracs) if fracs else np.zeros((0, budget + 1))), cov_paths


def write_report(out: str | Path, rows: list[dict[str, Any]], budget: int, title: str = "") -> dict[str, Path]:
    """Write the summary files and plots of the module docstring into ``out``; return their paths."""
    run = Path(out)
    agents = list(dict.fromkeys(r["agent"] for r in rows))
    summary = summarize(rows, agents)
    paths = {"summary_csv": run / "summary.csv", "summary_md": run / "summary.md"}

    write_csv_atomic(paths["summary_csv"], ["agent", "metric", "mean", "ci95_low", "ci95_high", "n"], summary)
    heading = f"# {title}\n\n" if title else ""
    note = (
        "Mean ± 95 % confidence half-width over episodes (Student's t). Entropy is the reachable region's; "
        "entropy AUC is the area under its curve over the step budget as a fraction of the prior (0 best); "
        "T90 is averaged over the episodes that reached 90 % coverage.\n\n"
    )
    paired = (
        "\n**Paired, entropy AUC** (the same episodes): in how many the row agent's AUC was lower than the "
        "column agent's, and the one-sided Wilcoxon signed-rank p-value.\n\n" + paired_table(rows)
    )
    write_text_atomic(paths["summary_md"], heading + note + markdown_table(summary) + paired)

    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    fig_h, ax_h = plt.subplots(figsize=(6.4, 4), constrained_layout=True)
    fig_c, ax_c = plt.subplots(figsize=(6.4, 4), constrained_layout=True)
    for j, agent in enumerate(agents):
        fracs, cov_paths = _curves(run, rows, agent, budget)
        if fracs.shape[0] == 0:
            continue
        color = colors[j % len(colors)]
        steps = np.arange(fracs.shape[1])
        mean = fracs.mean(axis=0)
        ax_h.plot(steps, mean, color=color, label=f"{agent} (n={fracs.shape[0]})")
        if fracs.shape[0] > 1:
            half = stats.t.ppf(0.975, fracs.shape[0] - 1) * fracs.std(axis=0, ddof=1) / math.sqrt(fracs.shape[0])
            ax_h.fill_between(steps, mean - half, mean + half, color=color, alpha=0.2, lw=0)
        grid = np.linspace(0.0, max(p[-1] for p, _ in cov_paths) or 1.0, 200)
        cov = np.array([np.interp(grid, p, c, right=c[-1]) for p, c in cov_paths])
        # Past an episode's own path the coverage is held; each curve ends where the longest path ends.
        ax_c.plot(grid, cov.mean(axis=0), color=color, label=agent)
    for ax, xlabel, ylabel, top, what in (
        (ax_h, "step", "region entropy / prior entropy", 1.02, "entropy against steps"),
        (ax_c, "path length (m)", "coverage", 1.0, "coverage against path length"),
    ):
        ax.set(xlabel=xlabel, ylabel=ylabel, ylim=(0, top), title=title or what)
        ax.grid(alpha=0.3)
        ax.legend()
    paths["entropy_png"] = run / "entropy.png"
    paths["coverage_png"] = run / "coverage.png"
    _save_figure(fig_h, paths["entropy_png"])
    _save_figure(fig_c, paths["coverage_png"])

    frames = [(a, run / f"final_map_{a}.png") for a in agents if (run / f"final_map_{a}.png").is_file()]
    if frames:
        fig, axes = plt.subplots(1, len(frames), figsize=(3.6 * len(frames), 2.4), constrained_layout=True)
        for ax, (agent, path) in zip(np.atleast_1d(axes), frames):
            ax.imshow(np.asarray(Image.open(path)))
            ax.set_title(f"{agent}: episode 0 (belief | truth)", fontsize=9)
            ax.axis("off")
        paths["final_maps_png"] = run / "final_maps.png"
        _save_figure(fig, paths["final_maps_png"])
    return paths
