"""Run every ``benchmarks/bench_*.py`` module's ``run()`` and print its table.

Run from the repository root: ``PYTHONPATH=src python benchmarks/run_all.py [NAME ...]``
(optional names select modules, e.g. ``sim controller``). A module may provide
``format_table(result)``; otherwise the result is printed as a table of its rows/keys.
"""

from __future__ import annotations

import importlib
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))
SRC = HERE.parent / "src"
if SRC.is_dir() and str(SRC) not in sys.path:
    sys.path.insert(1, str(SRC))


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
    failed = []
    for name in names:
        print(f"=== {name} ===", flush=True)
        t0 = time.perf_counter()
        try:
            mod = importlib.import_module(name)
            if not hasattr(mod, "run"):
                print("(no run() function; skipped)\n")
                continue
            result = mod.run()
            fmt = getattr(mod, "format_table", None)
            print(fmt(result) if callable(fmt) else format_result(result))
        except Exception:  # one broken benchmark must not hide the others
            traceback.print_exc()
            failed.append(name)
        print(f"({time.perf_counter() - t0:.1f} s)\n", flush=True)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
