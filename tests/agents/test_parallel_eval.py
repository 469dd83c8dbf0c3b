"""Evaluation on local worker processes (``--workers N``): the same results as a serial run, a
killed worker costs a retry, a bad map is reported by name while the others go on, and an
interrupted run resumes."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from agents.commands.evaluate import main as evaluate_main
from agents.evaluation.runner import EpisodesFailed, evaluate, read_episodes
from tests.agents.parallel_cases import (
    CASE,
    assert_same_results,
    killing_the_first,
    map_folder_with_a_broken_map,
    run_case,
)

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def serial(serial_case) -> Path:
    return serial_case


@pytest.mark.slow
def test_two_workers_give_the_serial_results(serial, tmp_path):
    run_case(tmp_path / "w2", workers=2)
    assert_same_results(serial, tmp_path / "w2")
    rows = read_episodes(tmp_path / "w2" / "episodes.csv")  # sorted at the end, whatever order they finished in
    expected = [(a, i) for a in CASE["agents"] for i in range(CASE["episodes"])]
    assert [(r["agent"], r["episode"]) for r in rows] == expected


@pytest.mark.slow
def test_a_killed_worker_costs_a_retry_of_its_episode_only(serial, tmp_path):
    messages: list[str] = []
    # A worker holds a task from the moment it exists (agents.parallel.processes), so this kill lands mid-task.
    with killing_the_first(lambda: [p.pid for p in mp.active_children() if p.pid is not None]) as killed:
        run_case(tmp_path / "killed", workers=2, log=messages.append)
    assert killed, "no worker process appeared"
    assert [m for m in messages if m.startswith(f"worker {killed[0]} died")], messages
    assert_same_results(serial, tmp_path / "killed")


KILLED_RUN = """
import multiprocessing as mp, sys
from agents.evaluation.runner import evaluate
from tests.agents.parallel_cases import killing_the_first
if __name__ == "__main__":
    with killing_the_first(lambda: [p.pid for p in mp.active_children() if p.pid is not None]) as killed:
        evaluate(sys.argv[1], agents=["frontier"], episodes=4, env_kwargs={"max_steps": 40}, progress=False,
                 workers=2)
    print("killed", killed)
"""


@pytest.mark.slow
def test_a_killed_worker_leaves_no_leaked_semaphore_behind(tmp_path):
    # Python's resource tracker reports at exit what a killed worker held: numba's start-up lock
    # was a named semaphore under the forkserver (agents.parallel.processes._worker_main).
    script = tmp_path / "run.py"
    script.write_text(KILLED_RUN)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, str(script), str(tmp_path / "out")], capture_output=True, text=True,
                          env=env, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert "killed [" in done.stdout and "died (exit code -9)" in done.stderr, done.stderr[-2000:]
    assert "leaked semaphore" not in done.stderr, done.stderr[-2000:]


@pytest.mark.parametrize("workers", [1, 2])
def test_a_bad_map_is_reported_by_name_and_the_others_go_on(tmp_path, workers):
    folder = map_folder_with_a_broken_map(tmp_path / "maps")  # natural order: broken.png is map 0 (episodes 0 and 3)
    kwargs = {"map_dir": str(folder), "map_dir_kwargs": {"pixel_m": 0.05}, "max_steps": 8}
    with pytest.raises(EpisodesFailed) as caught:
        evaluate(tmp_path / "out", agents=["random"], episodes=4, env_kwargs=kwargs, progress=False, log=None,
                 workers=workers)  # fmt: skip
    failures = caught.value.failures
    assert [(f.agent, f.episode) for f in failures] == [("random", 0), ("random", 3)]
    assert all("broken.png" in f.error and "truncated" in f.error for f in failures)
    assert "broken.png" in str(caught.value)
    rows = read_episodes(tmp_path / "out" / "episodes.csv")
    assert [(r["episode"], r["map_name"]) for r in rows] == [(1, "plan1"), (2, "plan2")]
    assert [(r["agent"], r["episode"]) for r in caught.value.rows] == [("random", 1), ("random", 2)]


def test_the_script_lists_the_failures_and_exits_non_zero(tmp_path, capsys):
    folder = map_folder_with_a_broken_map(tmp_path / "maps")
    out = tmp_path / "out"
    argv = ["--agents", "random", "--episodes", "3", "--map-dir", str(folder), "--pixel-m", "0.05", "--no-progress",
            "--env-kwargs", '{"max_steps": 8}', "--workers", "2", "--out", str(out)]  # fmt: skip
    assert evaluate_main(argv) == 1
    err = capsys.readouterr().err
    assert "1 episode(s) failed" in err and "random episode 0: map broken.png" in err
    assert (out / "summary.csv").is_file()  # the report of the episodes that ran


@pytest.mark.slow
def test_an_interrupted_parallel_run_resumes_to_the_same_results(serial, tmp_path):
    out = tmp_path / "stopped"
    command = [sys.executable, str(ROOT / "scripts" / "evaluate.py"), "--agents", ",".join(CASE["agents"]),
               "--episodes", str(CASE["episodes"]), "--seed", str(CASE["seed"]), "--env-kwargs",
               json.dumps(CASE["env_kwargs"]), "--no-progress", "--workers", "2", "--out", str(out)]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout's packages, whatever is installed
    run = subprocess.Popen(command, cwd=ROOT, stderr=subprocess.PIPE, text=True, env=env)
    for _ in range(60_000):  # until the first rows are in
        if (out / "episodes.csv").is_file() or run.poll() is not None:
            break
        time.sleep(0.005)
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=120)
    assert run.returncode in (130, 0), err  # 0: it finished before the signal arrived
    if run.returncode == 130:
        assert "to continue, rerun: python scripts/evaluate.py" in err
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]
    done = read_episodes(out / "episodes.csv")
    assert len({(r["agent"], r["episode"]) for r in done}) == len(done)  # no duplicated row
    run_case(out)  # resumed in this process: a run continues on any backend
    assert_same_results(serial, out)


def test_bad_backend_settings_are_refused(tmp_path):
    for kwargs, message in (
        ({"workers": 0}, "workers must be a positive integer"),
        ({"backend": "dask"}, "backend must be one of"),
        ({"ray_address": "auto"}, "ray_address applies to backend='ray' only"),
    ):
        with pytest.raises(ValueError, match=message):
            evaluate(tmp_path / "x", agents=["random"], episodes=1, progress=False, log=None, **kwargs)
    assert not (tmp_path / "x").exists()


def test_the_ray_backend_without_ray_says_how_to_install_it(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    with pytest.raises(ValueError, match=r"needs Ray, which is not installed: pip install -e '\.\[ray\]'"):
        evaluate(tmp_path / "x", agents=["random"], episodes=1, progress=False, log=None, backend="ray")


def test_a_worker_limits_torch_and_numba_to_its_share():
    import numba
    import torch

    from agents.common.threads import limit_threads

    before = numba.get_num_threads(), torch.get_num_threads()
    try:
        limit_threads(1)
        assert (numba.get_num_threads(), torch.get_num_threads()) == (1, 1)
        limit_threads(64)  # numba's pool was sized at start: never more than it has
        assert numba.get_num_threads() == numba.config.NUMBA_NUM_THREADS and torch.get_num_threads() == 64
    finally:
        numba.set_num_threads(before[0])
        torch.set_num_threads(before[1])
