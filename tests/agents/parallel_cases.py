"""What the parallel and Ray evaluation tests share: one small evaluation, its serial reference,
and the comparison of two results folders (every file byte for byte, apart from the timings)."""

from __future__ import annotations

import filecmp
import json
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation.report import write_report
from agents.evaluation.runner import evaluate, read_episodes
from envs import GridMap, save_image_map

#: Three agents (one of them the shipped PPO model) on two short episodes.
CASE: dict[str, Any] = {
    "agents": ["random", "frontier", "ppo"],
    "episodes": 2,
    "env_kwargs": {"max_steps": 30},
    "seed": 5,
    "progress": False,
}
BUDGET = CASE["env_kwargs"]["max_steps"]
TIMINGS = ("wall_time_s", "decision_ms")


@contextmanager
def killing_the_first(find_pids: Callable[[], list[int]]) -> Iterator[list[int]]:
    """While the block runs, SIGKILL the first process ``find_pids`` names (polled every 5 ms for
    100 s); yields the list that holds its pid once it is killed."""
    killed: list[int] = []

    def kill() -> None:
        for _ in range(20_000):
            pids = find_pids()
            if pids:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
                return
            time.sleep(0.005)

    killer = threading.Thread(target=kill)
    killer.start()
    try:
        yield killed
    finally:
        killer.join()


def run_case(out: Path, **kwargs: Any) -> list[dict[str, Any]]:
    """:data:`CASE` into ``out`` (``kwargs`` choose the backend), with its report."""
    rows = evaluate(out, **{"log": None, **CASE, **kwargs})
    write_report(out, rows, BUDGET)
    return rows


def without_timings(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k not in TIMINGS} for r in rows]


def assert_same_results(a: Path, b: Path) -> None:
    """The two folders hold the same rows in the same order (timings apart), and every other file
    (traces, frames, plots, the summary's lines without timings) byte for byte."""
    assert without_timings(read_episodes(a / "episodes.csv")) == without_timings(read_episodes(b / "episodes.csv"))
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    assert not [f for f in files if ".tmp" in f.name]
    for f in files:
        if f.name in ("episodes.csv", "summary.md"):  # summary.md: summary.csv's numbers, timings among them
            continue
        if f.name == "run.json":  # its config records how the run ran: the workers and the backend
            how = ("workers", "backend", "ray_address")
            records = [json.loads((d / f).read_text()) for d in (a, b)]
            for record in records:
                record["config"] = {k: v for k, v in record["config"].items() if k not in how}
            assert records[0] == records[1]
            continue
        if f.name == "summary.csv":
            untimed = [[x for x in (d / f).read_text().splitlines() if "decision_ms" not in x] for d in (a, b)]
            assert untimed[0] == untimed[1]
            continue
        assert filecmp.cmp(a / f, b / f, shallow=False), f"{f} differs"


def map_folder_with_a_broken_map(folder: Path) -> Path:
    """Maps ``broken.png`` (cut short: its header reads, its pixels do not), ``plan1`` and ``plan2``."""
    folder.mkdir()
    occupied = np.zeros((40, 40), dtype=bool)
    occupied[[0, -1], :] = occupied[:, [0, -1]] = True
    for k in (1, 2):
        occupied[20, : 10 * k] = True
        save_image_map(GridMap(occupied.copy(), 0.05, (0.0, 0.0), name=f"plan{k}"), folder / f"plan{k}.png")
    whole = (folder / "plan1.png").read_bytes()
    (folder / "broken.png").write_bytes(whole[: len(whole) // 2])  # its header reads, its pixels do not
    return folder
