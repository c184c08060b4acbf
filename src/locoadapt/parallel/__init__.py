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

from collections.abc import Callable

from locoadapt.errors import UserError
from locoadapt.parallel.base import MAX_ATTEMPTS, Backend, Outcome


def _local(*, workers: int, threads: int, **_: object) -> Backend:
    from locoadapt.parallel.local import LocalBackend

    return LocalBackend(workers=workers, threads=threads)


def _ray(*, ray_address: str | None, actors_per_node: int, **_: object) -> Backend:
    from locoadapt.parallel.ray_backend import RayBackend

    return RayBackend(address=ray_address or "auto", actors_per_node=actors_per_node)


BACKEND_FACTORIES: dict[str, Callable[..., Backend]] = {"local": _local, "ray": _ray}
"""Back end name -> factory (keyword arguments of :func:`make_backend`)."""
BACKENDS = tuple(BACKEND_FACTORIES)


def make_backend(name: str = "local", *, ray_address: str | None = None, workers: int = 0,
                 threads: int = 0, actors_per_node: int = 0) -> Backend:
    """The back end ``name``: ``local`` (``workers`` processes, 0 = one per core, with
    ``threads`` threads each, 0 = the cores shared out), or ``ray`` on the runtime at
    ``ray_address`` (``auto``: a local runtime, or the one already running on this machine;
    else a cluster address such as ``HOST:6379``) with ``actors_per_node`` actors per node
    (0: one per CPU of the node)."""
    if name not in BACKEND_FACTORIES:
        raise UserError(f"--backend: expected one of {', '.join(BACKENDS)}, got {name!r}")
    return BACKEND_FACTORIES[name](ray_address=ray_address, workers=workers, threads=threads,
                                   actors_per_node=actors_per_node)


__all__ = ["BACKENDS", "BACKEND_FACTORIES", "MAX_ATTEMPTS", "Backend", "Outcome",
           "make_backend"]
