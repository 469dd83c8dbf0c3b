"""Each episode of an evaluation as a Ray task.

Ray is an optional extra (``pip install -e ".[ray]"``), imported when a run asks for it.

Connections are :mod:`agents.common.raycluster`'s.

**Tasks** (:func:`run_on_ray`): each ``(agent, episode)`` is one task of one CPU, spread over the
nodes, with the run's :class:`agents.parallel.spec.EvalSpec` put into the object store once. A worker
process keeps the env and agents it made between tasks (the PPO model is loaded once per worker).
A task whose worker process or node dies is submitted again (up to
:data:`agents.parallel.processes.MAX_ATTEMPTS` attempts in all), with a line that names the
failure; the results come back to this process, which alone writes files, so a lost worker costs
the episode it ran and nothing else.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from typing import Any

from agents.common.raycluster import ray_session
from agents.parallel.spec import MAX_ATTEMPTS, EvalSpec, Outcome, run_task

__all__ = ["run_on_ray"]


def _node() -> str:
    import ray

    return f"node {ray.get_runtime_context().get_node_id()[:8]}, pid {os.getpid()}"


def _episode_task(spec: EvalSpec, name: str, episode: int) -> Outcome:
    """One episode in a Ray worker process (the task's body)."""
    return run_task(spec, name, episode, where=_node())


def _cause(err: BaseException) -> str:
    """A Ray failure in one line: its kind and the first sentence of its message."""
    text = " ".join(str(err).split())
    first = text.split(". ")[0].rstrip(".")
    return f"{type(err).__name__}: {first[:200]}" if first else type(err).__name__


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
        # Retried here, not by Ray (max_retries=0), so that the retry line names the cause (Ray's own
        # ends in an empty "Error:").
        remote = ray.remote(num_cpus=1, max_retries=0, retry_exceptions=False)(_episode_task)
        remote = remote.options(scheduling_strategy="SPREAD")
        attempts: dict[tuple[str, int], int] = {}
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
                    except ray.exceptions.RayError as err:  # its worker or node died
                        attempts[task] = attempts.get(task, 0) + 1
                        cause = _cause(err)
                        if attempts[task] < MAX_ATTEMPTS:
                            if log is not None:
                                log(f"ray: {task[0]} episode {task[1]} failed ({cause}); retrying, attempt "
                                    f"{attempts[task] + 1} of {MAX_ATTEMPTS}")  # fmt: skip
                            pending.append(task)  # the next one submitted
                            continue
                        outcome = Outcome(*task, error=f"Ray gave up after {MAX_ATTEMPTS} attempts: {cause}")
                    node = outcome.where.split(",")[0]
                    nodes[node] = nodes.get(node, 0) + 1
                    yield outcome
        finally:
            for ref in in_flight:
                ray.cancel(ref, force=True)
        if log is not None and nodes:
            log("ray: " + ", ".join(f"{n} episodes on {node}" for node, n in sorted(nodes.items())))
