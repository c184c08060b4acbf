"""Memory and time a command will need, estimated before anything is allocated.

The command line turns its counts (``--trials``, ``--rollouts``, ``--runs``,
``--iterations``, ``--seconds``, ...) into an :class:`Estimate` with the per-unit costs
below and calls :func:`check`: a run that would not fit in the memory this machine has
available, or would take longer than :data:`MAX_WALL_S`, is refused with one
:class:`~locoadapt.errors.UserError` line naming the options, instead of ending in a
numpy MemoryError, a pybind TypeError or a process that never returns.

The costs were measured on the project's 2-core machine (``tests/test_budget.py`` checks
that the estimates stay above what a small run really uses): one MuJoCo simulation of a
MORF scene takes about 0.25 MB resident, one simulated control tick of one simulation
about 0.25 ms of one core; the episode recorder stores about 1050 bytes per tick and
simulation when it records everything (learning, evaluation), about 190 on the course.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from locoadapt.errors import UserError

BYTES_PER_SIM = 1_000_000
"""Resident memory of one simulation of a batch (its MjData, with margin)."""
SECONDS_PER_SIM_TICK = 2.5e-4
"""One control tick (8 physics steps and the controller) of one simulation, one core."""
RECORD_ALL_BYTES_PER_TICK = 1600
"""The episode recorder with every quantity (learning and evaluation rollouts; 1391 measured
with the motors' current and back-EMF and the horizontal foot speed; 1543 with the five
registered modules' signals and MORF's top_range reading)."""
RECORD_COURSE_BYTES_PER_TICK = 300
"""The course's recorded channels per trial and tick."""
RECORD_VIEW_BYTES_PER_TICK = 64
"""The viewer, videos and snapshots (the runner's per-tick channels only)."""
RUN_LOG_BYTES_PER_TICK = 4000
"""``locoadapt run``: the per-tick log row (60 values as Python objects)."""
SECONDS_PER_FRAME = 0.02
"""Rendering and encoding one video frame."""
LEARN_ROW_BYTES = 4000
"""One progress row of one learning run and iteration (in memory and in the checkpoint)."""
MAX_WALL_S = 30 * 86400.0
"""Runs estimated to take longer than 30 days are refused (split them, or raise the bound
in ``locoadapt.budget``)."""
MAX_THREADS = 1024
"""``--threads`` above this is refused (0 means all cores)."""
MEMORY_FRACTION = 0.8
"""A run may plan to use this fraction of the memory available when it starts."""


@dataclass(frozen=True)
class Estimate:
    """``bytes`` of memory at the peak and ``seconds`` of wall time."""

    bytes: float
    seconds: float


def available_memory_bytes() -> float:
    """Memory available to a new allocation now (Linux: MemAvailable), else physical."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def cores(threads: int) -> int:
    """Cores a run with ``--threads threads`` uses (0 = all)."""
    n = os.cpu_count() or 1
    return n if threads == 0 else max(1, min(threads, n))


def simulation(n_sims: float, n_ticks: float, record_bytes_per_tick: float,
               threads: int = 0, batches: float = 1, kept_batches: float = 1) -> Estimate:
    """``batches`` episodes of ``n_sims`` batched simulations for ``n_ticks`` ticks, of
    which ``kept_batches`` keep their recordings until the end."""
    memory = n_sims * BYTES_PER_SIM + kept_batches * n_sims * n_ticks * record_bytes_per_tick
    seconds = batches * n_sims * n_ticks * SECONDS_PER_SIM_TICK / cores(threads)
    return Estimate(memory, seconds)


def check_threads(threads: int) -> None:
    if threads > MAX_THREADS:
        raise UserError(f"--threads {threads}: expected 0 (all cores) to {MAX_THREADS}; this "
                        f"machine has {os.cpu_count() or 1} cores")


def check(options: str, estimate: Estimate, hint: str = "") -> None:
    """Refuse a run whose ``estimate`` does not fit; ``options`` names the counts that
    decide it (e.g. ``"--trials 1000000"``) for the message."""
    available = available_memory_bytes()
    extra = f"; {hint}" if hint else ""
    if not estimate.bytes <= MEMORY_FRACTION * available:
        raise UserError(f"{options}: would need about {_bytes(estimate.bytes)} of memory, "
                        f"more than the {_bytes(available)} available{extra}")
    if not estimate.seconds <= MAX_WALL_S:
        raise UserError(f"{options}: would take about {_duration(estimate.seconds)} on this "
                        f"machine, more than the {_duration(MAX_WALL_S)} locoadapt runs at "
                        f"most{extra}")


def _bytes(n: float) -> str:
    if not math.isfinite(n):
        return "unlimited"
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"


def _duration(s: float) -> str:
    for unit, size in (("years", 365.25 * 86400), ("days", 86400), ("hours", 3600),
                       ("minutes", 60)):
        if s >= size:
            return f"{s / size:.3g} {unit}"
    return f"{s:.3g} s"
