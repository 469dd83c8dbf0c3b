"""Local worker processes for an evaluation (``--workers N``): the default parallel backend,
standard library only.

Each worker is a process with a pipe of its own, through which it gets one ``(agent, episode)``
task at a time and sends back its :class:`agents.parallel.spec.Outcome`. A pipe per worker, rather than
one shared queue, keeps the others' messages whole when one worker dies mid-send. A worker that
dies (killed, out of memory) costs a retry of the task it held, on a fresh worker; a task whose
worker dies :data:`agents.parallel.spec.MAX_ATTEMPTS` times is reported as failed. Workers ignore SIGINT: the parent
handles Ctrl-C (or SIGTERM) and stops them, so nothing they hold reaches the results.

Workers start by ``forkserver`` where the platform has it (the server imports this package and
runs a short episode once, :mod:`agents.parallel.forkserver_warmup`, and every worker forks from it,
before any numba or torch thread pool exists: numba's OpenMP layer is not fork-safe once
started), else by ``spawn``.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
from collections import deque
from collections.abc import Iterator
from multiprocessing.connection import Connection, wait
from typing import Any

from agents.parallel.spec import MAX_ATTEMPTS, EvalSpec, Outcome, run_task

__all__ = ["run_in_processes"]


def _context() -> Any:
    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        # Imported once in the server, inherited by every worker: torch, numba, the agents and the
        # single-env kernels, loaded by a short episode (agents.parallel.forkserver_warmup).
        ctx.set_forkserver_preload(["agents.parallel.spec", "agents.parallel.forkserver_warmup"])
        return ctx
    return mp.get_context("spawn")


def _worker_main(conn: Connection, spec: EvalSpec) -> None:
    """A worker's loop: a task in, its outcome out, until the parent sends None or goes away."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole process group; the parent decides
    # The worker starts no process of its own. Under the forkserver's start method, numba's thread
    # pool takes a named semaphore for its start-up lock, and a worker killed while holding it left
    # the resource tracker's "leaked semaphore" warning; under "fork" the lock has no name.
    mp.set_start_method("fork", force=True)
    where = f"pid {mp.current_process().pid}"
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        name, episode = task
        conn.send(run_task(spec, name, episode, where=where))


class _Worker:
    """One worker process, its end of the pipe, and the task it holds."""

    def __init__(self, ctx: Any, spec: EvalSpec, task: tuple[str, int]) -> None:
        self.conn, child = ctx.Pipe()
        # The first task is in the pipe before the process exists: a live worker always holds one.
        self.conn.send(task)
        self.task: tuple[str, int] | None = task
        self.process = ctx.Process(target=_worker_main, args=(child, spec), daemon=True)
        self.process.start()
        child.close()

    def give(self, task: tuple[str, int] | None) -> None:
        self.task = task
        try:
            self.conn.send(task)
        except OSError:  # it died after its last message: its sentinel says so next, and the task is retried
            pass

    def stop(self, kill: bool) -> None:
        if kill:
            self.process.kill()
        self.process.join(timeout=None if kill else 5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


def run_in_processes(spec: EvalSpec, tasks: list[tuple[str, int]], workers: int, log: Any = None) -> Iterator[Outcome]:
    """Run ``tasks`` on ``workers`` local processes; yield each outcome as it comes, in any order.

    Closing the generator (the caller's Ctrl-C, an error) kills the workers at once.

    :param spec: the evaluation.
    :param tasks: ``(agent, episode)`` pairs.
    :param workers: processes at most.
    :param log: where a worker's death is said (None: nowhere).
    """
    ctx = _context()
    pending = deque(tasks)
    attempts: dict[tuple[str, int], int] = {}
    pool: list[_Worker] = []
    finished = False
    answered = False  # has any worker sent an outcome: deaths before that mean workers cannot start here
    deaths = 0
    try:
        while pending and len(pool) < workers:
            pool.append(_Worker(ctx, spec, pending.popleft()))
        while pool:
            ready = set(wait([w.conn for w in pool] + [w.process.sentinel for w in pool]))
            for worker in list(pool):
                message = None
                if worker.conn in ready or worker.process.sentinel in ready:
                    try:
                        message = worker.conn.recv() if worker.conn.poll() else None
                    except (EOFError, OSError):  # died mid-send: the partial message is dropped with it
                        message = None
                if message is not None:
                    answered = True
                    # Its next task first: the worker runs it while this process saves the outcome.
                    worker.give(pending.popleft() if pending else None)
                    if worker.task is None:
                        pool.remove(worker)
                        worker.stop(kill=False)
                    yield message
                elif worker.process.sentinel in ready:
                    pool.remove(worker)
                    lost, code = worker.task, worker.process.exitcode
                    worker.stop(kill=True)
                    if lost is None:
                        continue
                    attempts[lost] = attempts.get(lost, 0) + 1
                    deaths += 1
                    if not answered and deaths >= MAX_ATTEMPTS:
                        raise RuntimeError(
                            f"{deaths} worker processes died before finishing any episode (last exit code {code}): "
                            "they cannot start here; see their error above. A script that calls evaluate() with "
                            "workers > 1 must guard its top level with `if __name__ == '__main__':`"
                        )
                    if log is not None:
                        log(f"worker {worker.process.pid} died (exit code {code}) during {lost[0]} episode {lost[1]}")
                    if attempts[lost] >= MAX_ATTEMPTS:
                        yield Outcome(*lost, error=f"its worker process died {MAX_ATTEMPTS} times (exit code {code})")
                    else:
                        pending.appendleft(lost)  # retried first, on a fresh worker
                    if pending:
                        pool.append(_Worker(ctx, spec, pending.popleft()))
        finished = True
    finally:
        for worker in pool:
            worker.stop(kill=not finished)
