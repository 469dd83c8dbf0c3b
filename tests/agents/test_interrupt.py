"""agents.common.interrupt in-process: a signal that strikes inside a finaliser is not lost."""

from __future__ import annotations

import gc
import signal
import sys
import time

import pytest

from agents.common.interrupt import Interrupted, stop_signals


class _SignalledOnDelete:
    """Sends SIGTERM from its finaliser, then runs more Python there, so that the handler's
    exception is raised inside ``__del__``, as it was inside llvmlite's during a numba compile."""

    def __del__(self) -> None:
        signal.raise_signal(signal.SIGTERM)
        sum(range(1000))


def test_a_signal_inside_a_finaliser_still_stops_the_run(monkeypatch):
    dropped: list[BaseException | None] = []
    monkeypatch.setattr(sys, "unraisablehook", lambda args: dropped.append(args.exc_value))
    reached_after = False
    with pytest.raises(Interrupted) as caught:
        with stop_signals():
            _SignalledOnDelete()  # deleted at once: the signal strikes in its __del__
            gc.collect()
            for _ in range(5000):  # the signal, sent again, is raised here
                time.sleep(0.001)
            reached_after = True
    assert caught.value.signum == signal.SIGTERM and caught.value.exit_status == 143
    assert not reached_after
    assert dropped == []  # not handed on to be printed and dropped
    assert sys.unraisablehook is not None and sys.unraisablehook.__name__ == "<lambda>"  # restored


def test_other_unraisable_exceptions_go_to_the_previous_hook(monkeypatch):
    dropped: list[BaseException | None] = []
    monkeypatch.setattr(sys, "unraisablehook", lambda args: dropped.append(args.exc_value))

    class Broken:
        def __del__(self) -> None:
            raise RuntimeError("a finaliser's own error")

    with stop_signals():
        Broken()
        gc.collect()
    assert [type(e) for e in dropped] == [RuntimeError]


@pytest.mark.parametrize(
    ("argv0", "rerun"),
    [
        ("/venv/bin/exactmap-train", "exactmap-train --steps 10 --resume"),
        ("scripts/train.py", "python scripts/train.py --steps 10 --resume"),
    ],
)
def test_the_rerun_hint_names_the_command_as_it_was_started(monkeypatch, capsys, argv0, rerun):
    from agents.common.interrupt import interruptible

    @interruptible("train.py", "the checkpoints are kept", add=("--resume",))
    def main(argv=None):
        raise Interrupted(signal.SIGTERM)

    monkeypatch.setattr(sys, "argv", [argv0, "--steps", "10"])
    assert main() == 143
    assert f"to continue, rerun: {rerun} (the checkpoints are kept)" in capsys.readouterr().err
