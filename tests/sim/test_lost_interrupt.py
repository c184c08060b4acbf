"""Ctrl-C is never lost: a stop signal whose KeyboardInterrupt was raised inside a
``__del__`` (where Python prints "Exception ignored" and carries on) stops the simulation
at its next control tick, once; one that was raised normally leaves no trace behind."""

from __future__ import annotations

import os
import signal
import sys

import numpy as np
import pytest

from locoadapt import signals
from locoadapt.robots.morf import MJCF_PATH, MORF
from locoadapt.sim.scene import build_model
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig


class _SignalledWhileCollected:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)     # the handler runs inside this __del__


@pytest.fixture
def sim():
    saved = {s: signal.getsignal(s) for s in signals.STOP_SIGNALS}
    hook = sys.unraisablehook
    signals.install()
    yield BatchSimulation(build_model(MJCF_PATH), 1, MORF, SimulationConfig(n_threads=1))
    signals.install()                   # forgets the recorded signal
    sys.unraisablehook = hook
    for s, handler in saved.items():
        signal.signal(s, handler)


def test_a_swallowed_ctrl_c_stops_the_next_tick_once(sim):
    hold = np.zeros((1, sim.robot.n_joints))
    sim.step(hold)
    _SignalledWhileCollected()          # collected at once: the interrupt is swallowed
    assert signals.recorded()
    with pytest.raises(KeyboardInterrupt):
        sim.step(hold)
    sim.step(hold)                       # raised once: cleanup that steps goes on
    assert sim.tick == 2


def test_a_ctrl_c_raised_normally_leaves_no_trace(sim):
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
    assert signals.recorded()
    for _ in range(3):
        sim.step(np.zeros((1, sim.robot.n_joints)))
    assert sim.tick == 3


SIGNAL_IN_AN_EXTENSIONS_INIT = r"""
import abc, os, signal, sys
from locoadapt import signals
signals.install()
register = abc.ABCMeta.register
def signalled(cls, sub):          # Ctrl-C arrives while the extension registers its types
    if getattr(sub, "__name__", "") == "_memoryviewslice":
        os.kill(os.getpid(), signal.SIGINT)
    return register(cls, sub)
abc.ABCMeta.register = signalled
try:
    import numpy.random._generator  # noqa: F401  (Cython: a bare try/except around it)
except KeyboardInterrupt:
    sys.exit(130)
sys.exit(0)
"""


def test_a_ctrl_c_during_an_extensions_first_import_is_raised_at_the_import():
    """Cython's memoryview code registers its types with ``collections.abc`` inside a bare
    ``try/except``, swallowing a KeyboardInterrupt raised there (an ``evaluate`` given
    Ctrl-C during its first ``np.random`` call ran to its end): the signal is held while
    an extension initialises and raised at the import (exit 0 here means it was lost)."""
    import subprocess

    proc = subprocess.run([sys.executable, "-c", SIGNAL_IN_AN_EXTENSIONS_INIT],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 130, (proc.returncode, proc.stderr[-500:])


SIGNAL_IN_A_NESTED_HOLD = """
import os, signal, sys, time
from locoadapt import signals
signals.install()
try:
    with signals.deferred():                # an extension imported from Python code
        try:
            with signals.deferred():        # its dependency, imported from its C++ init
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.01)            # the handler runs: caught, held
        except KeyboardInterrupt:
            sys.exit(3)                     # what pybind11's import did with it: dropped
        print("after the nested block", flush=True)
except KeyboardInterrupt:
    sys.exit(128 + signals.received())
sys.exit(0)
"""


def test_a_signal_held_in_a_nested_block_is_raised_by_the_outermost():
    """A compiled extension's initialisation imports its dependencies from C++ (MuJoCo's
    pybind11 modules), and a KeyboardInterrupt raised at the end of a dependency's hold
    was dropped there: ``run --backend sim`` given SIGINT or SIGTERM 0.01-0.03 s after
    MuJoCo's library was mapped ran to its end (3 of 80 tries). A nested hold hands the
    signal to the enclosing one, which raises it in Python code (exit 3: the nested one
    raised; 0: it was lost)."""
    import subprocess

    proc = subprocess.run([sys.executable, "-c", SIGNAL_IN_A_NESTED_HOLD],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 143, (proc.returncode, proc.stderr[-500:])
    assert proc.stdout == "after the nested block\n"
