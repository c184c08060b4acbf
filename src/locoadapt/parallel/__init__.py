"""Execution back ends: where the configurations of a sweep and the rollouts of a learning
iteration run.

One interface (:class:`Backend`), two back ends:

- :class:`~locoadapt.parallel.local.LocalBackend` (``local``): this machine. Jobs run side
  by side in worker processes (one per core by default), each with its own batch
  simulation; one worker runs in this process on all cores. Learning uses today's
  :class:`~locoadapt.learn.rollout.MujocoBatchEngine` unchanged.
- :class:`~locoadapt.parallel.ray_backend.RayBackend` (``ray``, extra ``locoadapt[ray]``):
  one long-lived Ray actor per node (a :class:`~locoadapt.parallel.worker.Worker`) that owns
  batch simulations on that node's cores; tasks carry configurations and seeds and return
  metrics. Learning gets a :class:`~locoadapt.parallel.ray_backend.RayRolloutEngine` that
  splits each iteration's batch of rollouts over the actors.

A job is a plain picklable value and ``fn`` a module-level function ``fn(job, threads)``:
what a job computes depends only on the job (its configuration and seeds), never on
which worker ran it or how many threads it had, so every back end gives the same numbers.
A worker that dies is replaced and its jobs are run again (``max_attempts`` in all); a
job that still cannot run comes back as an :class:`Outcome` with an ``error``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from locoadapt.errors import UserError

BACKENDS = ("local", "ray")
MAX_ATTEMPTS = 3
"""How many times a job is started before a dying worker counts as its failure."""


@dataclass(frozen=True)
class Outcome:
    """One finished job: ``index`` into the submitted jobs, ``value`` (what ``fn`` returned;
    None when ``error``), ``error`` (why the job could not run, e.g. its worker died every
    time), the ``attempts`` it took, its run time (s, in the worker) and the worker that
    ran it (``host:pid``)."""

    index: int
    value: Any = None
    error: str | None = None
    attempts: int = 1
    wall_s: float = 0.0
    worker: str = ""


class Backend(Protocol):
    """Runs jobs and learning rollouts (see the module docstring)."""

    name: str

    @property
    def slots(self) -> int:
        """How many jobs run at the same time."""
        ...

    def map_unordered(self, fn: Callable[[Any, int], Any], jobs: Sequence[Any]
                      ) -> Iterator[Outcome]:
        """Run ``fn(job, threads)`` for every job; yield each :class:`Outcome` as it finishes."""
        ...

    def rollout_engine(self, engine: Any) -> Any:
        """A :class:`~locoadapt.learn.rollout.RolloutEngine` that gives exactly what
        ``engine`` (a :class:`~locoadapt.learn.rollout.MujocoBatchEngine`) gives."""
        ...

    def close(self) -> None:
        """Stop the workers (and a Ray runtime this back end started)."""
        ...


def make_backend(name: str = "local", *, ray_address: str | None = None, workers: int = 0,
                 threads: int = 0, actors_per_node: int = 0) -> Backend:
    """The back end ``name``: ``local`` (``workers`` processes, 0 = one per core, with
    ``threads`` threads each, 0 = the cores shared out), or ``ray`` on the runtime at
    ``ray_address`` (``auto``: a local runtime, or the one already running on this machine;
    else a cluster address such as ``HOST:6379``) with ``actors_per_node`` actors per node
    (0: one per CPU of the node)."""
    if name == "local":
        from locoadapt.parallel.local import LocalBackend

        return LocalBackend(workers=workers, threads=threads)
    if name == "ray":
        from locoadapt.parallel.ray_backend import RayBackend

        return RayBackend(address=ray_address or "auto", actors_per_node=actors_per_node)
    raise UserError(f"--backend: expected one of {', '.join(BACKENDS)}, got {name!r}")
