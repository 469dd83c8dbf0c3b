"""Atomic file writes: the one implementation every package and script saves through.

A file is written to a temporary name beside its target, flushed to the disk, and renamed over the
target, so a reader (or a rerun after Ctrl-C, a SIGTERM or a power loss) finds either the old file
or the new one whole, never a half-written one. A write that fails or is interrupted removes its
temporary file.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

__all__ = ["temporary_name", "write_atomic", "write_text_atomic"]


def temporary_name(path: str | os.PathLike[str]) -> Path:
    """The temporary file :func:`write_atomic` writes ``path`` through: ``name.tmp.suffix`` beside it.

    It keeps the suffix, so writers that choose a format or append an extension from it (numpy,
    matplotlib, Pillow, SB3) behave as for ``path`` itself.
    """
    path = Path(path)
    return path.with_name(f"{path.stem}.tmp{path.suffix}")


def _fsync(path: Path) -> None:
    """Flush ``path`` (a file, or a folder's entries) to the disk; a no-op where the OS cannot."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # folders cannot be fsynced on some systems (Windows); the rename is still atomic
        pass
    finally:
        os.close(fd)


def write_atomic(path: str | os.PathLike[str], write: Callable[[Path], object]) -> Path:
    """``write(tmp)`` to :func:`temporary_name` of ``path``, then rename it over ``path``.

    The temporary file is flushed before the rename and the folder after it, so that a power loss
    leaves the old file or the new one, not a truncated one. Any exception (``KeyboardInterrupt``
    too) removes the temporary file and propagates.

    :return: ``path`` as a :class:`~pathlib.Path`.
    """
    path = Path(path)
    tmp = temporary_name(path)
    try:
        write(tmp)
        _fsync(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync(path.parent)
    return path


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """``path.write_text(text)`` (UTF-8), atomically."""
    return write_atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))
