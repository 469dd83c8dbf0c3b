"""Team sizes compared (``evaluate.py --robots 1,2,4``): each size a results folder of its own
(``OUT/k<size>/``), and ``OUT/teams.md``, one table of every team planner at every size.

For a planner at ``k`` robots, on the episodes where both it and one robot of the same planner
reached 90 % coverage (the same seeds, so the same maps and starts):

- ``T90 / one robot's``: the mean of the per-episode ratio of the team's T90 (team steps to 90 %
  coverage) to one robot's; below 1 is faster;
- ``speed-up``: one robot's mean T90 over the team's, on the same episodes;
- ``lower T90 than uncoordinated``: for a coordinated planner (``frontier-coord``,
  ``infogain-coord``), in how many paired episodes its T90 was lower than its uncoordinated
  counterpart's (``frontier``, ``infogain``) at the same size, with the one-sided Wilcoxon
  signed-rank p-value;
- ``overlap``: the mean overlap ratio at the end (the fraction of the observed region more than
  one robot saw).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

__all__ = ["COUNTERPARTS", "team_rows", "team_table", "write_team_report"]

#: A coordinated planner's uncoordinated counterpart.
COUNTERPARTS = {"frontier-coord": "frontier", "infogain-coord": "infogain"}


def team_rows(runs: dict[int, list[dict[str, Any]]], agents: list[str]) -> list[dict[str, Any]]:
    """One record per planner and team size of ``runs`` (size -> the rows of ``episodes.csv``):
    the module docstring's figures (NaN where they do not apply)."""
    by = {(k, r["agent"], r["episode"]): r for k, rows in runs.items() for r in rows}
    out = []
    for name in agents:
        for k in sorted(runs):
            mine = [r for r in runs[k] if r["agent"] == name]
            if not mine:
                continue
            t90 = [r["t90_steps"] for r in mine if r["t90_steps"] is not None]
            paired = [
                (r["t90_steps"], by[(1, name, r["episode"])]["t90_steps"])
                for r in mine
                if r["t90_steps"] is not None
                and (1, name, r["episode"]) in by
                and by[(1, name, r["episode"])]["t90_steps"] is not None
            ]
            ratio = float(np.mean([team / one for team, one in paired])) if paired and 1 in runs else math.nan
            speed_up = float(np.mean([o for _, o in paired]) / np.mean([t for t, _ in paired])) if paired else math.nan
            wins, p, n = math.nan, math.nan, 0
            other = COUNTERPARTS.get(name)
            if other is not None:
                pairs = [
                    (r["t90_steps"], by[(k, other, r["episode"])]["t90_steps"])
                    for r in mine
                    if r["t90_steps"] is not None
                    and (k, other, r["episode"]) in by
                    and by[(k, other, r["episode"])]["t90_steps"] is not None
                ]
                if pairs:
                    d = np.array([theirs - ours for ours, theirs in pairs], dtype=np.float64)
                    n, wins = len(d), float(np.sum(d > 0))
                    p = float(stats.wilcoxon(d, alternative="greater").pvalue) if np.any(d != 0) else math.nan
            out.append(
                {
                    "agent": name,
                    "robots": k,
                    "episodes": len(mine),
                    "reached_90": len(t90),
                    "t90_steps": float(np.mean(t90)) if t90 else math.nan,
                    "t90_over_one": ratio,
                    "speed_up": speed_up if 1 in runs else math.nan,
                    "paired": len(paired),
                    "beats_uncoordinated": wins,
                    "beats_of": n,
                    "beats_p": p,
                    "overlap": float(np.mean([r["overlap"] for r in mine])),
                }
            )
    return out


def _cell(x: float, digits: int = 3) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}g}"


def team_table(records: list[dict[str, Any]]) -> str:
    """The records of :func:`team_rows` as a Markdown table, a row per planner and size."""
    lines = [
        "| agent | robots | reached 90 % | T90 (team steps) | T90 / one robot's | speed-up "
        "| lower T90 than uncoordinated | overlap |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in records:
        beats = "-"
        if r["beats_of"]:
            p = "" if math.isnan(r["beats_p"]) else f" (p {r['beats_p']:.1g})"
            beats = f"{int(r['beats_uncoordinated'])}/{r['beats_of']}{p}"
        one = r["robots"] == 1
        lines.append(
            f"| {r['agent']} | {r['robots']} | {r['reached_90']}/{r['episodes']} | {_cell(r['t90_steps'])} | "
            f"{'1' if one else _cell(r['t90_over_one'])} | {'1' if one else _cell(r['speed_up'])} | "
            f"{'-' if one else beats} | {_cell(r['overlap'], 2)} |"
        )
    return "\n".join(lines) + "\n"


def write_team_report(out: Path, runs: dict[int, list[dict[str, Any]]], agents: list[str], title: str,
                      command: str) -> Path:  # fmt: skip
    """``OUT/teams.md``: the table of :func:`team_table` over every size of ``runs``, with how it
    was made; returns its path."""
    from agents.common.files import write_text_atomic  # deferred: loads ism

    sizes = ", ".join(str(k) for k in sorted(runs))
    text = (
        f"# {title}, teams of {sizes} robots\n\n"
        "The figures of each planner at each team size, on the same seeded episodes (the folders `k<size>/` hold "
        "each size's full tables). T90 / one robot's is the mean per-episode ratio of the team's T90 to one "
        "robot's of the same planner, and the speed-up one robot's mean T90 over the team's, both on the episodes "
        "where both reached 90 % coverage; a coordinated planner's paired episodes against its uncoordinated "
        "counterpart count those where its T90 was lower (one-sided Wilcoxon p); overlap is the mean fraction of "
        "the observed region more than one robot saw.\n\n"
        f"{team_table(team_rows(runs, agents))}\n"
        f"Command: `{command}`.\n"
    )
    path = out / "teams.md"
    write_text_atomic(path, text)
    return path
