"""SIGINT and SIGTERM at several points of evaluate, train and map_log: each stops cleanly (status
130 / 143, no temporary file, one line saying how to continue), and the rerun it prints finishes
with what an uninterrupted run gives.

The scripts run in a subprocess and are signalled when a marker (a line they print, a file they
write) shows they reached the point; the reruns run in-process.
"""

from __future__ import annotations

import importlib
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import agents.rl.training as training
from agents.common.interrupt import Interrupted, deferred, interruption_point, stop_signals
from agents.evaluation.runner import read_episodes
from agents.rl.training import latest_checkpoint
from ism import OccupancyGrid
from tests.ism.test_io import flaser
from tests.ism.test_logmap import simulated_log

ROOT = Path(__file__).resolve().parents[2]
TIMING = {"wall_time_s", "decision_ms"}  # the columns that differ between two runs of the same episodes
STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143}
HANG = 300.0  # seconds: only against a hang, never reached by a working run


class Child:
    """A script in a subprocess, its stdout and stderr in files (a pipe could fill and block it)."""

    def __init__(self, script: str, args: list[str], folder: Path) -> None:
        self.out, self.err = folder / f"{script}.out", folder / f"{script}.err"
        # faulthandler: should a child ever crash instead of stopping, its stderr holds the stack.
        env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1", "PYTHONFAULTHANDLER": "1"}
        with open(self.out, "w") as out, open(self.err, "w") as err:
            self.proc = subprocess.Popen(
                [sys.executable, str(ROOT / "scripts" / f"{script}.py"), *args], stdout=out, stderr=err, env=env
            )

    def text(self) -> str:
        return self.out.read_text() + self.err.read_text()

    def wait_for(self, reached) -> None:
        """Poll until ``reached()``; the script must still be running then (else the test is void)."""
        deadline = time.monotonic() + HANG
        while not reached():
            assert self.proc.poll() is None, f"the script ended before the marker:\n{self.text()}"
            assert time.monotonic() < deadline, f"the marker never came:\n{self.text()}"
            time.sleep(0.02)

    def stop(self, signum: int) -> tuple[int, str]:
        """Signal it, wait for it to end; its status and its last stderr line."""
        self.proc.send_signal(signum)
        status = self.proc.wait(timeout=HANG)
        lines = self.err.read_text().strip().splitlines()
        assert "Traceback" not in self.err.read_text(), self.text()
        return status, lines[-1]


def rerun_args(line: str, script: str) -> list[str]:
    """The arguments of the command an interrupted script says to rerun."""
    command = line.split("to continue, rerun: ", 1)[1].rsplit(" (", 1)[0]
    words = shlex.split(command)
    assert words[:2] == ["python", f"scripts/{script}.py"], line
    return words[2:]


def temporaries(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if ".tmp" in p.name]


def without_timing(rows: list[dict]) -> list[dict]:
    return sorted(
        ({k: v for k, v in r.items() if k not in TIMING} for r in rows), key=lambda r: (r["agent"], r["episode"])
    )


# --- evaluate ---------------------------------------------------------------------------------

EVAL = ["--agents", "random,frontier", "--episodes", "4", "--env-kwargs", '{"max_steps": 120}', "--no-progress"]


def script_module(name: str):
    """The library module of a script (the ``command_of`` fixture, for module-scoped fixtures)."""
    return importlib.import_module(f"agents.commands.{name}")


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> list[dict]:
    """episodes.csv of the evaluation run without a stop."""
    out = tmp_path_factory.mktemp("uninterrupted") / "eval"
    assert script_module("evaluate").main([*EVAL, "--out", str(out)]) == 0
    return read_episodes(out / "episodes.csv")


@pytest.mark.parametrize(
    "signum, point",
    [(signal.SIGINT, "after the first episode"), (signal.SIGTERM, "before any episode")],
    ids=["SIGINT-after-first-episode", "SIGTERM-before-any-episode"],
)
@pytest.mark.slow
def test_an_interrupted_evaluation_resumes_to_the_same_episodes(signum, point, uninterrupted, command_of, tmp_path):
    out = tmp_path / "eval"
    child = Child("evaluate", [*EVAL, "--out", str(out)], tmp_path)
    if point == "before any episode":
        child.wait_for(lambda: "maps:" in child.err.read_text())
    else:
        csv_path = out / "episodes.csv"
        child.wait_for(lambda: csv_path.is_file() and len(csv_path.read_text().splitlines()) >= 2)
    status, last = child.stop(signum)
    assert status == STATUS[signum], child.text()
    assert last.startswith(
        f"interrupted by {signal.Signals(signum).name}; to continue, rerun: python scripts/evaluate.py"
    )
    assert "finished episodes are kept" in last
    assert temporaries(tmp_path) == []
    kept = read_episodes(out / "episodes.csv") if (out / "episodes.csv").is_file() else []
    assert len(kept) < 8
    if point == "after the first episode":
        assert len(kept) >= 1

    assert command_of("evaluate").main(rerun_args(last, "evaluate")) == 0
    rows = read_episodes(out / "episodes.csv")
    assert without_timing(rows) == without_timing(uninterrupted)
    for row in kept:  # what was finished before the stop is kept as it was, not run again
        assert next(r for r in rows if (r["agent"], r["episode"]) == (row["agent"], row["episode"])) == row


# --- train ------------------------------------------------------------------------------------

TRAIN = [
    "--steps",
    "4096",
    "--n-envs",
    "2",
    "--checkpoint-every",
    "128",
    "--env-kwargs",
    '{"max_steps": 30}',
    "--no-progress",
]
NO_EVAL = ["--eval-every", "100000"]  # the subprocess runs: their stops fall outside any evaluation
EVALS = ["--eval-every", "256", "--eval-episodes", "1"]


@pytest.mark.slow
def test_a_training_stopped_by_sigint_keeps_a_checkpoint_and_resumes_from_it(command_of, tmp_path, capsys):
    out = tmp_path / "run"
    child = Child("train", [*TRAIN, *NO_EVAL, "--out", str(out)], tmp_path)
    child.wait_for(lambda: (out / "checkpoints" / "model_128_steps.zip").is_file())
    status, last = child.stop(signal.SIGINT)
    assert status == 130
    assert last.startswith("interrupted by SIGINT; to continue, rerun: python scripts/train.py") and "--resume" in last
    assert temporaries(tmp_path) == []
    stopped = latest_checkpoint(out)
    assert stopped is not None and 128 <= stopped[1] < 4096
    assert f"saved {stopped[0]}" in child.err.read_text()  # the checkpoint of the moment it stopped
    args = rerun_args(last, "train")
    args[args.index("--steps") + 1] = str(stopped[1] + 256)  # a short resumed session is enough here
    assert command_of("train").main(args) == 0
    assert f"from {stopped[0]} ({stopped[1]} steps trained)" in capsys.readouterr().err
    assert latest_checkpoint(out)[1] >= stopped[1] + 256 and (out / "model.zip").is_file()


@pytest.mark.slow
def test_a_training_stopped_by_sigterm_at_its_start_resumes_with_the_command_it_prints(command_of, tmp_path):
    out = tmp_path / "run"
    child = Child("train", [*TRAIN, *NO_EVAL, "--out", str(out)], tmp_path)
    child.wait_for(lambda: "maps:" in child.err.read_text())
    status, last = child.stop(signal.SIGTERM)
    assert status == 143 and "--resume" in last
    assert temporaries(tmp_path) == []
    args = rerun_args(last, "train")
    args[args.index("--steps") + 1] = "256"
    assert command_of("train").main(args) == 0
    assert latest_checkpoint(out)[1] >= 256  # PPO ends on a whole rollout: beyond 256 if resumed inside one


def test_a_signal_during_an_evaluation_stops_it_and_one_during_a_save_waits_for_it(command_of, tmp_path, monkeypatch):
    """In-process: the signal is sent from inside SB3's callbacks, where files are saved."""
    train = command_of("train")
    out = tmp_path / "run"
    sent = []
    evaluation_step = training._Evaluations._log_success_callback

    def signal_during_evaluation(self, locals_, globals_):
        if not sent:
            sent.append(self.num_timesteps)
            os.kill(os.getpid(), signal.SIGTERM)  # held: the callbacks run with signals deferred
        evaluation_step(self, locals_, globals_)  # its interruption point raises it

    monkeypatch.setattr(training._Evaluations, "_log_success_callback", signal_during_evaluation)
    assert train.main([*TRAIN, *EVALS, "--out", str(out)]) == 143
    assert sent == [256]
    assert not (out / "eval" / "evaluations.npz").exists()  # the interrupted evaluation, the first, is not recorded
    assert latest_checkpoint(out)[1] == 256 and temporaries(tmp_path) == []

    monkeypatch.undo()
    save = training._save_checkpoint
    calls = []

    def signal_during_save(model, run, algo):
        calls.append(model.num_timesteps)
        if len(calls) == 1:
            os.kill(os.getpid(), signal.SIGINT)  # arrives in the middle of the save
        return save(model, run, algo)

    monkeypatch.setattr(training, "_save_checkpoint", signal_during_save)
    args = [*TRAIN, *EVALS, "--out", str(out), "--resume"]
    args[args.index("--steps") + 1] = "1024"
    assert train.main(args) == 130
    assert calls[0] == 384 and training.checkpoint_problem(out / "checkpoints" / "model_384_steps.zip") is None
    assert latest_checkpoint(out)[1] == 384 and temporaries(tmp_path) == []


def test_deferred_blocks_hold_a_signal_until_they_end_or_reach_an_interruption_point():
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with stop_signals():
        with pytest.raises(Interrupted) as stop:
            with deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                finished = True
        assert finished and stop.value.exit_status == 143
        with pytest.raises(Interrupted) as stop:
            with deferred():
                os.kill(os.getpid(), signal.SIGINT)
                interruption_point()
                pytest.fail("the interruption point did not raise")
        assert stop.value.signal_name == "SIGINT" and stop.value.exit_status == 130
        with deferred():
            interruption_point()  # nothing pending: nothing raised
    assert {s: signal.getsignal(s) for s in before} == before  # the handlers are given back


# --- map_log ----------------------------------------------------------------------------------


MAP_LOG = ["--ism", "exact,logodds", "--max-range-m", "8"]


@pytest.fixture(scope="module")
def long_log(tmp_path_factory) -> tuple[Path, Path]:
    """A CARMEN log long enough that mapping it takes a moment (its 24 scans four times), and the
    folder of its maps made without a stop."""
    log, _, _ = simulated_log(24)
    lines = [flaser(np.where(np.isinf(r), 81.83, r), pose=tuple(p)) for p, r in zip(log.poses, log.ranges_m)]
    folder = tmp_path_factory.mktemp("log")
    path = folder / "sim.log"
    path.write_text("".join(lines * 4))
    assert script_module("map_log").main([str(path), *MAP_LOG, "--out", str(folder / "reference")]) == 0
    return path, folder / "reference"


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_an_interrupted_log_mapping_reruns_to_the_same_maps(signum, long_log, command_of, tmp_path):
    log, reference = long_log
    out = tmp_path / "maps"
    child = Child("map_log", [str(log), *MAP_LOG, "--out", str(out)], tmp_path)
    if signum == signal.SIGINT:  # while the first map is made
        child.wait_for(lambda: "mapping" in child.out.read_text())
    else:  # after the first map is written, while the second is made
        child.wait_for(lambda: (out / "sim_exact.png").is_file())
    status, last = child.stop(signum)
    assert status == STATUS[signum] and "made again from the start" in last, child.text()
    assert temporaries(tmp_path) == [] and not (out / "sim_side_by_side.png").exists()
    assert command_of("map_log").main(rerun_args(last, "map_log")) == 0
    for method in ("exact", "logodds"):
        assert OccupancyGrid.load(out / f"sim_{method}.npz") == OccupancyGrid.load(reference / f"sim_{method}.npz")
