"""Reproduce the experiments of Kaufman et al. (ACC 2016) and write a report beside the paper's figures.

Usage::

    python scripts/reproduce_paper.py [--out DIR] [--quick] [--seed S]

Writes ``DIR/report.md``, ``DIR/summary.json`` and the figures ``entropy.png`` (the paper's
Fig. 2a), ``maps.png`` (Fig. 1 / 2b-c), ``error.png`` (Brier score and log-loss against the
ground truth, which the paper does not show), ``speedup.png`` and ``desk3d.png`` (the Kinect
experiment in 3-D: one depth image of a desk, :mod:`envs.paper3d`). ``--quick`` runs shorter
timings and a shorter drive (under a minute); the full run takes a few minutes.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.cli.arguments import ArgumentParser, HelpFormatter, output_folder
from agents.common import figures
from agents.common.configs import RunConfig, as_path
from agents.common.interrupt import interruptible

__all__ = ["PaperConfig", "build_parser", "main", "report", "run"]


#: The paper's single-scan entropy changes (bits).
PAPER_SINGLE_SCAN = {"exact": -3487.0, "approx": -557.0}
LABELS = {
    "exact": "exact (synergistic)",
    "sequential": "exact (sequential)",
    "approx": "approximate",
    "logodds": "log-odds",
}
COLOURS = {"exact": "tab:blue", "sequential": "tab:cyan", "approx": "tab:orange", "logodds": "tab:red"}


#: What ``--quick`` changes, said in its report: its numbers are not the full run's.
QUICK_NOTE = (
    "**Quick run (`--quick`): not comparable to the full run.** The drive is 15 scans per lap instead of 60 "
    "and the timings are shorter, so the maps see a quarter of the readings: the final entropies, Brier "
    "scores and log-losses (above all the approximate and log-odds models', which converge slowly) and the "
    "timings differ from the full run's and from the README's. Run without `--quick` for those."
)


def save_figure(fig: Any, path: Path) -> None:
    figures.save_figure(fig, path, dpi=110, bbox_inches="tight")


def plot_entropy(run, out: Path) -> None:
    fig, ax = figures.subplots(figsize=(6.4, 3.8))
    for m in run.entropy_bits:
        ax.plot(run.times_s, run.entropy_bits[m], label=LABELS[m], color=COLOURS[m])
    half = len(run.times_s) // 2
    ax.axvline(run.times_s[half] - 0.5, color="grey", lw=0.8, ls="--")
    ax.text(run.times_s[half], ax.get_ylim()[1] * 0.95, " reverse lap", color="grey", va="top")
    ax.set_xlabel("time (s), one scan per second")
    ax.set_ylabel("map entropy (bits)")
    ax.set_title("Figure-eight drive: map entropy (the paper's Fig. 2a)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9)  # beside the axes: covers no curve or label
    save_figure(fig, out)


def plot_error(run, out: Path) -> None:
    fig, (a, b) = figures.subplots(1, 2, figsize=(10, 3.6))
    for m in run.brier:
        a.plot(run.times_s, run.brier[m], label=LABELS[m], color=COLOURS[m])
        b.plot(run.times_s, run.log_loss_bits[m], label=LABELS[m], color=COLOURS[m])
    a.set_ylabel("Brier score (whole map)")
    b.set_ylabel("log-loss (bits per observed cell)")
    for ax in (a, b):
        ax.set_xlabel("time (s)")
    fig.legend(*a.get_legend_handles_labels(), loc="upper center", ncol=4, bbox_to_anchor=(0.5, 0.0), fontsize=9)
    fig.suptitle("Error against the ground truth (not in the paper)")
    save_figure(fig, out)


def plot_maps(run, out: Path, prior: float) -> None:
    from matplotlib.patches import Patch

    from envs.generators import paper_map
    from envs.render import FREE_RGB, OCCUPIED_RGB, UNKNOWN_RGB, belief_rgb

    truth = paper_map()
    fig, axes = figures.subplots(1, len(run.grids) + 1, figsize=(2.8 * (len(run.grids) + 1), 3.6))
    extent = truth.extent_m
    axes[0].imshow(truth.occupied, origin="lower", cmap="gray_r", extent=extent)
    axes[0].plot(run.poses[:, 0], run.poses[:, 1], color="tab:green", lw=1)
    axes[0].set_title("ground truth and path", fontsize=10)
    for ax, (m, grid) in zip(axes[1:], run.grids.items()):
        # The env's colours: a cell at the prior (never seen) is slate, not the near-white of a grey ramp.
        ax.imshow(belief_rgb(grid.prob, prior, prior / 2.0), origin="lower", extent=extent)
        ax.set_title(f"{LABELS[m]}\n{grid.entropy():.0f} bits", fontsize=10)
    for ax in axes:
        ax.set_axis_off()  # a frame would hide the one-cell outer walls
    colours = ((FREE_RGB, "free"), (UNKNOWN_RGB, f"unknown (prior {prior:.3f})"), (OCCUPIED_RGB, "occupied"))
    key = [
        Patch(facecolor=(rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0), edgecolor="0.5", label=label)
        for rgb, label in colours
    ]
    fig.subplots_adjust(left=0.01, right=0.99, top=0.80, bottom=0.09, wspace=0.08)
    fig.legend(handles=key, loc="lower center", ncol=3, fontsize=9, frameon=False, bbox_to_anchor=(0.5, 0.0))
    fig.suptitle("Final maps (the paper's Fig. 1 / 2b-c)", y=0.98)
    save_figure(fig, out)


def plot_desk(scan: Any, out: Path) -> None:
    """The desk's image, seen in the vertical slice through the camera (x-z at its y): the truth and
    every model's belief after it, the camera and its field of view."""
    import math

    from envs.paper3d import DESK_POSE, DESK_RESOLUTION_M

    layers, rows, cols = scan.truth.shape
    row = int(DESK_POSE[1] / DESK_RESOLUTION_M)  # the camera's row: the slice holds its optical axis
    extent = (0.0, cols * DESK_RESOLUTION_M, 0.0, layers * DESK_RESOLUTION_M)
    panels = [("ground truth", scan.truth[:, row, :].astype(float))]
    panels += [
        (f"{LABELS[m]}: {scan.entropy_change_bits[m]:+.0f} bits", g.prob[:, row, :]) for m, g in scan.grids.items()
    ]
    fig, grid_axes = figures.subplots(3, 2, figsize=(9.0, 5.6), sharex=True, sharey=True)
    axes = list(grid_axes.ravel())[: len(panels)]
    for spare in list(grid_axes.ravel())[len(panels) :]:
        spare.set_axis_off()
    half_v = math.atan((scan.camera.height / 2.0) / scan.camera.fy)
    x0, z0, pitch = DESK_POSE[0], DESK_POSE[2], DESK_POSE[4]
    image = None
    for ax, (title, values) in zip(axes, panels, strict=True):
        image = ax.imshow(values, origin="lower", extent=extent, cmap="gray_r", vmin=0.0, vmax=1.0, aspect="equal")
        for edge in (-half_v, half_v):  # the field of view's top and bottom edges in this slice
            angle = -pitch + edge
            ax.plot([x0, x0 + 4.0 * math.cos(angle)], [z0, z0 + 4.0 * math.sin(angle)], color="tab:orange", lw=0.8)
        ax.plot([x0], [z0], marker="o", color="tab:orange", ms=4)
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        ax.set_title(title, fontsize=9, loc="left")
        ax.tick_params(labelbottom=True)
    for ax in axes[::2]:
        ax.set_ylabel("z (m)")
    for ax in axes[-2:]:
        ax.set_xlabel("x (m)")
    fig.subplots_adjust(hspace=0.55, wspace=0.12, right=0.86)
    bar = fig.colorbar(image, cax=fig.add_axes((0.89, 0.25, 0.018, 0.5)), label="P(occupied)")
    bar.set_ticks([0.0, scan.prior, 0.5, 1.0])
    bar.set_ticklabels(["0", f"prior {scan.prior:.3f}", "0.5", "1"])
    fig.suptitle(f"One Kinect depth image ({scan.camera.width} x {scan.camera.height}) of a desk, the slice y = "
                 f"{(row + 0.5) * DESK_RESOLUTION_M:.3f} m (orange: the camera and its field of view)",
                 fontsize=10)  # fmt: skip
    save_figure(fig, out)


def save_views(scan: Any, out: Path) -> None:
    """The exact model's voxel map after the desk's image, top-down and in slices at the camera's
    height and the desk top's (:func:`envs.render3d.voxel_views_rgb`)."""
    from PIL import Image

    from agents.common.files import write_atomic
    from envs.paper3d import DESK_POSE, DESK_RESOLUTION_M, DESK_TOP
    from envs.render3d import voxel_views_rgb

    top_z = (DESK_TOP[0] + 0.5) * DESK_RESOLUTION_M
    rgb = voxel_views_rgb(scan.grids["exact"], scan.prior, heights_m=(DESK_POSE[2], top_z))
    write_atomic(out, lambda tmp: Image.fromarray(rgb).save(tmp, format="PNG"))


def plot_speedup(table: list[dict], out: Path) -> None:
    from ism.paper1d import PAPER_1D

    fig, ax = figures.subplots(figsize=(6.0, 3.6))
    n = [r["cells"] for r in table]
    ax.semilogy(n, [r["ratio"] for r in table], "o-", label="measured (numba, both compiled)")
    ax.semilogy(n, [r["theory"] for r in table], "k--", label="theory n 2^n / (n+1)")
    ax.semilogy([PAPER_1D["cells"]], [PAPER_1D["ratio"]], "rs", label="paper (MATLAB), n = 10")
    ax.set_xlabel("cells on the ray, n")
    ax.set_ylabel("brute force / Proposition 1")
    ax.legend()
    save_figure(fig, out)


def report(summary: dict, table: list[dict]) -> str:
    from ism.paper1d import PAPER_1D

    one = summary["one_d"]
    lines = [
        "# Reproduction of Kaufman et al., ACC 2016",
        "",
        f"Command: `{summary['command']}`",
        "",
        *([QUICK_NOTE, ""] if summary.get("quick") else []),
        "## 1-D example (10 visible cells, one reading)",
        "",
        "| | paper (MATLAB) | exactmap (numba) |",
        "|---|---:|---:|",
        f"| brute force (eq. 5) | {PAPER_1D['brute_s']} s | {one['brute_s'] * 1e6:.2f} us |",
        f"| Proposition 1 | {PAPER_1D['prop1_s']} s | {one['prop1_s'] * 1e9:.1f} ns |",
        f"| Proposition 1 with the forward model | - | {one['prop1_with_likelihood_s'] * 1e9:.1f} ns |",
        f"| approximate model | {PAPER_1D['approx_s']} s | {one['approx_s'] * 1e9:.1f} ns |",
        f"| brute force / Proposition 1 | {PAPER_1D['ratio']}x | {one['ratio']:.0f}x |",
        f"| theory n 2^n / (n+1) | 931x | {one['theory']:.0f}x |",
        f"| largest difference, brute force vs Proposition 1 | - | {one['max_abs_diff']:.1e} |",
        "",
        "Speedup of Proposition 1 over brute force by ray length:",
        "",
        "| n | brute force | Proposition 1 | ratio | theory | largest difference |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for r in table:
        lines.append(
            f"| {r['cells']} | {r['brute_s'] * 1e6:.2f} us | {r['prop1_s'] * 1e9:.1f} ns | {r['ratio']:.0f}x | "
            f"{r['theory']:.0f}x | {r['max_abs_diff']:.1e} |"
        )
    d2 = summary["figure_eight"]
    lines += [
        "",
        "![speedup](speedup.png)",
        "",
        "## 2-D simulation: the figure-eight",
        "",
        f"{d2['cells']} cells of {d2['resolution_m']} m, ten wall edges; {d2['scans']} Kinect scans "
        f"({d2['n_rays']} rays, 57 deg, 0.5-4.5 m), one per second, the curve driven forward and then "
        f"in reverse; prior {d2['prior']:.4f} per cell; the same readings for every model.",
        "",
        "| model | final entropy (bits) | final Brier | final log-loss (bits) | update time (s) |",
        "|---|---:|---:|---:|---:|",
    ]
    for m, v in summary["models"].items():
        lines.append(
            f"| {LABELS[m]} | {v['final_entropy_bits']:.0f} | {v['final_brier']:.4f} | "
            f"{v['final_log_loss_bits']:.4f} | {v['seconds']:.3f} |"
        )
    lines += [
        "",
        f"Prior entropy {d2['prior_entropy_bits']:.0f} bits. The exact model's entropy is below the "
        f"approximate model's at {d2['exact_below_approx_fraction'] * 100:.0f}% of the scans "
        "(the paper: at every time).",
        "",
        "![entropy](entropy.png)",
        "",
        "![maps](maps.png)",
        "",
        "![error](error.png)",
        "",
        "## Single scan of a 200 x 200 map",
        "",
        f"One Kinect scan ({d2['n_rays']} rays) from the room's centre, cells of 2.5 cm, prior "
        f"{summary['single_scan_prior']:.4f}.",
        "",
        "| model | entropy change, paper (bits) | entropy change, exactmap (bits) |",
        "|---|---:|---:|",
    ]
    for m, v in summary["single_scan_entropy_change"].items():
        paper = PAPER_SINGLE_SCAN.get(m)
        lines.append(f"| {LABELS[m]} | {paper:.0f} | {v:.0f} |" if paper else f"| {LABELS[m]} | - | {v:.0f} |")
    desk = summary["desk3d"]
    lines += [
        "",
        "## The Kinect experiment in 3-D: one depth image of a desk",
        "",
        f"A room of {desk['shape']} voxels (layers, rows, cols) of {desk['resolution_m']} m with a desk; one "
        f"{desk['image']} Kinect depth image from below the desk's top, tilted up; prior {desk['prior']:.4f} "
        "(the first author's obstacle density); the same readings for every model.",
        "",
        "| model | entropy change, paper's 2-D scan (bits) | entropy change, this image (bits) | "
        "P(occupied) of the desk's top, mean |",
        "|---|---:|---:|---:|",
    ]
    for m, v in desk["entropy_change_bits"].items():
        paper = PAPER_SINGLE_SCAN.get(m)
        shown = f"{paper:.0f}" if paper else "-"
        lines.append(f"| {LABELS[m]} | {shown} | {v:.0f} | {desk['desk_top'][m]:.3f} |")
    lines += ["", "![the desk](desk3d.png)", "", "![the exact map, top-down and in slices](desk3d_views.png)"]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class PaperConfig(RunConfig):
    """The settings of the reproduction (every default defined here once; ``scripts/reproduce_paper.py`` shows them).

    :param out: the output folder.
    :param quick: short timings and a short drive (under a minute; not comparable to the full run).
    :param seed: seed of the simulated readings.
    """

    out: Path = Path("results/paper")
    quick: bool = False
    seed: int = 0

    WHAT = "reproduction setting(s)"

    def __post_init__(self) -> None:
        object.__setattr__(self, "out", as_path(self.out, "out"))
        if not isinstance(self.quick, bool):
            raise ValueError(f"quick must be True or False, got {self.quick!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")


def build_parser() -> ArgumentParser:
    """The parser of ``scripts/reproduce_paper.py``; its defaults are :class:`PaperConfig`'s."""
    default = PaperConfig.default
    parser = ArgumentParser(description=(__doc__ or "").split("\n\n")[0], formatter_class=HelpFormatter)
    parser.add_argument("--out", type=output_folder, default=default("out"), help="output folder")
    parser.add_argument("--quick", action="store_true", help="short timings and a short drive (under a minute)")
    parser.add_argument("--seed", type=int, default=default("seed"), help="seed of the simulated readings")
    return parser


def run(config: PaperConfig) -> dict:
    """Run the paper's experiments; write the report, the figures and ``summary.json`` into ``config.out``.

    :return: the summary (what ``summary.json`` holds).
    """
    # Deferred for start-up time: the experiments load numba and the envs, the figures matplotlib.
    import numpy as np

    from agents.common.files import write_text_atomic
    from agents.common.progress import progress_bar
    from envs.paper import MODELS, kinect_640, run_figure_eight, single_scan
    from envs.paper3d import DESK_RESOLUTION_M, DESK_SHAPE, desk_scan
    from ism import density_prior
    from ism.paper1d import PAPER_1D, speedup_table, time_1d

    out, quick, seed = config.out, config.quick, config.seed
    out.mkdir(parents=True, exist_ok=True)
    min_s, reps = (0.03, 2) if quick else (0.15, 5)
    print("1-D example: timing brute force, Proposition 1 and the approximate model ...", file=sys.stderr)
    one = time_1d(PAPER_1D["cells"], min_s, reps)
    table = speedup_table(range(4, 13) if quick else range(4, 17), min_s, max(2, reps - 2))
    scans_per_lap = 15 if quick else 60
    sensor = kinect_640()
    prior = density_prior(0.05)
    with progress_bar(2 * scans_per_lap, "figure-eight", "scan") as bar:
        run = run_figure_eight(scans_per_lap, MODELS, prior, sensor, seed, progress=bar.update)
    single_prior = density_prior(0.025)
    single = single_scan(MODELS, single_prior, sensor, seed)
    desk = desk_scan(MODELS, density_prior(DESK_RESOLUTION_M), seed=seed)
    below = float(np.mean(run.entropy_bits["exact"] < run.entropy_bits["approx"]))
    summary = {
        "command": "python scripts/reproduce_paper.py" + (" --quick" if quick else "") + f" --seed {seed}",
        "quick": bool(quick),
        "speedup_1d": one["ratio"],
        "max_abs_diff_1d": one["max_abs_diff"],
        "one_d": one,
        "speedup_by_n": table,
        "paper": {"one_d": PAPER_1D, "single_scan_entropy_change": PAPER_SINGLE_SCAN},
        "figure_eight": {
            "cells": "100 x 100",
            "resolution_m": 0.05,
            "scans": len(run.times_s),
            "n_rays": sensor.n_rays,
            "prior": prior,
            "prior_entropy_bits": run.prior_entropy_bits,
            "exact_below_approx_fraction": below,
        },
        "models": {
            m: {
                "final_entropy_bits": float(run.entropy_bits[m][-1]),
                "final_brier": float(run.brier[m][-1]),
                "final_log_loss_bits": float(run.log_loss_bits[m][-1]),
                "seconds": run.seconds[m],
            }
            for m in run.entropy_bits
        },
        "single_scan_prior": single_prior,
        "single_scan_entropy_change": single,
        "desk3d": {
            "shape": list(DESK_SHAPE),
            "resolution_m": DESK_RESOLUTION_M,
            "image": f"{desk.camera.width} x {desk.camera.height}",
            "prior": desk.prior,
            "entropy_change_bits": desk.entropy_change_bits,
            "desk_top": desk.desk_top,
        },
    }
    plot_entropy(run, out / "entropy.png")
    plot_error(run, out / "error.png")
    plot_maps(run, out / "maps.png", prior)
    plot_speedup(table, out / "speedup.png")
    plot_desk(desk, out / "desk3d.png")
    save_views(desk, out / "desk3d_views.png")
    text = report(summary, table)
    write_text_atomic(out / "report.md", text)
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2))
    print(text)
    if quick:
        print(QUICK_NOTE.replace("**", ""), file=sys.stderr)
    print(f"report, figures and summary.json written to {out}", file=sys.stderr)
    return summary


@interruptible("reproduce_paper.py", "it starts again")
def main(argv: list[str] | None = None) -> int:
    """``scripts/reproduce_paper.py``: parse ``argv`` into a :class:`PaperConfig` and :func:`run` it."""
    args = build_parser().parse_args(argv)
    run(PaperConfig(out=args.out, quick=args.quick, seed=args.seed))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
