"""Named, versioned evaluation protocols: fixed map sets, splits, seeds and budgets, one table each.

A protocol (``evaluate.py --protocol exactmap-v1``) fixes what a comparison runs, so that two
papers that cite it compare alike: for each map set, the env id and its settings (the step
budget among them), the maps and their split, the number of episodes and their seeds. The
metrics and the paired statistics are the harness's own (:mod:`agents.evaluation.report`:
entropy AUC, coverage, T90 steps and path, collisions, milliseconds per step, and the paired
Wilcoxon table). Each map set is a results folder of its own (``OUT/<set>/``, resumable as any
run); ``OUT/protocol.md`` gathers their tables and ``OUT/protocol.json`` records the protocol.

A protocol never changes once published: a different choice is a new version.

Light on purpose (the command's ``--help`` reads the names from here): no envs, numba or torch.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["PROTOCOLS", "SPLITS", "MapSet", "Protocol", "write_protocol_report"]

#: The splits every protocol defines: ``test`` for the tables, ``validation`` for choosing models
#: and settings (other seeds, and for a folder of plans other plans).
SPLITS = ("test", "validation")

# The DungeonMaps as ExploreFolder-v0 reads them (envs.registration.DUNGEON_KWARGS), repeated
# here so that this module loads no envs; a test holds the two equal.
_DUNGEON_KWARGS = {"pixel_m": 0.05, "resolution_m": 0.1, "threshold": 160.0}


@dataclass(frozen=True)
class MapSet:
    """One map set of a protocol: an env, its settings, episodes and seeds, per split.

    :param name: the set's name, a folder name of the results.
    :param env_id: the registered id (its budget, sensor and actions are the set's).
    :param about: one line on what the set is, for the report.
    :param episodes: episodes per agent, per split.
    :param seeds: the first seed, per split (episode ``i`` uses ``seed + i``).
    :param settings: env settings beyond the id's, per split (a folder's split, its options).
    :param data_folder: the maps' folder under ``$EXACTMAP_DATA`` (:func:`envs.data.data_dir`),
        or None (generated maps, or the user's own folder).
    :param own_folder: the set takes the user's folder (``--map-dir``): each map once per seed
        offset, ``episodes`` per map.
    """

    name: str
    env_id: str
    about: str
    episodes: dict[str, int]
    seeds: dict[str, int]
    settings: dict[str, dict[str, Any]] = field(default_factory=dict)
    data_folder: str | None = None
    own_folder: bool = False


@dataclass(frozen=True)
class Protocol:
    """A named, versioned set of :class:`MapSet`.

    :param name: how it is cited, ``exactmap-v1``.
    :param sets: its map sets; the user's folder set runs only when a folder is given.
    """

    name: str
    sets: tuple[MapSet, ...]

    def set_names(self) -> list[str]:
        return [s.name for s in self.sets]

    def runs(
        self, split: str, sets: list[str] | None, own_folder: str | None, data_dir: Path, own_settings: dict[str, Any]
    ) -> list[tuple[MapSet, dict[str, Any]]]:
        """``(map set, its evaluation settings)`` for each set run: ``env_id``, ``episodes``,
        ``seed`` and ``env_kwargs`` of :class:`agents.evaluation.config.EvalConfig`.

        :param sets: the sets to run (None: every set, the user's folder one when ``own_folder`` is given).
        :param own_folder: the user's folder of maps, or None.
        :param data_dir: where the data sets' folders lie.
        :param own_settings: env settings of the user's folder (its scale, from the map flags).
        :raises ValueError: for an unknown split or set, the folder set without a folder, a data
            set whose folder is missing.
        """
        if split not in SPLITS:
            raise ValueError(f"split must be one of {list(SPLITS)}, got {split!r}")
        known = self.set_names()
        if sets is None:
            chosen = [s for s in self.sets if not s.own_folder or own_folder is not None]
        else:
            unknown = [n for n in sets if n not in known]
            if unknown or not sets or len(set(sets)) != len(sets):
                raise ValueError(f"sets must be distinct names from {known} (protocol {self.name}), got {sets}")
            chosen = [s for s in self.sets if s.name in sets]
        out = []
        for s in chosen:
            kwargs = dict(s.settings.get(split, {}))
            episodes = s.episodes[split]
            if s.own_folder:
                if own_folder is None:
                    raise ValueError(f"map set {s.name!r} is your own folder of maps: give it with --map-dir DIR")
                kwargs = {**own_settings, **kwargs, "map_dir": os.fspath(own_folder)}
            elif s.data_folder is not None:
                folder = data_dir / s.data_folder
                if not folder.is_dir():
                    raise ValueError(
                        f"map set {s.name!r} reads {s.data_folder} of the example data, not found in {str(data_dir)!r} "
                        f"(set $EXACTMAP_DATA, or run the other sets: --sets "
                        f"{','.join(n.name for n in chosen if n.data_folder is None and not n.own_folder)})"
                    )
                kwargs["map_dir"] = os.fspath(folder)
            out.append((s, {"env_id": s.env_id, "episodes": episodes, "seed": s.seeds[split], "env_kwargs": kwargs}))
        return out

    def record(self, split: str) -> dict[str, Any]:
        """The protocol as ``protocol.json`` records it (the user's folder by its role, not its path)."""
        return {
            "protocol": self.name,
            "split": split,
            "sets": {
                s.name: {
                    "env_id": s.env_id,
                    "about": s.about,
                    "episodes": s.episodes[split],
                    "seed": s.seeds[split],
                    "settings": s.settings.get(split, {}),
                    "data_folder": s.data_folder,
                    "own_folder": s.own_folder,
                }
                for s in self.sets
            },
        }


#: The protocols by name. ``exactmap-v1``: Explore-v0's generated floor plans (50 episodes, seeds
#: 0-49; validation 20000-20049); the DungeonMaps, plans 81-100 of the folder's 100 held out for the
#: test (each twice, 40 episodes, seeds 0-39), plans 1-80 for training and validation (50 episodes,
#: seeds 20000-20049); your own folder (``--map-dir``: 40 episodes, seeds 0-39; validation 20000-).
PROTOCOLS: dict[str, Protocol] = {
    "exactmap-v1": Protocol(
        "exactmap-v1",
        (
            MapSet(
                "generated",
                "exactmap/Explore-v0",
                "Explore-v0: generated rooms and corridors, 64 x 64 cells of 10 cm, a 3 m lidar, 400 steps",
                episodes={"test": 50, "validation": 50},
                seeds={"test": 0, "validation": 20000},
            ),
            MapSet(
                "dungeon",
                "exactmap/ExploreFolder-v0",
                "the DungeonMaps, 240 x 320 cells of 10 cm, a 4 m lidar, 1000 steps; test: plans 81-100 (held out), "
                "validation: plans 1-80 (the training plans)",
                episodes={"test": 40, "validation": 50},
                seeds={"test": 0, "validation": 20000},
                settings={
                    "test": {"map_dir_kwargs": {**_DUNGEON_KWARGS, "files": [80, 100]}},
                    "validation": {"map_dir_kwargs": {**_DUNGEON_KWARGS, "files": [0, 80]}},
                },
                data_folder="maps/dungeon",
            ),
            MapSet(
                "folder",
                "exactmap/ExploreFolder-v0",
                "your own folder of maps (--map-dir), as ExploreFolder-v0 reads it",
                episodes={"test": 40, "validation": 40},
                seeds={"test": 0, "validation": 20000},
                own_folder=True,
            ),
        ),
    )
}


def write_protocol_report(
    out: Path, protocol: Protocol, split: str, runs: list[tuple[MapSet, Path]], agents: list[str], command: str
) -> Path:
    """``OUT/protocol.md``: one section per map set, its table and paired table (each set's
    ``summary.md``); and ``OUT/protocol.json``. Returns the Markdown's path."""
    from agents.common.files import write_text_atomic  # deferred: loads ism, and --help reads this module

    lines = [
        f"# Protocol {protocol.name}, {split} split",
        "",
        f"Agents: {', '.join(agents)}. Command: `{command}`.",
        "",
    ]
    for s, folder in runs:
        summary = (folder / "summary.md").read_text().split("\n")
        body = summary[1:] if summary and summary[0].startswith("# ") else summary
        lines += [f"## {s.name}: {summary[0][2:] if summary and summary[0].startswith('# ') else s.env_id}", ""]
        lines += [s.about + ".", *body, ""]
    path = out / "protocol.md"
    write_text_atomic(path, "\n".join(lines).rstrip() + "\n")
    record = {**protocol.record(split), "agents": agents, "command": command, "ran": [s.name for s, _ in runs]}
    write_text_atomic(out / "protocol.json", json.dumps(record, indent=2) + "\n")
    return path
