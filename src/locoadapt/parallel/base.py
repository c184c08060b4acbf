"""What every execution back end shares: the :class:`Backend` interface, the
:class:`Outcome` of a job, the number of attempts (see :mod:`locoadapt.parallel`)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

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
