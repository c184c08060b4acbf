"""Sweep throughput: the ``ray`` back end against ``local`` on this machine, and Ray's
per-task overhead.

The sweep: 10 configurations x 4 trials = 40 course trials (the controller's frequency
0.3-1.5 Hz, DIL on and off) on the default course cut to its first 15 s (``max_time_s``;
the robot is on the first straight all that time), 600 simulated seconds in all. Each back
end runs the same sweep into its own folder (no plots), in one process, one after the
other, in alternating order over ``repeats``; the results tables are compared byte for
byte. The ratios are medians of paired runs (the same repeat), which cancels some of the
drift of a machine shared with other work.

- ``local``: the default, one worker process per core (1 thread each), configurations
  side by side; ``local 1 process``: one in-process worker on all cores (configurations
  one after another, each batched on every core, as ``locoadapt course`` runs).
- ``ray``: the default, one actor per CPU (here two of one CPU each, configurations side
  by side in processes, as ``local``); ``ray 1 actor``: one actor per node (here one, with
  both CPUs) running one configuration at a time on both cores (the default until issue
  23); ``ray 2 slots``: that actor running two side by side in threads.

Each sweep's wall time includes starting its workers (processes or actors); the Ray
runtime's start is reported on its own (once per session or cluster). Throughput is also
reported as the best of the repeats per back end. Per-task overhead: the round trip of a
no-op actor call, and the sweep's overhead per configuration: (wall time - sum of the
configurations' run times in the workers / slots) / configurations (worker start-up
included).

Run: ``PYTHONPATH=src python benchmarks/bench_sweep.py`` (needs the ``ray`` extra; without
it only the local rows are measured).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from locoadapt.experiments.sweep import SweepSpec, read_table, run_sweep
from locoadapt.parallel.local import LocalBackend

TRIALS = 4
FREQUENCIES_HZ = (0.3, 0.6, 0.9, 1.2, 1.5)
TRIAL_S = 15.0
"""Trial length (s): the default course cut to its first 15 s (``max_time_s``)."""


def sweep_spec() -> SweepSpec:
    return SweepSpec(kind="course", trials=TRIALS,
                     grid={"frequency_hz": list(FREQUENCIES_HZ), "adaptive": [True, False]},
                     fixed={"max_time_s": TRIAL_S})


def _measure(name: str, make, spec: SweepSpec, out: Path) -> dict:
    """One sweep on a back end made by ``make``; the wall time includes starting its
    workers (processes or actors), not the Ray runtime."""
    t0 = time.perf_counter()
    backend = make()
    try:
        run_sweep(spec, out, backend, plots=False, progress=False)
    finally:
        backend.close()
    wall = time.perf_counter() - t0
    timing = read_table(out / "timing.csv")
    busy = sum(float(t["wall_s"]) for t in timing)
    n = len(timing)
    trials = n * spec.trials
    return {"backend": name, "slots": backend.slots, "wall_s": round(wall, 2),
            "trials_per_s": round(trials / wall, 3),
            "sim_s_per_wall_s": round(trials * TRIAL_S / wall, 1),
            "overhead_ms_per_config": round((wall - busy / backend.slots) / n * 1e3,
                                                     1),
            "_table": (out / "results.csv").read_bytes()}


def run(repeats: int = 3) -> dict:
    spec = sweep_spec()
    load_before = os.getloadavg()[0]
    try:
        import ray

        from locoadapt.parallel.ray_backend import RayBackend
    except ImportError:
        ray = None
    rows: list[dict] = []
    startup: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        makers = {"local": lambda: LocalBackend(),
                  "local 1 process": lambda: LocalBackend(workers=1)}
        if ray is not None:
            t0 = time.perf_counter()
            ray.init(num_cpus=os.cpu_count(), log_to_driver=False)
            first = RayBackend()
            startup["ray runtime + actor start s"] = round(time.perf_counter() - t0, 2)
            startup["ray no-op actor call round trip ms"] = round(
                first.ping_round_trip_s() * 1e3, 3)
            first.close()
            makers["ray"] = lambda: RayBackend()
            makers["ray 1 actor"] = lambda: RayBackend(actors_per_node=1)
            makers["ray 2 slots"] = lambda: RayBackend(actors_per_node=1, slots_per_actor=0)
        try:
            for r in range(repeats):
                order = list(makers.items())
                for name, make in (order if r % 2 == 0 else order[::-1]):
                    rows.append({"repeat": r, **_measure(name, make, spec,
                                                          root / f"{r}-{name}")})
        finally:
            if ray is not None:
                ray.shutdown()
    tables = {row.pop("_table") for row in rows}
    best: dict[str, float] = {}
    for row in rows:
        best[row["backend"]] = max(best.get(row["backend"], 0.0), row["trials_per_s"])
    out = {"sweep": f"{len(spec.expand())} configurations x {TRIALS} trials of {TRIAL_S:g} s "
                    f"(default course, first straight)",
           "cores": os.cpu_count(), "load average before": round(load_before, 2),
           "load average after": round(os.getloadavg()[0], 2),
           "results tables identical": len(tables) == 1, **startup}
    rate = {(row["repeat"], row["backend"]): row["trials_per_s"] for row in rows}

    def paired(a: str, b: str) -> float:
        """Median over repeats of a's throughput / b's in the same repeat."""
        return round(float(np.median([rate[r, a] / rate[r, b] for r in range(repeats)])), 3)

    for name in best:
        if name != "local":
            out[f"{name} / local throughput (median of {repeats} paired runs)"] = \
                paired(name, "local")
        if name.startswith("ray"):
            out[f"{name} / local 1 process throughput (median)"] = \
                paired(name, "local 1 process")
    out["best trials per s"] = best
    out["runs"] = rows
    return out


def format_table(result: dict) -> str:
    lines = [f"{k}: {v}" for k, v in result.items() if k != "runs"]
    keys = list(result["runs"][0])
    lines.append("  ".join(f"{k:>18}" for k in keys))
    lines += ["  ".join(f"{r[k]!s:>18}" for k in keys) for r in result["runs"]]
    return "\n".join(lines)


if __name__ == "__main__":
    print(format_table(run()))
