"""Run every ``benchmarks/bench_*.py`` module's ``run()`` and print its table.

Run from the repository root: ``PYTHONPATH=src python benchmarks/run_all.py [NAME ...]``
(optional names select modules, e.g. ``sim controller``). A module may provide
``format_table(result)``; otherwise the result is printed as a table of its rows/keys.

Before it starts, it says how long the run is expected to take, and while a benchmark
runs a progress bar shows its elapsed time against its expected time. The expected times
are those of the last run on this machine (``runs/bench/durations.json``), else
:data:`EXPECTED_S`.
"""

from __future__ import annotations

import importlib
import json
import os
import sys
import threading
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))
SRC = HERE.parent / "src"
if SRC.is_dir() and str(SRC) not in sys.path:
    sys.path.insert(1, str(SRC))


EXPECTED_S = {"bench_bus": 15.0, "bench_controller": 10.0, "bench_hil": 35.0,
              "bench_learning": 12.0, "bench_sim": 15.0, "bench_sweep": 237.0}
"""First-run estimates of each benchmark's seconds on an idle 2-core machine. Measured:
the whole of `make bench` took 5.4 min there, 237 s of it the Ray sweep benchmark; the
split of the other 87 s between the other five is an estimate. After a run, the times
measured on this machine (runs/bench/durations.json) replace these. A benchmark not
listed is expected to take 30 s."""

DURATIONS = Path(os.environ.get("LOCOADAPT_BENCH_DURATIONS")
                 or HERE.parent / "runs" / "bench" / "durations.json")
"""The last run's times per benchmark (``LOCOADAPT_BENCH_DURATIONS`` names another file:
the README test runs one benchmark and keeps its time out of this machine's record)."""


def expected_durations(names: list[str]) -> dict[str, float]:
    """Expected seconds per benchmark: the last run's on this machine, else EXPECTED_S."""
    try:
        last = {k: float(v) for k, v in json.loads(DURATIONS.read_text()).items()}
    except (OSError, ValueError, TypeError, AttributeError):
        last = {}
    return {n: last.get(n, EXPECTED_S.get(n, 30.0)) for n in names}


def _save_durations(measured: dict[str, float]) -> None:
    try:
        old = json.loads(DURATIONS.read_text()) if DURATIONS.exists() else {}
        DURATIONS.parent.mkdir(parents=True, exist_ok=True)
        tmp = DURATIONS.with_suffix(".tmp")
        tmp.write_text(json.dumps({**old, **measured}, indent=1, sort_keys=True))
        tmp.replace(DURATIONS)
    except (OSError, ValueError):
        pass                     # the estimate is a convenience, never a reason to fail


def _minutes(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.1f} min"


def discover() -> list[str]:
    """Names of the benchmark modules (``bench_*.py`` next to this file), sorted."""
    return sorted(p.stem for p in HERE.glob("bench_*.py"))


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict):
        return ", ".join(f"{k}: {_fmt(x)}" for k, x in v.items())
    return str(v)


def format_result(result) -> str:
    """Generic table: a list of dicts becomes rows, a dict becomes key/value lines."""
    if isinstance(result, list) and result and all(isinstance(r, dict) for r in result):
        keys = list(result[0])
        widths = [max(len(k), *(len(_fmt(r.get(k, ""))) for r in result)) + 2 for k in keys]
        head = "".join(f"{k:>{w}}" for k, w in zip(keys, widths, strict=True))
        rows = ["".join(f"{_fmt(r.get(k, '')):>{w}}" for k, w in zip(keys, widths, strict=True))
                for r in result]
        return "\n".join([head, *rows])
    if isinstance(result, dict):
        width = max((len(str(k)) for k in result), default=0)
        return "\n".join(f"{k!s:<{width}}  {_fmt(v)}" for k, v in result.items())
    return _fmt(result)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    names = discover()
    if argv:
        wanted = {a if a.startswith("bench_") else f"bench_{a}" for a in argv}
        unknown = wanted - set(names)
        if unknown:
            print(f"unknown benchmarks {sorted(unknown)}; available: {names}", file=sys.stderr)
            return 2
        names = [n for n in names if n in wanted]
    expected = expected_durations(names)
    print(f"{len(names)} benchmarks, expected to take about {_minutes(sum(expected.values()))} "
          f"in all ({', '.join(f'{n[6:]} {_minutes(t)}' for n, t in expected.items())})",
          flush=True)
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console()
    failed, measured = [], {}
    done_s, total_s = 0.0, sum(expected.values())
    for i, name in enumerate(names, 1):
        print(f"=== {name} ({i}/{len(names)}, expected {_minutes(expected[name])}) ===",
              flush=True)
        t0 = time.perf_counter()
        stop = threading.Event()
        progress = Progress(TextColumn("{task.description}"), BarColumn(),
                            TimeElapsedColumn(), TextColumn("{task.fields[left]}"),
                            console=console, transient=True, disable=not console.is_terminal)
        task = progress.add_task(name, total=expected[name], left="")

        def tick(task=task, progress=progress, t0=t0, name=name, stop=stop,
                 before=done_s) -> None:
            while not stop.wait(0.5):
                el = time.perf_counter() - t0
                left = max(total_s - before - el, 0.0)
                progress.update(task, completed=min(el, expected[name]),
                                left=f"all benchmarks: about {_minutes(left)} left")

        ticker = threading.Thread(target=tick, daemon=True)
        with progress:
            ticker.start()
            try:
                mod = importlib.import_module(name)
                if not hasattr(mod, "run"):
                    print("(no run() function; skipped)\n")
                    continue
                result = mod.run()
                fmt = getattr(mod, "format_table", None)
                table = fmt(result) if callable(fmt) else format_result(result)
            except Exception:  # one broken benchmark must not hide the others
                traceback.print_exc()
                failed.append(name)
                table = None
            finally:
                stop.set()
                ticker.join()
        took = time.perf_counter() - t0
        done_s += expected[name]
        if table is not None:
            measured[name] = took
            print(table)
        print(f"({took:.1f} s)\n", flush=True)
    _save_durations(measured)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
