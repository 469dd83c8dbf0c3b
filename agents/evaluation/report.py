"""Summaries and plots of an evaluation folder written by :func:`agents.evaluation.runner.evaluate`.

- ``summary.csv``: per agent and metric the mean, the 95 % confidence interval of the mean
  (Student's t over episodes), the episode count; T90 is averaged over the episodes that reached
  90 % coverage, and ``reached_90`` says how many did.
- ``summary.md``: the same as a Markdown table (mean +- CI half-width), the best mean of each
  metric in bold (for T90 only among the agents that reached 90 % coverage most often), and a
  paired comparison of the entropy AUC (wins and a one-sided Wilcoxon test per pair of agents).
- ``entropy.png``: mean region entropy (fraction of the prior) against steps, with the 95 % band,
  to the longest episode; an episode that ended early is held at its final value (the caption says so).
- ``coverage.png``: mean coverage against path length, with its band, held likewise.
- ``final_maps.png``: the final frame of episode 0 of every agent (belief, path, truth, key), tiled.

:func:`plot_learning_curve` draws a training run's ``learning_curve.png``.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, Literal

import matplotlib as mpl
import numpy as np
from matplotlib.figure import Figure
from PIL import Image, ImageDraw, ImageFont
from scipy import stats

from agents.common.figures import save_figure, subplots
from agents.common.files import write_atomic, write_csv_atomic, write_text_atomic
from agents.evaluation.calibration import calibration_markdown, plot_reliability
from agents.registry import agent_file_name
from agents.rl.curves import read_learning_curve

__all__ = [
    "ALL_METRICS",
    "METRICS",
    "TEAM_METRICS",
    "mean_curves",
    "metrics_of",
    "plot_curves",
    "plot_learning_curve",
    "plot_teacher_fit",
    "summarize",
    "tile_frames",
    "write_report",
]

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


#: The metrics a team's rows add (``evaluate.py --robots``): metric -> (label, lower is better).
TEAM_METRICS: dict[str, tuple[str, bool]] = {"overlap": ("overlap", True)}

#: Every metric a table may show, in its order.
ALL_METRICS: dict[str, tuple[str, bool]] = {**METRICS, **TEAM_METRICS}


def metrics_of(rows: list[dict[str, Any]]) -> list[str]:
    """The metrics of ``rows``: :data:`METRICS`, and :data:`TEAM_METRICS` for a team's rows."""
    team = bool(rows) and all("overlap" in r for r in rows)
    return [*METRICS, *(TEAM_METRICS if team else ())]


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
        for metric in metrics_of(mine):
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
    metrics = {m: v for m, v in ALL_METRICS.items() if all((a, m) in cell for a in agents)}
    header = ["agent", "episodes"] + [label for label, _ in metrics.values()] + ["reached 90 %"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    best = {}
    most = max(cell[(a, "reached_90")]["mean"] for a in agents)

    def ranked(a: str, metric: str) -> bool:
        # T90 is averaged over the episodes that reached 90 %: compare only agents that reached it most often.
        if metric in ("decision_ms", "path_length_m"):
            return False
        return not metric.startswith("t90") or cell[(a, "reached_90")]["mean"] == most

    for metric, (_, lower) in metrics.items():
        means = [cell[(a, metric)]["mean"] for a in agents if ranked(a, metric)]
        means = [m for m in means if not math.isnan(m)]
        best[metric] = (min(means) if lower else max(means)) if means else None
    for a in agents:
        n = cell[(a, "reached_90")]["n"]
        parts = [a, str(n)]
        for metric in metrics:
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


def _save_figure(fig: Figure, path: Path) -> None:
    save_figure(fig, path, dpi=110)


def _traces(out: Path, rows: list[dict[str, Any]], agent: str) -> list[dict[str, np.ndarray]]:
    """The curves of the agent's episodes in ``rows`` whose trace file is there."""
    found = []
    for r in rows:
        path = out / "traces" / agent_file_name(agent) / f"{r['episode']}.npz"
        if r["agent"] == agent and path.is_file():
            with np.load(path, allow_pickle=False) as t:
                found.append({k: t[k] for k in t.files})
    return found


def _held(curve: np.ndarray, length: int) -> np.ndarray:
    """``curve`` held at its last value to ``length`` points: an episode that ended stays where it ended."""
    return np.concatenate([curve, np.full(max(length - curve.size, 0), curve[-1])])[:length]


def _mean_band(curves: np.ndarray, low: float, high: float) -> tuple[np.ndarray, np.ndarray | None]:
    """The mean over episodes and its 95 % band (Student's t; None for one episode), the band
    clipped at the quantity's physical bounds ``[low, high]``."""
    mean = curves.mean(axis=0)
    if curves.shape[0] < 2:
        return mean, None
    half = stats.t.ppf(0.975, curves.shape[0] - 1) * curves.std(axis=0, ddof=1) / math.sqrt(curves.shape[0])
    return mean, np.clip(np.stack([mean - half, mean + half]), low, high)


def _caption(fig: Figure, text: str) -> None:
    fig.text(0.01, 0.015, text, fontsize=7.5, color="0.25", ha="left", va="bottom", wrap=True)


def mean_curves(out: Path, rows: list[dict[str, Any]], agents: list[str]) -> dict[str, Any]:
    """What the curve plots draw: ``steps`` (0 to the longest episode), ``path_m`` (0 to the longest
    path), and per agent ``n`` and the ``entropy`` (fraction of the prior, against steps) and
    ``coverage`` (against path length) as ``(mean, band)``; each episode held at its final value
    past its end, the 95 % band (None for one episode) clipped at the physical bounds."""
    traces = {a: _traces(out, rows, a) for a in agents}
    traces = {a: t for a, t in traces.items() if t}
    if not traces:
        return {"steps": np.zeros(0), "path_m": np.zeros(0), "agents": {}}
    longest = max(t["region_entropy_bits"].size for ts in traces.values() for t in ts)
    longest_path = max(float(t["path_length_m"][-1]) for ts in traces.values() for t in ts) or 1.0
    grid = np.linspace(0.0, longest_path, 200)
    result: dict[str, Any] = {"steps": np.arange(longest), "path_m": grid, "agents": {}}
    for agent, ts in traces.items():
        frac = np.array(
            [_held(t["region_entropy_bits"] / max(float(t["prior_entropy_bits"]), 1e-300), longest) for t in ts]
        )
        cov = np.array([np.interp(grid, t["path_length_m"], t["coverage"], right=t["coverage"][-1]) for t in ts])
        result["agents"][agent] = {
            "n": len(ts),
            # Entropy is never negative; above, a belief can pass its prior's entropy (towards 0.5): no clip there.
            "entropy": _mean_band(frac, 0.0, np.inf),
            "coverage": _mean_band(cov, 0.0, 1.0),
        }
    return result


def plot_curves(out: Path, rows: list[dict[str, Any]], agents: list[str], budget: int, title: str) -> dict[str, Path]:
    """``entropy.png`` and ``coverage.png`` of the module docstring (:func:`mean_curves`); return their paths."""
    curves = mean_curves(out, rows, agents)
    if not curves["agents"]:
        return {}
    steps, grid = curves["steps"], curves["path_m"]
    longest, longest_path = steps.size, float(grid[-1])
    colors = mpl.rcParams["axes.prop_cycle"].by_key()["color"]
    fig_h, ax_h = subplots(figsize=(6.4, 4.4))
    fig_c, ax_c = subplots(figsize=(6.4, 4.4))
    top = 1.0
    drawn: dict[str, np.ndarray] = {}
    for j, (agent, c) in enumerate(curves["agents"].items()):
        color = colors[j % len(colors)]
        (mean, band), (cmean, cband) = c["entropy"], c["coverage"]
        # An agent whose curves equal an earlier one's hides it: the legend says so, or it seems missing.
        twin = next((a for a, m in drawn.items() if np.array_equal(m, np.concatenate([mean, cmean]))), None)
        drawn[agent] = np.concatenate([mean, cmean])
        label = f"{agent} (n={c['n']}" + (f"; identical to {twin}, drawn over it)" if twin else ")")
        ax_h.plot(steps, mean, color=color, label=label)
        ax_c.plot(grid, cmean, color=color, label=label)
        if band is not None:
            ax_h.fill_between(steps, band[0], band[1], color=color, alpha=0.2, lw=0)
            ax_c.fill_between(grid, cband[0], cband[1], color=color, alpha=0.2, lw=0)
            top = max(top, float(band[1].max()))
    ended = "every episode had ended by then" if longest - 1 < budget else f"the step budget is {budget}"
    held = (
        "An episode that ended early (its goal reached) is held at its final value up to the right edge, "
        "so every point averages all episodes. "
    )
    ax_h.set(xlim=(0, longest - 1), ylim=(0, 1.05 * top), xlabel="step", ylabel="region entropy / prior entropy")
    ax_h.set_title(title or "entropy against steps", fontsize=10)
    _caption(
        fig_h,
        f"Lines: mean over episodes; bands: its 95 % confidence interval (Student's t, clipped at 0). {held}"
        f"The axis ends at the longest episode, step {longest - 1} ({ended}).",
    )
    ax_c.set(xlim=(0, longest_path), ylim=(0, 1.0), xlabel="path length (m)", ylabel="coverage (reachable free cells)")
    ax_c.set_title(title or "coverage against path length", fontsize=10)
    _caption(
        fig_c,
        f"Lines: mean over episodes; bands: its 95 % confidence interval (Student's t, clipped to [0, 1]). {held}"
        "The axis ends at the longest path driven.",
    )
    legends: list[tuple[Any, Any, Literal["upper right", "lower right"]]] = [
        (fig_h, ax_h, "upper right"),
        (fig_c, ax_c, "lower right"),
    ]
    for fig, ax, loc in legends:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc=loc)
        fig.subplots_adjust(left=0.11, right=0.97, top=0.93, bottom=0.24)
    paths = {"entropy_png": out / "entropy.png", "coverage_png": out / "coverage.png"}
    _save_figure(fig_h, paths["entropy_png"])
    _save_figure(fig_c, paths["coverage_png"])
    return paths


def tile_frames(frames: list[tuple[str, Path]], path: Path) -> Path:
    """The frames under their titles at their own pixels, with no empty cell: in two columns for an
    even count above two, in one column for an odd count, side by side for one or two."""
    images = [Image.open(p).convert("RGB") for _, p in frames]
    n = len(images)
    cols = n if n <= 2 else (2 if n % 2 == 0 else 1)
    title_h, gap = 18, 6
    w = max(im.width for im in images)
    h = max(im.height for im in images) + title_h
    rows = math.ceil(n / cols)
    canvas = Image.new("RGB", (cols * w + (cols - 1) * gap, rows * h + (rows - 1) * gap), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    font = ImageFont.load_default(size=13)
    for k, ((title, _), im) in enumerate(zip(frames, images)):
        x, y = (k % cols) * (w + gap), (k // cols) * (h + gap)
        draw.text((x + 2, y + 2), title, fill=(0, 0, 0), font=font)
        canvas.paste(im, (x, y + title_h))
    write_atomic(path, lambda tmp: canvas.save(tmp, format="PNG", optimize=True))
    return path


def plot_teacher_fit(run_dir: str | Path) -> Path | None:
    """``teacher/fit.png`` of a run fitted to a teacher (:mod:`agents.rl.views_teacher`, the rollout or
    the lookahead one, as the run's ``config.json`` says): what the policy's choices gain over the
    greedy choice, by the teacher's scores, on the training and the held-out decisions after each
    epoch, beside the teacher's own gain; None without a fit."""
    path = Path(run_dir) / "teacher" / "fit.csv"
    if not path.is_file():
        return None
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return None
    epoch = np.array([float(r["epoch"]) for r in rows])
    train, held = (np.array([float(r[key] or "nan") for r in rows]) for key in ("train_gain", "holdout_gain"))
    fit_path = path.with_name("fit.json")
    fit = json.loads(fit_path.read_text()) if fit_path.is_file() else {}
    fig, ax = subplots(figsize=(6.4, 4.0))
    ax.axhline(0.0, color="0.3", lw=1, label="the greedy choice (slot 0)")
    if fit.get("teacher_gain") is not None:
        ax.axhline(fit["teacher_gain"], color="C2", ls="--", lw=1, label="the teacher, held-out decisions")
    ax.plot(epoch, train, color="C0", label="policy, training decisions")
    if np.isfinite(held).any():
        ax.plot(epoch, held, color="C1", label="policy, held-out decisions")
    if fit.get("epoch") is not None and fit.get("holdout_gain") is not None:
        ax.plot([fit["epoch"]], [fit["holdout_gain"]], "o", color="C1", label="the epoch kept")
    ax.set_xlabel("epoch of the fit")
    config_path = Path(run_dir) / "config.json"
    config = json.loads(config_path.read_text()) if config_path.is_file() else {}
    teacher = config.get("teacher")
    kind = teacher.get("kind", "rollout") if isinstance(teacher, dict) else "rollout"
    units = "the teacher's scores, its best slot 1" if kind == "lookahead" else "return units, the teacher's scores"
    ax.set_ylabel(f"gain over the greedy choice per decision\n({units})")
    n, held_out = fit.get("decisions"), fit.get("held_out")
    what = f"{int(n)} decisions, {int(held_out)} held out" if n is not None and held_out is not None else ""
    fig.suptitle(f"fit to the {kind} teacher: {what}", fontsize=10, y=0.985)
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    ax.legend(handles, labels, fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, frameon=False)
    _caption(
        fig,
        "A choice's gain is the teacher's score of that slot less slot 0's (an untried slot counts as the "
        "worst tried). The held-out decisions are every 4th teacher episode's; the epoch best there is kept.",
    )
    fig.subplots_adjust(left=0.14, right=0.97, top=0.80, bottom=0.22)
    out = path.with_name("fit.png")
    _save_figure(fig, out)
    return out


def plot_learning_curve(run_dir: str | Path) -> Path | None:
    """``learning_curve.png`` of a training run (:mod:`agents.rl.training`): the mean evaluation return
    against env steps, with the spread over the evaluation episodes; None without a curve."""
    run_dir = Path(run_dir)
    curve = read_learning_curve(run_dir) if (run_dir / "learning_curve.csv").is_file() else {}
    if not curve:
        return None
    config_path = run_dir / "config.json"
    config = json.loads(config_path.read_text()) if config_path.is_file() else {}
    n_eval = config.get("eval_episodes")
    episodes = f"{n_eval} evaluation episodes" if n_eval else "the evaluation episodes"
    t, mean, std = curve["timesteps"], curve["mean_return"], curve["std_return"]
    fig, ax = subplots(figsize=(6.4, 4.0))
    ax.fill_between(t, mean - std, mean + std, alpha=0.25, lw=0, label="± 1 standard deviation over them")
    ax.plot(t, mean, marker="o", ms=3, label=f"mean return of {episodes}")
    handles, labels = ax.get_legend_handles_labels()
    ax.set_xlabel("env steps trained (all envs together)")
    ax.set_ylabel("episode return (summed reward)")
    what = f"{config['algo'].upper()} on {config['env_id']}" if {"algo", "env_id"} <= set(config) else run_dir.name
    fig.suptitle(f"learning curve: {what}", fontsize=10, y=0.985)
    ax.grid(alpha=0.3)
    # Above the axes: inside, any corner may hide a point of a noisy curve.
    ax.legend(
        handles[::-1], labels[::-1], fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2, frameon=False
    )
    # The view agent's evaluations take the most likely valid slot (agents.rl.training), the others sample.
    views = config.get("algo") == "maskable-ppo"
    acting = (
        "taking its most likely valid action, as the view agent does"
        if views
        else "sampling its actions as in training"
    )
    _caption(
        fig,
        f"Each point runs the model of that moment on a separately seeded env, {acting}. "
        "The band is the spread of single episodes, not a confidence interval of the mean.",
    )
    fig.subplots_adjust(left=0.11, right=0.97, top=0.86, bottom=0.22)
    path = run_dir / "learning_curve.png"
    _save_figure(fig, path)
    return path


def _calibration(out: Path, rows: list[dict[str, Any]], agents: list[str]) -> dict[str, np.ndarray]:
    """Each agent's calibration counts summed over its episodes' traces (agents whose traces hold
    none, such as the 3-D envs' and teams', are left out)."""
    counts = {}
    for agent in agents:
        held = [t["calibration"] for t in _traces(out, rows, agent) if "calibration" in t]
        if held:
            counts[agent] = np.sum(held, axis=0)
    return counts


def write_report(
    out: str | Path, rows: list[dict[str, Any]], budget: int, title: str = "", note: str = ""
) -> dict[str, Path]:
    """Write the summary files and plots of the module docstring into ``out``; return their paths.
    ``note``, a paragraph, goes below the summary's opening one."""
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
    ) + (f"{note}\n\n" if note else "")
    paired = (
        "\n**Paired, entropy AUC** (the same episodes): in how many the row agent's AUC was lower than the "
        "column agent's, and the one-sided Wilcoxon signed-rank p-value.\n\n" + paired_table(rows)
    )
    counts = _calibration(run, rows, agents)
    calibration = ""
    if counts:  # episodes of the 2-D envs keep their final belief's calibration counts (agents.rollout)
        calibration = "\n" + calibration_markdown(counts)
        paths["reliability_png"] = plot_reliability(counts, run / "reliability.png", title)
    write_text_atomic(paths["summary_md"], heading + note + markdown_table(summary) + calibration + paired)

    paths.update(plot_curves(run, rows, agents, budget, title))
    maps = [(f"{a}, episode 0", run / f"final_map_{agent_file_name(a)}.png") for a in agents]
    frames = [(title, path) for title, path in maps if path.is_file()]
    if frames:
        paths["final_maps_png"] = tile_frames(frames, run / "final_maps.png")
    return paths
