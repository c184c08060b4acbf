"""SIGTERM, SIGHUP and a SIGINT sent to the main process alone (as ``timeout -s INT``, a
batch scheduler or a supervisor sends them), to ``course``, ``evaluate``, ``learn``,
``run --backend sim`` and a 2-worker ``sweep``; and SIGKILL to a sweep's main process.

Each command runs for real in its own session (so the signal reaches only the process it
is sent to, never its workers). The signal is sent once the command is running, decided
by an event, not a sleep: its output folder's lock file exists (learn: its first
checkpoint; run: MuJoCo is loaded; the sweep: both workers have loaded MuJoCo). Then:
exit status 128 + the signal's number, exactly one line on stderr saying what was kept,
no traceback, outputs complete or absent (no temporary file, no lock file, every JSON
readable), and no process of the run left alive: ``communicate`` returns only when every
holder of the run's stdout has closed it, and each process seen before the signal must
be gone. Timeouts are failsafes far above the idle run times.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from locoadapt.paths import LOCK_NAME
from locoadapt.tasks.course import CourseLayout, Section

ROOT = Path(__file__).resolve().parents[1]
ENV = {**{k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"},
       "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
       "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}
FAILSAFE_S = 600.0
"""Waiting for a run to start or to end longer than this is a failure. A failsafe only:
idle, each run is ready within a few seconds and exits within a second of its signal;
far above that so that a machine several times slower still passes. When it fires, that
case fails saying what it waited for; the other cases still run."""


@dataclass(frozen=True)
class Run:
    id: str
    argv: tuple[str, ...]
    ready: str               # "lock", "checkpoint", "mujoco", "workers"
    absent: tuple[str, ...]  # paths that must not exist afterwards
    needle: str              # in the one stderr line, besides "interrupted (SIG...)"


RUNS = {
    "course": Run("course", ("course", "--trials", "1", "--threads", "1", "--layout",
                             "{w}/long.json", "--out", "{w}/out"), "lock", ("{w}/out",),
                  "nothing was written"),
    "evaluate": Run("evaluate", ("evaluate", "walk", "--rollouts", "400", "--threads", "1",
                                 "--out", "{w}/out"), "lock", ("{w}/out",), "none was left"),
    "learn": Run("learn", ("learn", "walk", "--iterations", "1000", "--rollouts", "1",
                           "--runs", "1", "--threads", "1", "--out", "{w}/out"),
                 "checkpoint", (), "--resume"),
    "run": Run("run", ("run", "--backend", "sim", "--seconds", "900", "--log",
                       "{w}/log.csv"), "mujoco", ("{w}/log.csv",), "none was left"),
    "sweep": Run("sweep", ("sweep", "--layout", "{w}/long.json", "--param",
                           "frequency_hz=0.5,0.6,0.7,0.8", "--trials", "1", "--workers", "2",
                           "--threads", "1", "--no-plots", "--out", "{w}/out"), "workers",
                 (), "--resume"),
}
SIGNALS = {"SIGTERM": signal.SIGTERM, "SIGHUP": signal.SIGHUP, "SIGINT": signal.SIGINT}
CASES = [(run, sig) for run in RUNS for sig in SIGNALS] + [("sweep", "SIGKILL")]


def _long_layout(path: Path) -> None:
    layout = CourseLayout(waypoints=((0.0, 0.0), (60.0, 0.0)),
                          sections=(Section("straight", 0.0, 60.0),), slow_zones=(),
                          max_time_s=600.0)
    path.write_text(json.dumps(layout.to_json()))


def _children() -> dict[int, list[int]]:
    """ppid -> pids of the live (not zombie) processes."""
    tree: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            text = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        state, ppid = text.rpartition(")")[2].split()[:2]
        if state != "Z":
            tree.setdefault(int(ppid), []).append(int(entry))
    return tree


def _descendants(pid: int) -> list[int]:
    tree, out, todo = _children(), [], [pid]
    while todo:
        for c in tree.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return text.rpartition(")")[2].split()[0] != "Z"


def _mujoco_loaded(pid: int) -> bool:
    try:
        return "libmujoco" in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


def _ready(run: Run, proc: subprocess.Popen, w: Path) -> bool:
    if run.ready == "lock":
        return (w / "out" / LOCK_NAME).exists()
    if run.ready == "checkpoint":
        return (w / "out" / "checkpoint.json").exists()
    if run.ready == "mujoco":
        return _mujoco_loaded(proc.pid)
    workers = [p for p in _descendants(proc.pid) if _mujoco_loaded(p)]
    return (w / "out" / LOCK_NAME).exists() and len(workers) >= 2


def _signal_run(case: tuple[str, str], work: Path):
    name, sig = case
    run = RUNS[name]
    w = work / f"{name}-{sig}"
    w.mkdir()
    _long_layout(w / "long.json")
    argv = [a.replace("{w}", str(w)) for a in run.argv]
    proc = subprocess.Popen([sys.executable, "-m", "locoadapt.cli", *argv], cwd=w, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    seen: list[int] = []
    waited, running, stdout, stderr, left = None, False, "", "", []
    try:
        deadline = time.monotonic() + FAILSAFE_S
        while proc.poll() is None and not _ready(run, proc, w):
            if time.monotonic() > deadline:
                waited = f"{name} did not start within {FAILSAFE_S:.0f} s"
                break
            time.sleep(0.05)
        if waited is None:
            running = proc.poll() is None
            seen = _descendants(proc.pid)
            if running:
                os.kill(proc.pid, getattr(signal, sig))      # the main process alone
            try:
                stdout, stderr = proc.communicate(timeout=FAILSAFE_S)   # all holders closed
            except subprocess.TimeoutExpired:
                waited = f"{name} did not end within {FAILSAFE_S:.0f} s of {sig}"
            gone_by = time.monotonic() + 30
            while any(_alive(p) for p in seen) and time.monotonic() < gone_by:
                time.sleep(0.05)
            left = [p for p in seen if _alive(p)]
    finally:                                # never leave a process behind (a failed test)
        for p in seen + ([proc.pid] if proc.poll() is None else []):
            if _alive(p):
                os.kill(p, signal.SIGKILL)
        if proc.returncode is None:
            out, err = proc.communicate()
            stdout, stderr = stdout or out, stderr or err
    return case, (waited, running, proc.returncode, stdout, stderr, w, seen, left)


@pytest.fixture(scope="module")
def signalled(tmp_path_factory):
    work = tmp_path_factory.mktemp("signals")
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:   # a run per core
        return dict(pool.map(lambda c: _signal_run(c, work), CASES))


def _left_overs(w: Path) -> list[str]:
    bad = []
    for p in w.rglob("*"):
        if ".tmp" in p.name or p.name == LOCK_NAME or p.name.startswith(".tmp-"):
            bad.append(str(p))
        elif p.suffix == ".json" and p.is_file():
            try:
                json.loads(p.read_text())
            except ValueError:
                bad.append(f"{p} (unreadable)")
    return bad


@pytest.mark.parametrize("case", [c for c in CASES if c[1] != "SIGKILL"],
                         ids=[f"{r}-{s}" for r, s in CASES if s != "SIGKILL"])
def test_signal(case, signalled):
    name, sig = case
    waited, running, code, stdout, stderr, w, seen, left = signalled[case]
    assert waited is None, f"{waited}; its stderr ended with: {stderr[-600:]!r}"
    run = RUNS[name]
    assert running, f"it ended before the signal: {code} {stderr[-300:]}"
    err = stderr.strip()
    assert code == 128 + SIGNALS[sig], (code, stderr[-2000:], stdout[-500:])
    assert "Traceback" not in stderr + stdout
    assert len(err.splitlines()) == 1, err
    shown = "Ctrl-C" if sig == "SIGINT" else sig
    assert f"interrupted ({shown})" in err and run.needle in err, err
    for p in run.absent:
        assert not Path(p.replace("{w}", str(w))).exists(), p
    assert not _left_overs(w)
    assert not left, f"processes left alive: {left}"
    if name == "sweep":
        assert len(seen) >= 2                     # the two workers (and Python's tracker)
        assert json.loads((w / "out" / "sweep.json").read_text())["kind"] == "course"
    if name == "learn":
        ck = json.loads((w / "out" / "checkpoint.json").read_text())
        assert ck["optimizers"][0]["iteration"] >= 1


def test_sweep_workers_die_with_a_killed_parent(signalled):
    """SIGKILL runs no cleanup in the main process: the workers end by the parent-death
    signal the kernel sends them, and so stdout closes (``| tee`` ends)."""
    waited, running, code, stdout, stderr, w, seen, left = signalled[("sweep", "SIGKILL")]
    assert waited is None, f"{waited}; its stderr ended with: {stderr[-600:]!r}"
    assert running and code == -signal.SIGKILL
    assert len(seen) >= 2
    assert not left, f"processes left alive after the parent's SIGKILL: {left}"
