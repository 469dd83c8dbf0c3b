"""Stopping a run cleanly: Ctrl-C (SIGINT) and SIGTERM take the same path, and the script says how to resume.

Every script's ``main`` is wrapped by :func:`interruptible`. While it runs, SIGINT and SIGTERM
raise :class:`Interrupted` (a ``KeyboardInterrupt``) wherever the script is, so the cleanup that
Ctrl-C already ran (``finally`` blocks, the last checkpoint of a training) runs for a ``kill`` or a
job scheduler's stop too. The wrapper then prints one line on stderr, naming the signal and the
command that continues the run, and returns the shell's convention for a run stopped by a signal:
``128 + signal number``, so **130 for SIGINT, 143 for SIGTERM**.

Code that must not be cut in the middle (saving a checkpoint with a library that does not write
atomically) runs inside :func:`deferred`: a signal that arrives there is held and raised when the
block ends, or earlier at an :func:`interruption_point` inside it (the steps of an evaluation
between the saves).

A signal that strikes inside a finaliser (a ``__del__``), where Python prints an exception and
drops it, is sent again from the unraisable-exception hook, so it stops the run once the
finaliser has returned instead of being lost.
"""

from __future__ import annotations

import functools
import os
import shlex
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType

__all__ = ["SIGNALS", "Interrupted", "deferred", "interruptible", "interruption_point", "stop_signals"]

#: The signals that stop a run the way Ctrl-C does.
SIGNALS = (signal.SIGINT, signal.SIGTERM)

_deferring = 0  # depth of nested deferred() blocks
_RESEND_S = 0.01  # delay before a signal dropped in a finaliser is sent again
_pending: list[int] = []  # the signal held by a deferred() block


class Interrupted(KeyboardInterrupt):
    """A run stopped by SIGINT or SIGTERM; ``exit_status`` is ``128 + signum`` (130, 143)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)
        self.signal_name = signal.Signals(signum).name
        self.exit_status = 128 + self.signum


def _handle(signum: int, frame: FrameType | None) -> None:
    if _deferring:
        if not _pending:
            _pending.append(signum)
        return
    raise Interrupted(signum)


def interruption_point() -> None:
    """Raise the signal a :func:`deferred` block holds, if any (a point where stopping is safe)."""
    if _pending:
        signum = _pending.pop()
        raise Interrupted(signum)


@contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block ends (then raise :class:`Interrupted`)."""
    global _deferring
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
    if not _deferring:
        interruption_point()


@contextmanager
def stop_signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` inside the block; the previous handlers after it.

    Signal handlers belong to the main thread: called from another thread, the block changes nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handle) for s in SIGNALS}
    previous_hook = sys.unraisablehook

    def unraisable(hook_args: sys.UnraisableHookArgs) -> None:
        if isinstance(hook_args.exc_value, Interrupted):
            # The signal struck inside a finaliser (a __del__ such as llvmlite's during a numba
            # compilation), where Python prints the exception and drops it. Sent again from here it
            # would strike inside this hook, so a thread sends it a moment later, once the
            # finaliser has returned (and again from here, should it strike one once more).
            resend = threading.Timer(_RESEND_S, os.kill, (os.getpid(), hook_args.exc_value.signum))
            resend.daemon = True
            resend.start()
            return
        previous_hook(hook_args)

    sys.unraisablehook = unraisable
    try:
        yield
    finally:
        sys.unraisablehook = previous_hook
        for s, handler in previous.items():
            signal.signal(s, handler)
        _pending.clear()


def _program(script: str, argv: list[str] | None) -> list[str]:
    """How the interrupted command was started: an installed entry point (``exactmap-train``) by its
    name, anything else as ``python scripts/<script>``."""
    started_as = os.path.basename(sys.argv[0]) if argv is None and sys.argv else ""
    return [started_as] if started_as.startswith("exactmap-") else ["python", f"scripts/{script}"]


def interruptible(
    script: str, note: str, add: tuple[str, ...] = ()
) -> Callable[[Callable[..., int]], Callable[..., int]]:
    """Wrap a script's ``main(argv=None) -> int`` so that SIGINT and SIGTERM stop it cleanly.

    :param script: the script's file name in ``scripts/``, for the command that continues the run
        (an entry point, ``exactmap-train``, is named as it was started).
    :param note: what a rerun keeps or redoes (``"the finished episodes are kept"``).
    :param add: flags the rerun needs and the interrupted command may lack (``("--resume",)``).
    :return: the wrapper: ``main``'s own status, or 130 / 143 after one line on stderr, e.g.
        ``interrupted by SIGTERM; to continue, rerun: python scripts/train.py --out r --resume (...)``.
    """

    def wrap(main: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(main)
        def run(argv: list[str] | None = None) -> int:
            try:
                with stop_signals():
                    return main(argv)
            except Interrupted as stop:
                given = sys.argv[1:] if argv is None else list(argv)
                command = shlex.join([*_program(script, argv), *given, *(a for a in add if a not in given)])
                print(f"interrupted by {stop.signal_name}; to continue, rerun: {command} ({note})", file=sys.stderr)
                return stop.exit_status

        return run

    return wrap
