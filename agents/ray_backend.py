"""Ray for evaluations and training: one connection per run, and each episode as a Ray task.

Ray is an optional extra (``pip install -e ".[ray]"``); nothing here imports it before a run asks
for it, and a run that asks without it installed is told how to install it.

**Connecting** (:func:`ray_session`): a process already connected (``ray.init`` called before) keeps
its connection; ``address=None`` starts a private local instance for the run (``num_cpus`` CPUs, no
dashboard, shut down at the end), even when ``RAY_ADDRESS`` is set or a cluster runs on this
machine (Ray's own ``ray.init()`` would join those); ``"auto"`` or ``"ray://host:port"`` joins a running cluster
(README: Parallel and distributed evaluation). A local instance is started with two environment
variables set in this process unless they are set already: ``RAY_USAGE_STATS_ENABLED=0`` (no
usage report leaves the machine, no prompt), and ``RAY_AUTH_TOKEN``, a fresh random token when the
user has none (neither that variable, ``RAY_AUTH_TOKEN_PATH`` nor ``~/.ray/auth_token``): Ray 2.61
runs with token authentication and would otherwise write a token into the home folder, which a
sandbox may not allow. Workers' log lines stay in Ray's session logs (``/tmp/ray/session_latest/logs``),
so the run's progress bar stays one line; an episode's error comes back with its outcome.

**Tasks** (:func:`run_on_ray`): each ``(agent, episode)`` is one task of one CPU, spread over the
nodes, with the run's :class:`agents.workers.EvalSpec` put into the object store once. A worker
process keeps the env and agents it made between tasks (the PPO model is loaded once per worker).
Ray retries a task whose worker process or node dies (up to
:data:`agents.process_pool.MAX_ATTEMPTS` attempts in all); the results come back to this process,
which alone writes files, so a lost worker costs the episode it ran and nothing else.
"""

from __future__ import annotations

import logging
import os
import secrets
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from agents.process_pool import MAX_ATTEMPTS
from agents.workers import EvalSpec, Outcome, run_task

__all__ = ["INSTALL_HINT", "connect_ray", "import_ray", "local_instance_environment", "ray_session", "run_on_ray"]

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
    has_token = os.environ.get("RAY_AUTH_TOKEN") or os.environ.get("RAY_AUTH_TOKEN_PATH")
    if not has_token and not (Path.home() / ".ray" / "auth_token").is_file():
        os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)


def connect_ray(address: str | None = None, num_cpus: int | None = None, what: str = "backend='ray'") -> bool:
    """Connect this process to Ray unless it is connected: a new local instance (``address=None``,
    ``num_cpus`` CPUs, default every CPU) or a cluster (``"auto"``, ``"ray://host:port"``).

    :return: whether a connection was made here (its maker closes it with ``ray.shutdown()``).
    """
    ray = import_ray(what)
    if ray.is_initialized():
        return False
    if address is None:
        local_instance_environment()
        ray.init(
            address="local",  # a private instance, even with RAY_ADDRESS set or a `ray start` cluster here
            num_cpus=num_cpus or os.cpu_count() or 1,
            include_dashboard=False,
            log_to_driver=False,
            logging_level=logging.WARNING,
        )
    else:
        ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
    return True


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
            ray.shutdown()


def _node() -> str:
    import ray

    return f"node {ray.get_runtime_context().get_node_id()[:8]}, pid {os.getpid()}"


def _episode_task(spec: EvalSpec, name: str, episode: int) -> Outcome:
    """One episode in a Ray worker process (the task's body)."""
    return run_task(spec, name, episode, where=_node())


def run_on_ray(
    spec: EvalSpec,
    tasks: list[tuple[str, int]],
    workers: int | None = None,
    address: str | None = None,
    log: Callable[[str], None] | None = None,
) -> Iterator[Outcome]:
    """Run ``tasks`` as Ray tasks; yield each outcome as it comes, in any order.

    At most twice the cluster's CPUs (or ``workers``) tasks are submitted at once, so that a stop
    cancels little and memory stays bounded on a run of thousands of episodes. Closing the
    generator (Ctrl-C, an error) cancels the tasks in flight.

    :param spec: the evaluation.
    :param tasks: ``(agent, episode)`` pairs.
    :param workers: CPUs of the local instance started for the run; on a cluster, tasks at once
        (None: every CPU).
    :param address: see :func:`ray_session`.
    :param log: where the nodes that ran the episodes are said at the end (None: nowhere).
    """
    with ray_session(address, workers) as ray:
        remote = ray.remote(num_cpus=1, max_retries=MAX_ATTEMPTS - 1, retry_exceptions=False)(_episode_task)
        remote = remote.options(scheduling_strategy="SPREAD")
        cpus = int(ray.cluster_resources().get("CPU", 1))
        window = workers if workers is not None and address is not None else 2 * max(cpus, 1)
        spec_ref = ray.put(spec)
        pending = list(reversed(tasks))
        in_flight: dict[Any, tuple[str, int]] = {}
        nodes: dict[str, int] = {}
        try:
            while pending or in_flight:
                while pending and len(in_flight) < window:
                    task = pending.pop()
                    in_flight[remote.remote(spec_ref, *task)] = task
                ready, _ = ray.wait(list(in_flight), num_returns=1)
                for ref in ready:
                    task = in_flight.pop(ref)
                    try:
                        outcome = ray.get(ref)
                    except ray.exceptions.RayError as err:  # its worker or node died MAX_ATTEMPTS times
                        outcome = Outcome(*task, error=f"Ray gave up after {MAX_ATTEMPTS} attempts: {err}")
                    node = outcome.where.split(",")[0]
                    nodes[node] = nodes.get(node, 0) + 1
                    yield outcome
        finally:
            for ref in in_flight:
                ray.cancel(ref, force=True)
        if log is not None and nodes:
            log("ray: " + ", ".join(f"{n} episodes on {node}" for node, n in sorted(nodes.items())))
