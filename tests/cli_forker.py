"""Runs many command lines of ``locoadapt.cli.main`` fast: this process imports the CLI
(and with it MuJoCo, the tasks, numpy) once, then forks one child per command line, so
each case is a real process (its own exit status, stdout and stderr file descriptors,
working folder) without paying the interpreter start and imports each time.

Usage: ``python tests/cli_forker.py CASES.json RESULTS.json``. ``CASES.json`` is a list of
``{"id", "argv", "cwd"}``; each child runs in ``cwd`` with stdin from /dev/null, and
stdout and stderr to files beside ``RESULTS.json``. A child still running after
``TIMEOUT_S`` is killed and recorded with status ``"timeout"`` (a hang). At most
``PARALLEL`` children run at once. Each result holds the child's exit ``code``, its wall
``seconds``, its ``stdout`` and ``stderr``, and ``cpu_s``: the CPU seconds (user + system)
the child itself used after the fork, from its rusage (``os.wait4``); unlike wall time it
is not stretched by other work on the machine, and it excludes the imports paid once here.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path

TIMEOUT_S = 60.0
"""A case is a hang if it runs this long (the cases fail in well under a second idle)."""
PARALLEL = 2
PRELOAD = ("locoadapt.experiments.sweep", "locoadapt.tasks.course",
           "locoadapt.experiments.course", "locoadapt.experiments.evaluate",
           "locoadapt.experiments.learn", "locoadapt.experiments.reproduce",
           "locoadapt.experiments.physics_study", "locoadapt.learn.rollout",
           "locoadapt.learn.checkpoint", "locoadapt.replay", "locoadapt.paths",
           "locoadapt.episode", "locoadapt.sim.simulation", "locoadapt.parallel",
           "rich.progress", "scipy.signal", "difflib")
"""Imported here once, before any fork: the modules the commands import lazily (measured:
without them, each child imports rich, scipy.signal, the experiment modules again). Not
the renderer (no OpenGL set up before a fork)."""


def _child(case: dict, logs: Path) -> None:
    from locoadapt.cli import main

    fd_in = os.open(os.devnull, os.O_RDONLY)
    out = os.open(logs / f"{case['id']}.out", os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    err = os.open(logs / f"{case['id']}.err", os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd_in, 0)
    os.dup2(out, 1)
    os.dup2(err, 2)
    code = 99
    try:
        os.chdir(case["cwd"])
        code = main(list(case["argv"]))
    except SystemExit as exc:          # argparse
        code = exc.code if isinstance(exc.code, int) else 2
    except BaseException:              # a traceback: printed, as the real program would
        import traceback

        traceback.print_exc()
        code = 98
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)


def main() -> int:
    cases = json.loads(Path(sys.argv[1]).read_text())
    results_path = Path(sys.argv[2])
    logs = results_path.parent / "logs"
    logs.mkdir(exist_ok=True)
    import importlib

    import locoadapt.cli as cli

    cli.build_parser()                 # every import the commands need before a check
    for name in PRELOAD:
        importlib.import_module(name)

    results: dict[str, dict] = {}
    todo = list(reversed(cases))
    running: dict[int, tuple[dict, float]] = {}
    while todo or running:
        while todo and len(running) < PARALLEL:
            case = todo.pop()
            sys.stdout.flush()
            pid = os.fork()
            if pid == 0:
                _child(case, logs)
            running[pid] = (case, time.monotonic())
        pid, status, usage = os.wait4(-1, os.WNOHANG)
        if pid == 0:
            now = time.monotonic()
            for p, (_case, t0) in list(running.items()):
                if now - t0 > TIMEOUT_S:
                    os.kill(p, signal.SIGKILL)
            time.sleep(0.005)
            continue
        case, t0 = running.pop(pid)
        elapsed = time.monotonic() - t0
        code: int | str = os.waitstatus_to_exitcode(status)
        if code == -signal.SIGKILL and elapsed > TIMEOUT_S:
            code = "timeout"
        results[case["id"]] = {
            "code": code, "seconds": elapsed, "cpu_s": usage.ru_utime + usage.ru_stime,
            "stdout": (logs / f"{case['id']}.out").read_text(errors="replace"),
            "stderr": (logs / f"{case['id']}.err").read_text(errors="replace")}
    results_path.write_text(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
