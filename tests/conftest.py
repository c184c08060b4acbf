"""Shared fixtures: small, fast real MuJoCo scenes (no mocks)."""

from __future__ import annotations

import os
import re
import threading
from importlib import metadata
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

LOCK = Path(__file__).resolve().parents[1] / "requirements" / "lock.txt"
REPORTED = ("mujoco", "numpy", "scipy", "ray", "gymnasium", "dynamixel-sdk", "matplotlib")


def _locked() -> dict[str, str]:
    try:
        text = LOCK.read_text()
    except OSError:
        return {}
    return {m.group(1).lower(): m.group(2)
            for m in re.finditer(r"^([A-Za-z0-9_.-]+)==([^\s;]+)", text, re.M)}


def version_lines() -> list[str]:
    """The versions this run tests, and where they differ from requirements/lock.txt
    (`make test-latest` runs without the lock)."""
    locked = _locked()
    parts, off = [], []
    for name in REPORTED:
        try:
            v = metadata.version(name)
        except metadata.PackageNotFoundError:
            v = "not installed"
        parts.append(f"{name} {v}")
        if name in locked and locked[name] != v:
            off.append(f"{name} {v} (lock {locked[name]})")
    lines = ["locoadapt tested with: " + ", ".join(parts)]
    lines.append("versions off the lock: " + ", ".join(off) if off else
                 "versions: as in requirements/lock.txt" if locked else
                 "requirements/lock.txt not found")
    return lines


def pytest_configure(config) -> None:
    """Default dispositions of the stop signals in this process (the controller and each
    xdist worker), so that the processes the tests start inherit them: the tests send
    SIGINT, SIGTERM and SIGHUP to commands and check what they do. A suite started as a
    background job of a script (``make test &``: the shell ignores SIGINT there) or under
    ``nohup`` (SIGHUP) would otherwise pass those signals on ignored: the signalled runs
    went on to their failsafe timeouts (measured: ``test_signals_turn_torque_off[SIGINT]``
    never stopped). This is the tests' own set-up; the commands themselves keep honouring
    a signal ignored at their start (``nohup locoadapt ...``). Also registers the
    ``xdist_group`` mark where pytest-xdist is not loaded (``-p no:xdist``)."""
    if not config.pluginmanager.hasplugin("xdist"):
        config.addinivalue_line("markers", "xdist_group(name): the xdist group (unused "
                                "without pytest-xdist)")
    import signal

    if threading.current_thread() is not threading.main_thread():
        return
    for sig in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)):
        if sig is not None and signal.getsignal(sig) is signal.SIG_IGN:
            signal.signal(sig, signal.default_int_handler if sig == signal.SIGINT
                          else signal.SIG_DFL)


def pytest_sessionstart(session) -> None:
    """Print :func:`version_lines` first, also under ``-q`` (which hides pytest's header)."""
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        for line in version_lines():
            reporter.write_line(line)


# Under pytest-xdist (`make test` runs `pytest -n WORKERS --dist loadgroup
# --no-loadscope-reorder`), a group runs on one worker. Each file is a group of its own, so
# its module fixtures are built once, except the files of SPLIT, whose module fixtures are
# cheap and whose tests are each a group (so their long tests spread over the workers);
# these folders are one group each: the Ray tests (one Ray runtime at a time on the
# machine) and the replay tests (one course run, one Chromium). The tests that talk to an
# emulated bus in real time (those using the ``realtime`` fixture below) are one group, so
# that two of them never share the cores: they mostly wait on the wall clock, and the
# Makefile starts more workers than there are cores for them. They run in the ``SCHED_RR``
# class (``realtime``), above every other test and Ray's actors, and on Unix sockets
# (tests/hardware/conftest.py): the Ray tests ran in their group, never beside them, while
# the bus crossed a pseudo-terminal, whose bytes a kernel worker thread of the normal class
# moves (the bus tests missed replies in 4 of 12 fresh runs with Ray's actors beside them).
SHARED_GROUPS = ("parallel", "replay")
REALTIME_GROUP = "realtime"
SPLIT = ("learn/test_learning.py", "experiments/test_future_work.py",
         "test_readme_commands.py")

FIRST = (REALTIME_GROUP, "test_readme_commands.py", "parallel",
         "experiments/test_reproduce_quick.py",
         "test_full_disk.py", "learn/test_learning.py", "experiments/test_future_work.py",
         "test_episode.py", "experiments/test_course.py", "learn/test_cmaes.py",
         "test_signals.py", "test_interrupts.py", "replay", "test_bad_invocations.py",
         "test_hostile_inputs.py", "experiments/test_sweep.py")
"""Groups that take longest, longest first (measured with `pytest --durations=0` and each
test's CPU time), scheduled first so a long one does not start last and run alone at the
end; a SPLIT file's tests take its place. pytest-xdist keeps this order only with
``--no-loadscope-reorder`` (by default it orders groups by their number of tests)."""


def _file(item) -> str:
    return item.path.relative_to(Path(__file__).parent).as_posix()


def _group(item) -> str:
    if "realtime" in getattr(item, "fixturenames", ()):
        return REALTIME_GROUP
    rel = _file(item)
    top = rel.split("/", 1)[0]
    if top in SHARED_GROUPS:
        return top
    return f"{rel}::{item.name}" if rel in SPLIT else rel


def pytest_collection_modifyitems(config, items) -> None:
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(_group(item)))

    def rank(item) -> int:
        g = _group(item)
        g = _file(item) if _file(item) in SPLIT and g != REALTIME_GROUP else g
        return FIRST.index(g) if g in FIRST else len(FIRST)

    items.sort(key=rank)     # stable: the order within a group is kept


REALTIME_RR_PRIORITY = 10
"""``SCHED_RR`` priority of the tests that talk to an emulated bus in real time
(tests/hardware, and the replay of a bus run): the emulator's threads, the plant's loop
and every process they start (``run``, its guardian, ``emulate``) inherit it. The
emulator's servos follow the wall clock and the SDK's packet timeout is tens of ms, as on
the robot, where docs/real_robot.md (Loop timing) advises the same real-time class. At the
normal priority, a machine busy with other work (the other test workers, two CPU burners)
delays the emulator's replies past that timeout: measured on this 2-core machine with two
burners, a 60 Hz bus loop of 300 ticks had bus cycles of p99 15-36 ms at nice -10 to -20
(3 failed ticks at -20, a fault at 0) and 4-6 ms in SCHED_RR/FIFO (none failed). The
kernel's real-time throttling (95 % of each second) keeps a runaway test from freezing
the machine."""


@pytest.fixture(scope="module")
def realtime():
    """Put this thread in the ``SCHED_RR`` class (:data:`REALTIME_RR_PRIORITY`) for a module;
    threads and processes started meanwhile inherit it. Where that is not permitted (not
    root, no CAP_SYS_NICE) the tests run at the normal priority and a busy machine may
    fail them; yields whether it worked."""
    import sys

    try:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(REALTIME_RR_PRIORITY))
        raised = True
    except (AttributeError, OSError):
        raised = False
    # the emulated servos and the host share this interpreter (on the robot they are
    # separate hardware): the SDK's receive loop polls while it holds the GIL, and at the
    # default 5 ms switch interval a reply that needs a few hand-overs misses the SDK's
    # 34 ms timeout; 0.5 ms hands the GIL over ten times sooner
    interval = sys.getswitchinterval()
    sys.setswitchinterval(0.0005)
    # no garbage collection while a bus runs (a precaution, not a measured cause): a pass
    # over the heap of a test process that has run many tests holds the GIL, and neither
    # the emulated servos nor the host's loop run meanwhile; the heap so far is frozen
    # (never scanned again) and the collector is off for the module (a fresh
    # `locoadapt run` has a small heap; the plant holds after 3 missed ticks)
    import gc

    gc.collect()
    gc.freeze()
    enabled = gc.isenabled()
    gc.disable()
    yield raised
    if enabled:
        gc.enable()
    gc.unfreeze()
    sys.setswitchinterval(interval)
    if raised:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


BUS_STALL_S = 0.5
"""Wall-clock time without replies that a test of what a bus run does (not of its timing)
lets pass before the plant holds: it passes ``max_failed_ticks=stall_ticks(rate)``. The
plant's default (3 ticks, 50 ms at 60 Hz) is the robot's safety rule; the emulator's
replies here also cross a pseudo-terminal, whose data the kernel moves in a worker thread
(``kworker/u*:*-events_unbound``, nice 0) that the tests' ``SCHED_RR`` does not reach.
Measured in one whole-suite run on the idle 2-core machine (``pytest -n 4``): reads timed
out three ticks in a row in two tests (stalls of 100-120 ms) while that worker sat
runnable in every sample of the stall, beside 7-11 other runnable tasks; the same
60 Hz loop alone beside four CPU hogs had no failed read in 3000 ticks (max 5.5 ms).
0.2 s was not enough: two later idle runs had stalls over 240 ms (the servos' bus
watchdog tripped in a documented run). Such tests also set the watchdog above the stall
(:data:`BUS_WATCHDOG_S`). The loop's timing is measured in benchmarks/bench_bus.py, not
here. Most emulated buses in tests are now sockets (tests/hardware/conftest.py
``TEST_TRANSPORT``), which have no such worker; the allowance stays for the pty ones and
for a loop that the machine itself stalls."""

BUS_WATCHDOG_S = 1.0
"""The servos' bus watchdog (s) of the tests that allow :data:`BUS_STALL_S`."""


def _stall_ticks(wall_rate_hz: float) -> int:
    import math

    return max(3, math.ceil(BUS_STALL_S * wall_rate_hz))


@pytest.fixture
def stall_ticks():
    """``stall_ticks(wall_rate_hz)``: the ``max_failed_ticks`` of :data:`BUS_STALL_S` for a
    loop of that wall-clock rate (at least the plant's 3)."""
    return _stall_ticks


RAY_WORKER_NICENESS = "0"
"""Ray starts its worker actors 15 nice levels below the raylet by default
(``RAY_worker_niceness``), so on a busy machine the actors that run the tests' rollouts
get almost no CPU: in the whole suite with two CPU burners, the learn command with Ray
took 122 s against under 9 s idle, and the Ray group set the suite's length. Measured on
this 2-core machine, ``pytest tests/parallel`` alone beside four ``python3 -c "while True:
pass"``: at Ray's default not done after 320 s (two failures); actors at nice 0 79 s;
the whole runtime at nice -10 43 s. Nice -10 was tried in the suite and dropped: the
real-time bus tests then missed replies (no status packet for 3 ticks) in 3 of 6 fresh
runs, idle ones too. The likely path: the pseudo-terminal's data moves through kernel
worker threads at nice 0, which a nice -10 runtime starves, whatever the tests' own
SCHED_RR priority."""


@pytest.fixture(scope="module")
def ray_runtime_env():
    """``RAY_worker_niceness`` = :data:`RAY_WORKER_NICENESS` for a module (unless already
    set): the Ray runtime started meanwhile runs its worker actors at its own priority,
    not 15 levels below it."""
    old = os.environ.get("RAY_worker_niceness")
    os.environ.setdefault("RAY_worker_niceness", RAY_WORKER_NICENESS)
    yield os.environ["RAY_worker_niceness"]
    if old is None:
        os.environ.pop("RAY_worker_niceness", None)
