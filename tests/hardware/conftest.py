"""Fixtures for the hardware tests: emulated buses on ptys, plants that talk to them
through the real ``dynamixel_sdk`` (no mocks)."""

from __future__ import annotations

import pytest

from locoadapt.hardware.emulator import BusEmulator, EmulatorConfig


@pytest.fixture(scope="module", autouse=True)
def _realtime(realtime):
    """Every hardware test runs at the raised priority (tests/conftest.py ``realtime``)."""
    return realtime


RAW_SDK_LATENCY_MS = 100
"""The SDK's latency figure for tests that use the plain SDK classes on the emulator (its
packet timeout is twice it plus the bytes' time): those tests check the protocol's values
and rules, not reply times, and the emulated servos share the interpreter and the cores
with the test (with the SDK's 16 ms, replies were late 5 times in a row on a busy machine)."""


class _SerialOrSocket:
    """The names of pyserial that ``dynamixel_sdk.PortHandler`` uses, with ``Serial``
    opening an emulated bus's socket through :class:`~locoadapt.hardware.transport.
    SocketSerial` (and anything else through pyserial)."""

    def __init__(self, serial) -> None:
        self._serial = serial
        self.EIGHTBITS = serial.EIGHTBITS

    def Serial(self, port, **kwargs):  # noqa: N802 (pyserial's name)
        from locoadapt.hardware.transport import SocketSerial, is_socket

        return SocketSerial(port, **kwargs) if is_socket(port) else self._serial.Serial(
            port=port, **kwargs)


@pytest.fixture
def raw_sdk_timeouts(monkeypatch):
    """The plain SDK classes in a test: its latency figure raised to
    :data:`RAW_SDK_LATENCY_MS`, and its ``PortHandler`` able to open the socket of an
    emulated bus (pyserial's ``Serial`` swapped for the socket's port object there; the
    SDK's own code unchanged)."""
    import dynamixel_sdk.port_handler as ph

    monkeypatch.setattr(ph, "LATENCY_TIMER", RAW_SDK_LATENCY_MS)
    monkeypatch.setattr(ph, "serial", _SerialOrSocket(ph.serial))


TEST_TRANSPORT = "socket"
"""The emulated buses' transport in tests (:mod:`locoadapt.hardware.transport`), unless a
test asks for the pty (a port speed, the ``emulate`` command; the plain SDK's
``PortHandler`` opens the socket with :func:`raw_sdk_timeouts`). A pty's bytes wait on a
kernel worker thread that the tests' ``SCHED_RR`` does not reach: in the whole suite
beside two CPU burners a reply missed its ~6-10 ms packet timeout (a retry too many, a
second servo silent) in 1 of 6 fresh runs at ``b933c5d``, and with the plain-SDK tests
still on the pty (``5bffc89``) a ping missed its 200 ms timeout in 1 of 2 loaded runs.
A socket hands the bytes over in the writer's system call."""


@pytest.fixture
def make_emulator():
    """Factory: ``make_emulator(**EmulatorConfig fields)`` -> a started emulator, stopped
    after the test (on :data:`TEST_TRANSPORT` unless ``transport`` is given)."""
    started = []

    def make(**kwargs) -> BusEmulator:
        kwargs.setdefault("transport", TEST_TRANSPORT)
        emu = BusEmulator(EmulatorConfig(**kwargs)).start()
        started.append(emu)
        return emu

    yield make
    for emu in started:
        emu.stop()
        assert emu.error is None, f"emulator thread failed: {emu.error!r}"


@pytest.fixture
def emulator(make_emulator) -> BusEmulator:
    """A servo-mode emulator of 18 XM430s, IDs 1..18, real time."""
    return make_emulator()



class LineReader:
    """The lines of a subprocess pipe, read by a thread, so that a test waits for a line
    (an event) instead of sleeping. ``wait(predicate, timeout_s, what)`` returns the first
    new line that satisfies ``predicate``; ``timeout_s`` is a failsafe far above the idle
    time, and the failure says what was waited for and what came."""

    def __init__(self, stream, other: LineReader | None = None) -> None:
        import queue
        import threading

        self.other = other      # its lines go into the failure messages too
        self.lines: list[str] = []
        self._queue: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:
        try:
            for line in iter(stream.readline, ""):
                self._queue.put(line.rstrip("\n"))
        except ValueError:      # the test closed the pipe
            pass
        finally:
            self._queue.put(None)
            stream.close()

    def wait(self, predicate, timeout_s: float, what: str) -> str:
        import queue
        import time

        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            try:
                line = self._queue.get(timeout=max(0.0, left))
            except queue.Empty:
                pytest.fail(f"waited {timeout_s:g} s for {what}; got {self._got()}")
            if line is None:
                pytest.fail(f"the stream ended before {what}; got {self._got()}")
            self.lines.append(line)
            if predicate(line):
                return line

    def _got(self) -> str:
        """What came (only on a failure), with the other stream's lines once it ends."""
        if self.other is not None:
            self.other._thread.join(timeout=30)
            while not self.other._queue.empty():
                line = self.other._queue.get()
                if line is not None:
                    self.other.lines.append(line)
        return f"{self.lines!r}" + ("" if self.other is None else
                                    f", other stream {self.other.lines!r}")

    def rest(self, timeout_s: float, what: str) -> list[str]:
        """Every further line until the stream ends (the process exited)."""
        import queue
        import time

        deadline = time.monotonic() + timeout_s
        out = []
        while True:
            try:
                line = self._queue.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                pytest.fail(f"waited {timeout_s:g} s for {what}; got {self._got()}")
            if line is None:
                return out
            self.lines.append(line)
            out.append(line)


def wait_for(condition, timeout_s: float, what: str, poll_s: float = 0.01):
    """Poll ``condition()`` until it is truthy (an event in another thread or process);
    ``timeout_s`` is a failsafe, the failure names ``what``."""
    import time

    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"waited {timeout_s:g} s for {what}")
        time.sleep(poll_s)


@pytest.fixture
def lines():
    """``lines(stream)`` -> a :class:`LineReader` of a subprocess pipe."""
    return LineReader


@pytest.fixture
def until():
    """``until(condition, timeout_s, what)``: :func:`wait_for`."""
    return wait_for
