"""The ``local`` back end: this machine's cores.

Jobs run side by side in ``workers`` spawned processes (default one per core, so no core
waits while another runs a job's Python part), each job with its own batch simulation of
``threads`` threads; with one worker (or one job) it runs in this process on every core.
A worker process that dies (killed, out of memory, a crash in native code) breaks the
pool: a new pool is started and the jobs that were running are started again, up to
:data:`~locoadapt.parallel.MAX_ATTEMPTS` times each. At most one job per worker is handed
out at a time, so only the jobs that were running count an attempt.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from locoadapt.parallel.base import MAX_ATTEMPTS, Outcome
from locoadapt.parallel.worker import Worker

_WORKER: Worker | None = None


PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal a process gets when its parent dies (Linux)."""
PARENT_POLL_S = 1.0
"""How often a worker checks that its parent still lives (where prctl is not there)."""


def _die_with_parent(parent_pid: int) -> None:
    """Make this worker process end when the sweep's process ends, however it ends (even
    by SIGKILL, which runs no cleanup): on Linux the kernel sends SIGKILL at the parent's
    death (``PR_SET_PDEATHSIG``); everywhere a daemon thread also watches the parent's
    PID and exits when this process is re-parented. Ctrl-C at the terminal reaches the
    whole process group: the workers ignore it and let the sweep's process stop them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:          # the parent died before the prctl
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="locoadapt-parent-watch", daemon=True).start()


def _init_worker(threads: int, parent_pid: int | None = None) -> None:
    global _WORKER
    if parent_pid is not None:
        _die_with_parent(parent_pid)
    _WORKER = Worker(threads=threads)


def _kill_workers(pool: ProcessPoolExecutor) -> None:
    """SIGKILL every worker process of ``pool`` (a sweep that is stopped does not wait for
    the configurations they were running; those run again on ``--resume``)."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        with contextlib.suppress(OSError, ValueError, AttributeError):
            proc.kill()
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        with contextlib.suppress(OSError, ValueError, AttributeError, AssertionError):
            proc.join(timeout=5)


def _run(fn: Callable[[Any, int], Any], job: Any) -> tuple[Any, float, str]:
    assert _WORKER is not None
    return _WORKER.run(fn, job)


class LocalBackend:
    """``workers`` processes (0 = one per core) of ``threads`` threads each (0 = the cores
    shared out among the workers)."""

    name = "local"

    def __init__(self, workers: int = 0, threads: int = 0, max_attempts: int = MAX_ATTEMPTS):
        if workers < 0 or threads < 0:
            raise ValueError("workers and threads must be >= 0")
        self.cores = os.cpu_count() or 1
        self.workers = workers or self.cores
        self.threads = threads
        self.max_attempts = max_attempts

    @property
    def slots(self) -> int:
        return self.workers

    def _threads_per_worker(self, n_workers: int) -> int:
        return self.threads or max(1, self.cores // n_workers)

    def map_unordered(self, fn: Callable[[Any, int], Any], jobs: Sequence[Any]
                      ) -> Iterator[Outcome]:
        n_workers = min(self.workers, len(jobs))
        if n_workers <= 1:
            worker = Worker(threads=self._threads_per_worker(1))
            for i, job in enumerate(jobs):
                value, wall, name = worker.run(fn, job)
                yield Outcome(i, value, wall_s=wall, worker=name)
            return
        yield from self._pool_map(fn, jobs, n_workers)

    def _pool_map(self, fn, jobs, n_workers: int) -> Iterator[Outcome]:
        threads = self._threads_per_worker(n_workers)
        todo = list(range(len(jobs)))[::-1]          # pop() takes the next in order
        attempts = [0] * len(jobs)
        ctx = multiprocessing.get_context("spawn")
        initargs = (threads, os.getpid())
        pool = ProcessPoolExecutor(n_workers, mp_context=ctx, initializer=_init_worker,
                                   initargs=initargs)
        running: dict[Future, int] = {}

        def lost(i: int) -> Outcome | None:
            """Job ``i`` died with its pool: its failure after the last attempt, else None
            (it goes back in the queue)."""
            if attempts[i] >= self.max_attempts:
                return Outcome(i, error=f"worker process died {attempts[i]} times",
                               attempts=attempts[i])
            todo.append(i)
            return None

        try:
            while todo or running:
                broken = False
                while todo and len(running) < n_workers:
                    i = todo.pop()
                    try:
                        fut = pool.submit(_run, fn, jobs[i])
                    except BrokenProcessPool:       # a worker died since the last result
                        todo.append(i)
                        broken = True
                        break
                    attempts[i] += 1
                    running[fut] = i
                if not broken:
                    wait(running, return_when=FIRST_COMPLETED)
                for fut in [f for f in running if f.done()]:
                    i = running.pop(fut)
                    try:
                        value, wall, name = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        if (failed := lost(i)) is not None:
                            yield failed
                        continue
                    yield Outcome(i, value, attempts=attempts[i], wall_s=wall, worker=name)
                if broken:
                    # a broken pool has stopped all its workers: what was running runs again
                    for fut, i in running.items():
                        fut.cancel()
                        if (failed := lost(i)) is not None:
                            yield failed
                    running.clear()
                    pool.shutdown(wait=True, cancel_futures=True)
                    pool = ProcessPoolExecutor(n_workers, mp_context=ctx,
                                               initializer=_init_worker, initargs=initargs)
        except BaseException:       # Ctrl-C, SIGTERM, SIGHUP, the caller stopped iterating
            _kill_workers(pool)
            raise
        finally:
            # wait even when stopped (the workers are dead by now): the pool's manager
            # thread then ends here, and the pool's queues are freed in this thread. Left
            # to that thread, their semaphores are unlinked while the process exits, and
            # multiprocessing's resource tracker warns of a "leaked semaphore" on stderr.
            pool.shutdown(wait=True, cancel_futures=True)

    def rollout_engine(self, engine: Any) -> Any:
        """Today's batched engine, unchanged: every rollout of an iteration in one batch."""
        return engine

    def close(self) -> None:
        return None
