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
import threading
from collections.abc import Iterator
from typing import Any

STOP_SIGNALS: tuple[int, ...] = tuple(
    s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None))
    if s is not None)
"""The signals handled like Ctrl-C."""

_received: list[int] = []
_settled: list[bool] = [False]
"""Whether the stop signal was seen to act (the run ended, or :func:`raise_if_lost` raised
its KeyboardInterrupt again)."""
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
    _settled[0] = False
    if threading.current_thread() is not threading.main_thread():
        return
    for s in STOP_SIGNALS:
        if s not in _IGNORED_AT_START:
            signal.signal(s, _raise)


def raise_if_lost() -> None:
    """Raise again, once, the KeyboardInterrupt of a stop signal the run is still running
    after. A KeyboardInterrupt raised while the main thread was inside a ``__del__``, a
    weakref callback or a GC pass is printed as "Exception ignored" (or not at all, under a
    silent ``sys.unraisablehook``) and then forgotten: the run would go on to its end as if
    Ctrl-C had never been pressed. The simulation's tick calls this, so such a signal stops
    the run one control tick later. A no-op outside the main thread, and once the run is
    ending (:func:`ignore_further`)."""
    if _received and not _settled[0] and threading.current_thread() is threading.main_thread():
        _settled[0] = True
        raise KeyboardInterrupt(f"signal {_received[0]}")


def ignore_further() -> None:
    """Ignore the stop signals from now on (the run is ending and says so)."""
    _settled[0] = True
    if threading.current_thread() is not threading.main_thread():
        return
    for s in STOP_SIGNALS:
        signal.signal(s, signal.SIG_IGN)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold the stop signals back while the block runs (e.g. while a command writes its
    set of output files), then raise the KeyboardInterrupt one of them would have raised:
    the outputs are complete, not cut between two files. A no-op outside the main
    thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {s: signal.signal(s, lambda signum, frame: caught.append(signum))
                for s in STOP_SIGNALS if signal.getsignal(s) is not signal.SIG_IGN}
    try:
        yield
    finally:
        for s, old in previous.items():
            signal.signal(s, old)
    if caught:
        note(caught[0])
        raise KeyboardInterrupt(f"signal {caught[0]}")
