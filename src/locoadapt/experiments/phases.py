"""Wall and CPU time per phase of a long run (``reproduce``'s "where the time goes").

A phase's CPU time is this process's (every thread: MuJoCo's batch threads included) plus
its finished child processes'; ``cores_busy`` = CPU / wall says how many of the machine's
cores the phase kept busy: below the core count, a core waited (on the Python part of
the tick loop, on the slowest rollout of a batch, on a phase that needs an earlier one's
result).
"""

from __future__ import annotations

import contextlib
import os
import resource
import time
from collections.abc import Iterator
from dataclasses import dataclass, field


def _cpu_s() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


@dataclass
class PhaseClock:
    """Records ``(name, wall_s, cpu_s)`` for every ``with clock.phase(name):`` block."""

    cores: int = field(default_factory=lambda: os.cpu_count() or 1)
    phases: list[dict[str, float | str]] = field(default_factory=list)

    @contextlib.contextmanager
    def phase(self, name: str) -> Iterator[None]:
        w0, c0 = time.perf_counter(), _cpu_s()
        try:
            yield
        finally:
            wall, cpu = time.perf_counter() - w0, _cpu_s() - c0
            self.phases.append({"phase": name, "wall_s": wall, "cpu_s": cpu,
                                "cores_busy": cpu / wall if wall > 0 else 0.0})

    def to_json(self) -> dict:
        return {"cores": self.cores, "phases": list(self.phases),
                "wall_s": sum(float(p["wall_s"]) for p in self.phases)}


def render(timing: dict) -> list[str]:
    """Markdown lines: a table of the phases, and the share of the machine they used."""
    phases = timing.get("phases") or []
    if not phases:
        return []
    cores = int(timing["cores"])
    total = sum(float(p["wall_s"]) for p in phases)
    cpu = sum(float(p["cpu_s"]) for p in phases)
    lines = ["## Where the time goes", "",
             f"Wall and CPU time by phase on {cores} cores (CPU: this process's threads "
             f"and its child processes'; cores busy = CPU / wall).", "",
             "| phase | wall (s) | share | CPU (s) | cores busy |", "|---|---|---|---|---|"]
    for p in phases:
        w = float(p["wall_s"])
        lines.append(f"| {p['phase']} | {w:.1f} | {100 * w / total:.0f}% | "
                     f"{float(p['cpu_s']):.1f} | {float(p['cores_busy']):.2f} of {cores} |")
    lines += [f"| all | {total:.1f} | 100% | {cpu:.1f} | {cpu / total:.2f} of {cores} |", ""]
    return lines
