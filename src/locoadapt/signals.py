"""The signals that stop a run: Ctrl-C (SIGINT), SIGTERM (what a batch scheduler sends on
preemption, ``kill``'s default) and SIGHUP (a closed terminal). All three are handled
alike: the main thread gets a :class:`KeyboardInterrupt` where it is, so every command's
Ctrl-C path (what was kept, the resume line, outputs complete or absent, the output lock
released) runs for each of them, and the command line exits with ``128 + the signal's
number`` (130, 143, 129), the shell's convention for "ended by that signal".

:func:`install` sets the handlers (the command line calls it first thing);
:func:`received` says which signal stopped the run; :func:`deferred` holds all three
back while a command writes its set of outputs.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator
from typing import Any

STOP_SIGNALS: tuple[int, ...] = tuple(
    s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None))
    if s is not None)
"""The signals handled like Ctrl-C."""

_received: list[int] = []
_lost: list[int] = []
"""A stop signal whose KeyboardInterrupt was swallowed (see :func:`raise_if_lost`)."""
_IGNORED_AT_START = frozenset(s for s in STOP_SIGNALS if s != signal.SIGINT
                              and signal.getsignal(s) is signal.SIG_IGN)
"""Stop signals this process was started with ignored (``nohup``: SIGHUP): they stay
ignored. (Not the ones :func:`ignore_further` ignored, in an earlier in-process run.)"""


def name(signum: int) -> str:
    """``"Ctrl-C"`` for SIGINT, else the signal's name (``"SIGTERM"``)."""
    if signum == signal.SIGINT:
        return "Ctrl-C"
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def note(signum: int) -> None:
    """Record that ``signum`` stops the run (for code that installs its own handlers)."""
    _received.append(int(signum))


def recorded() -> bool:
    """Whether a stop signal was recorded."""
    return bool(_received)


def received() -> int:
    """The signal that stopped the run (the first one received; SIGINT if none was
    recorded, e.g. a KeyboardInterrupt raised by hand)."""
    return _received[0] if _received else int(signal.SIGINT)


def exit_status() -> int:
    """``128 +`` :func:`received`."""
    return 128 + received()


def _raise(signum: int, frame: Any) -> None:
    note(signum)
    raise KeyboardInterrupt(f"signal {signum}")


def install() -> None:
    """SIGINT, SIGTERM and SIGHUP raise KeyboardInterrupt in the main thread (a signal that
    is ignored, e.g. SIGHUP under ``nohup``, stays ignored). A no-op outside the main
    thread."""
    _received.clear()
    _lost.clear()
    if threading.current_thread() is not threading.main_thread():
        return
    for s in STOP_SIGNALS:
        if s not in _IGNORED_AT_START:
            signal.signal(s, _raise)
    if not getattr(sys.unraisablehook, "_locoadapt", False):
        sys.unraisablehook = _keep_swallowed_interrupts(sys.unraisablehook)
    _hold_during_extension_init()


def _hold_during_extension_init() -> None:
    """Hold the stop signals back while a compiled extension module initialises (its
    first import), and raise the KeyboardInterrupt afterwards, at the import.

    Python runs a signal's handler between bytecodes, also in Python code that an
    extension's initialisation calls, and some extensions swallow what it raises: Cython's
    memoryview support registers its types with ``collections.abc.Sequence`` inside a
    bare ``try/except``. Measured: ``evaluate walk --rollouts 400`` given Ctrl-C 0.1-0.15 s
    after taking its output lock exited 0 after its whole run (3 of 60 tries), the handler
    having raised inside ``numpy.random._generator``'s initialisation (the first use of
    ``np.random``). Patches ``importlib.machinery.ExtensionFileLoader`` once."""
    from importlib.machinery import ExtensionFileLoader

    if getattr(ExtensionFileLoader, "_locoadapt_held", False):
        return
    for method in ("create_module", "exec_module"):
        original = getattr(ExtensionFileLoader, method)

        def held(self, arg, _original=original):
            with deferred():
                return _original(self, arg)

        setattr(ExtensionFileLoader, method, held)
    ExtensionFileLoader._locoadapt_held = True  # type: ignore[attr-defined]


def _keep_swallowed_interrupts(previous: Any) -> Any:
    """An ``sys.unraisablehook`` that notes a KeyboardInterrupt of a stop signal that Python
    could not raise (it was raised inside a ``__del__``, a weakref callback or a GC pass,
    where Python prints "Exception ignored" and goes on) for :func:`raise_if_lost`, and
    hands every other unraisable exception to ``previous``."""
    def hook(unraisable: Any) -> None:
        exc = unraisable.exc_type
        if exc is not None and issubclass(exc, KeyboardInterrupt) and _received:
            _lost.append(_received[0])
            return
        previous(unraisable)

    hook._locoadapt = True      # type: ignore[attr-defined]
    return hook


def raise_if_lost() -> None:
    """Raise again the KeyboardInterrupt of a stop signal that Python swallowed (noted by
    the hook :func:`install` sets), which would otherwise let the run go on to its end as
    if Ctrl-C had never been pressed. The simulation's tick calls this: such a signal stops
    the run one control tick later. A no-op outside the main thread."""
    if _lost and threading.current_thread() is threading.main_thread():
        signum = _lost[0]
        _lost.clear()
        raise KeyboardInterrupt(f"signal {signum}")


def handlers() -> dict[int, Any]:
    """The current handlers of the stop signals (for :func:`restore`); empty outside the
    main thread."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {s: signal.getsignal(s) for s in STOP_SIGNALS}


def restore(saved: dict[int, Any]) -> None:
    """Put back the handlers :func:`handlers` returned: a command run in-process (a test,
    a notebook) must not leave its caller ignoring Ctrl-C, nor the caller's children,
    which inherit ignored signals."""
    if threading.current_thread() is not threading.main_thread():
        return
    for s, handler in saved.items():
        if handler is not None:
            signal.signal(s, handler)


def ignore_further() -> None:
    """Ignore the stop signals from now on (the run is ending and says so)."""
    _lost.clear()
    if threading.current_thread() is not threading.main_thread():
        return
    for s in STOP_SIGNALS:
        signal.signal(s, signal.SIG_IGN)


_holding: list[list[int]] = []
"""The signals caught by each :func:`deferred` block now open, outermost first."""


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold the stop signals back while the block runs (e.g. while a command writes its
    set of output files), then raise the KeyboardInterrupt one of them would have raised:
    the outputs are complete, not cut between two files. A no-op outside the main
    thread.

    Only the outermost open block raises; a nested one hands what it caught to the block
    around it. A compiled extension's initialisation imports its dependencies from C++
    (pybind11), which dropped a KeyboardInterrupt raised in a dependency's hold: measured,
    ``run --backend sim`` given SIGINT or SIGTERM 0.02-0.03 s after MuJoCo's library was
    mapped went on to its end and exited 0 in 3 of 80 tries (``mujoco._specs`` importing
    its dependencies), and twice in one whole-suite run."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {s: signal.signal(s, lambda signum, frame: caught.append(signum))
                for s in STOP_SIGNALS if signal.getsignal(s) is not signal.SIG_IGN}
    _holding.append(caught)
    try:
        yield
    finally:
        _holding.pop()
        for s, old in previous.items():
            signal.signal(s, old)
    if caught:
        if _holding:                    # nested: the enclosing block raises it
            _holding[-1].extend(caught)
            return
        note(caught[0])
        raise KeyboardInterrupt(f"signal {caught[0]}")
