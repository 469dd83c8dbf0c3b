"""Connecting to Ray, once per run, for the evaluation tasks (:mod:`agents.parallel.ray_tasks`) and
the env actors of training (:mod:`agents.rl.ray_vec_env`).

Ray is an optional extra (``pip install -e ".[ray]"``); nothing here imports it before a run asks
for it, and a run that asks without it installed is told how to install it.

**Connecting** (:func:`ray_session`): a process already connected (``ray.init`` called before) keeps
its connection; ``address=None`` starts a private local instance for the run (``num_cpus`` CPUs, no
web dashboard, shut down at the end and its session folder under ``/tmp/ray`` removed), even when
``RAY_ADDRESS`` is set or a cluster runs on this machine (Ray's own ``ray.init()`` would join
those); ``"auto"`` or ``"ray://host:port"`` joins a running cluster (docs: parallel.md). A local
instance is started with two environment variables set in this process unless they are set already:
``RAY_USAGE_STATS_ENABLED=0`` (no usage report leaves the machine, no prompt), and
``RAY_AUTH_TOKEN``, a fresh random token when the user has none (neither that variable,
``RAY_AUTH_TOKEN_PATH`` nor ``~/.ray/auth_token``): Ray 2.61 runs with token authentication and
would otherwise write a token into the home folder, which a sandbox may not allow. Workers' log
lines stay in the session's logs while it runs, so the run's progress bar stays one line; an
episode's error comes back with its outcome. Where the output is not a terminal, the lines Ray
prints itself (a worker that died) carry no colour codes (``RAY_COLOR_PREFIX=0``). Ray always starts
its minimal API server (``dashboard.py --minimal``, which serves its state and job APIs, not the web
page), also without the dashboard.
"""

from __future__ import annotations

import logging
import os
import secrets
import shutil
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = [
    "INSTALL_HINT",
    "connect_ray",
    "disconnect_ray",
    "import_ray",
    "local_instance_environment",
    "plain_output",
    "ray_session",
]

INSTALL_HINT = "pip install -e '.[ray]' (in a clone of exactmap) or pip install 'ray>=2.40,<3'"


def import_ray(what: str = "backend='ray'") -> Any:
    """The ``ray`` module, or a ``ValueError`` that says ``what`` needs it and how to install it."""
    try:
        import ray
    except ImportError:
        raise ValueError(f"{what} needs Ray, which is not installed: {INSTALL_HINT}") from None
    return ray


def local_instance_environment() -> None:
    """The environment variables a local instance needs in a sandbox (module docstring)."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    plain_output()
    has_token = os.environ.get("RAY_AUTH_TOKEN") or os.environ.get("RAY_AUTH_TOKEN_PATH")
    if not has_token and not (Path.home() / ".ray" / "auth_token").is_file():
        os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)


def plain_output() -> None:
    """No colour codes in the lines Ray prints in this process where its output is not a terminal
    (``RAY_COLOR_PREFIX=0``, unless set already): a log file gets text."""
    if not (sys.stdout.isatty() and sys.stderr.isatty()):
        os.environ.setdefault("RAY_COLOR_PREFIX", "0")


def connect_ray(address: str | None = None, num_cpus: int | None = None, what: str = "backend='ray'") -> bool:
    """Connect this process to Ray unless it is connected: a new local instance (``address=None``,
    ``num_cpus`` CPUs, default every CPU) or a cluster (``"auto"``, ``"ray://host:port"``).

    :return: whether a connection was made here (its maker closes it with :func:`disconnect_ray`).
    """
    ray = import_ray(what)
    if ray.is_initialized():
        return False
    if address is None:
        local_instance_environment()
        context = ray.init(
            address="local",  # a private instance, even with RAY_ADDRESS set or a `ray start` cluster here
            num_cpus=num_cpus or os.cpu_count() or 1,
            include_dashboard=False,
            log_to_driver=False,
            logging_level=logging.WARNING,
        )
        _local_sessions.append(Path(context.address_info["session_dir"]))
    else:
        plain_output()
        ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
    return True


#: The session folders of the private local instances this process started and has not stopped.
_local_sessions: list[Path] = []


def disconnect_ray() -> None:
    """Close the connection :func:`connect_ray` made (``ray.shutdown()``); a private local
    instance's session folder (logs, sockets, spilled objects) goes with it, and Ray's
    ``session_latest`` link to it, so runs leave nothing in /tmp/ray."""
    import_ray().shutdown()
    while _local_sessions:
        folder = _local_sessions.pop()
        latest = folder.parent / "session_latest"
        if latest.is_symlink() and latest.resolve() == folder.resolve():
            latest.unlink(missing_ok=True)
        shutil.rmtree(folder, ignore_errors=True)


@contextmanager
def ray_session(address: str | None = None, num_cpus: int | None = None, what: str = "backend='ray'") -> Iterator[Any]:
    """The ``ray`` module, connected for the block (:func:`connect_ray`); a connection made here is
    closed (and a local instance stopped) when the block ends."""
    owned = connect_ray(address, num_cpus, what)
    ray = import_ray(what)
    try:
        yield ray
    finally:
        if owned:
            disconnect_ray()
