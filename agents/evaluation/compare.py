"""Rows of another results folder beside a run's own: ``evaluate.py --compare-with DIR``.

The harness gives every agent the same seeded episodes, so the rows of a folder evaluated with the
same settings (env id and settings, maps, seed, budget; the models of the agents compared aside) are
those of the same episodes, and a new agent can be compared with them, paired, without running
them again: the published tables' planners (``docs/results/protocol-v1``, whose rows are
reproduced by the current code) beside your agent. :func:`compared_rows` checks the settings and
that every episode is there, and returns the rows of ``DIR``'s agents the run did not run itself
(those it ran, it keeps its own of). The curves of the report need the per-step traces, which a
published folder does not keep: the plots and the calibration table show the agents run here;
the other tables show all.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from agents.common.files import write_text_atomic
from agents.common.records import comparable
from agents.evaluation.runner import read_episodes
from agents.registry import MODEL_KEYS, agent_file_name

__all__ = ["compared_rows"]


def _settings(folder: Path, what: str) -> dict[str, Any]:
    path = folder / "run.json"
    if not path.is_file():
        raise FileNotFoundError(f"{what} {folder} has no run.json: it is not a results folder of evaluate.py")
    try:
        record = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{what} {path} is not valid JSON ({err})") from None
    return record


def compared_rows(folder: str | Path, out: str | Path, agents: list[str], episodes: int) -> list[dict[str, Any]]:
    """The rows of episodes ``0 .. episodes-1`` of ``folder``'s agents not in ``agents``, after
    checking that ``folder`` was evaluated with the settings of the run in ``out`` (its
    ``run.json``); their final-map pictures are copied into ``out``, and ``out/run.json`` records
    what was compared (``"compared_with"``).

    :raises FileNotFoundError: ``folder`` or ``out`` is not a results folder.
    :raises ValueError: other settings (the keys named), or an agent of ``folder`` lacking episodes.
    """
    folder, out = Path(folder), Path(out)
    if not folder.is_dir():
        raise FileNotFoundError(f"--compare-with {folder}: no such folder")
    theirs, ours = _settings(folder, "--compare-with"), _settings(out, "the run's folder")
    mine = {k: v for k, v in ours.get("settings", {}).items() if k not in MODEL_KEYS}
    other = {k: v for k, v in theirs.get("settings", {}).items() if k not in MODEL_KEYS}
    differ = sorted(k for k in {*mine, *other} if comparable(mine.get(k)) != comparable(other.get(k)))
    if differ:
        raise ValueError(
            f"--compare-with {folder} was evaluated with other settings ({', '.join(differ)}): its episodes "
            "are not this run's; compare folders of the same env, maps and seed"
        )
    rows = read_episodes(folder / "episodes.csv")
    names = [a for a in dict.fromkeys(r["agent"] for r in rows) if a not in agents]
    kept = [r for r in rows if r["agent"] in names and r["episode"] < episodes]
    for name in names:
        have = {r["episode"] for r in kept if r["agent"] == name}
        if len(have) < episodes:
            raise ValueError(
                f"--compare-with {folder} has {len(have)} of this run's {episodes} episodes of {name!r}; "
                "compare with a folder that holds them all, or evaluate fewer episodes"
            )
        picture = folder / f"final_map_{agent_file_name(name)}.png"
        if picture.is_file():
            shutil.copyfile(picture, out / picture.name)
    ours["compared_with"] = {"folder": str(folder), "agents": names, "their_settings": theirs.get("settings", {})}
    write_text_atomic(out / "run.json", json.dumps(ours, indent=2) + "\n")
    return kept
