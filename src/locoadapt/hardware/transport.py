"""How the emulated bus reaches a program: a pseudo-terminal or a Unix-domain socket.

The emulator (:mod:`locoadapt.hardware.emulator`) serves one transport, picked by name
from :data:`TRANSPORTS` (``EmulatorConfig.transport``):

- ``pty`` (default, and what ``locoadapt emulate`` serves): a pseudo-terminal in raw mode.
  Any program opens its slave path as a serial port, the unmodified ``dynamixel_sdk``
  ``PortHandler`` and DYNAMIXEL Wizard included, and its port speed is seen (a master at
  another baud rate is not heard). The kernel moves a pty's bytes in a worker thread
  (``kworker/u*:*-events_unbound``, nice 0) that no process priority reaches; on a busy
  machine a reply then waits 100-240 ms (tests/conftest.py ``BUS_STALL_S``), beyond any
  packet timeout.
- ``socket``: a listening Unix-domain stream socket at a path in a fresh temporary
  folder. The kernel hands the bytes to the reader within the writer's own system call,
  with no worker thread between them, so the replies' timing is the emulator's and the
  reader's scheduling only. One master at a time: a new connection replaces the old one.
  It carries no baud rate (every master is heard). Programs open it through
  :class:`SocketSerial`, which :class:`~locoadapt.hardware.dynamixel.BusPort` (and so
  ``DynamixelPlant`` and every ``locoadapt`` command with ``--port``) uses for a path that
  is a socket; the plain SDK ``PortHandler`` (pyserial) cannot open it.

Both sides use ``select`` and never spin.
"""

from __future__ import annotations

import os
import select
import shutil
import socket
import stat
import sys
import tempfile
import termios
import time
import tty


class PtyTransport:
    """The emulator's end of a pseudo-terminal (raw mode)."""

    name = "pty"

    def __init__(self) -> None:
        self._master = self._slave = -1
        self.port = ""

    def open(self) -> str:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave, termios.TCSANOW)
        tty.setraw(self._master, termios.TCSANOW)
        self.port = os.ttyname(self._slave)
        return self.port

    def wait_fds(self) -> list[int]:
        return [self._master]

    def read(self, ready: list[int]) -> bytes | None:
        """The bytes that arrived (None: nothing for the servos in ``ready``)."""
        if self._master not in ready:
            return None
        try:
            return os.read(self._master, 4096)
        except OSError:
            time.sleep(0.01)
            return None

    def write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            n = os.write(self._master, view)
            view = view[n:]

    def speed(self) -> int | None:
        """The master's termios speed constant (None: unknown)."""
        try:
            return termios.tcgetattr(self._master)[4]
        except termios.error:
            return None

    def close(self) -> None:
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = -1


class SocketTransport:
    """The emulator's end of a Unix-domain stream socket: a listener at ``port`` and the
    connection of the current master."""

    name = "socket"

    def __init__(self) -> None:
        self._dir = ""
        self._listener: socket.socket | None = None
        self._conn: socket.socket | None = None
        self.port = ""

    def open(self) -> str:
        self._dir = tempfile.mkdtemp(prefix="locoadapt-bus-")
        self.port = os.path.join(self._dir, "bus.sock")
        self._listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._listener.bind(self.port)
        self._listener.listen(4)
        return self.port

    def wait_fds(self) -> list[int]:
        fds = [self._listener.fileno()]
        if self._conn is not None:
            fds.append(self._conn.fileno())
        return fds

    def read(self, ready: list[int]) -> bytes | None:
        if self._listener.fileno() in ready:
            conn, _ = self._listener.accept()
            self._drop_conn()            # one master at a time: the newest one
            self._conn = conn
        if self._conn is None or self._conn.fileno() not in ready:
            return None
        try:
            data = self._conn.recv(4096)
        except OSError:
            data = b""
        if not data:                     # the master closed its port
            self._drop_conn()
            return None
        return data

    def write(self, data: bytes) -> None:
        if self._conn is None:
            return                       # nobody on the bus: the bytes go nowhere
        try:
            self._conn.sendall(data)
        except OSError:
            self._drop_conn()

    def speed(self) -> int | None:
        return None                      # a socket has no baud rate

    def _drop_conn(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def close(self) -> None:
        self._drop_conn()
        if self._listener is not None:
            self._listener.close()
            self._listener = None
        if self._dir:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = ""


TRANSPORTS = {t.name: t for t in (PtyTransport, SocketTransport)}
"""Transport name -> class (``EmulatorConfig.transport``)."""


def is_socket(path: str) -> bool:
    """Whether ``path`` names a Unix-domain socket (an emulated bus's ``socket`` port)."""
    try:
        return stat.S_ISSOCK(os.stat(path).st_mode)
    except (OSError, ValueError):
        return False


class SocketSerial:
    """The part of ``serial.Serial`` that ``dynamixel_sdk.PortHandler`` uses, over a
    connection to a ``socket`` transport: ``read(n)`` returns when ``n`` bytes came or
    ``timeout`` s passed (0: what is there now), as pyserial's does; ``write``,
    ``in_waiting``, ``reset_input_buffer``, ``flush``, ``close``, ``fileno``."""

    def __init__(self, port: str, baudrate: int = 1_000_000, timeout: float | None = 0,
                 **_ignored) -> None:
        self.port = port
        self.baudrate = baudrate
        self.timeout = timeout
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            self._sock.connect(port)
        except OSError:
            self._sock.close()
            raise
        self._sock.setblocking(False)
        self.is_open = True

    def fileno(self) -> int:
        return self._sock.fileno()

    def read(self, size: int = 1) -> bytes:
        out = bytearray()
        deadline = None if self.timeout is None else time.monotonic() + self.timeout
        while len(out) < size:
            try:
                chunk = self._sock.recv(size - len(out))
            except BlockingIOError:
                chunk = None
            if chunk == b"":
                break                    # the emulator went away
            if chunk:
                out += chunk
                continue
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                break
            select.select([self._sock], [], [], left)
        return bytes(out)

    def write(self, data) -> int:
        self._sock.setblocking(True)
        try:
            self._sock.sendall(bytes(data))
        finally:
            self._sock.setblocking(False)
        return len(data)

    @property
    def in_waiting(self) -> int:
        return bytes_waiting(self._sock.fileno())

    def reset_input_buffer(self) -> None:
        drain(self._sock.fileno())

    def flush(self) -> None:
        """Nothing to do: ``write`` returns once the kernel holds every byte."""

    def close(self) -> None:
        if self.is_open:
            self._sock.close()
            self.is_open = False


def bytes_waiting(fd: int) -> int:
    """The bytes that can be read from ``fd`` now (``FIONREAD``: a tty or a socket)."""
    import fcntl

    buf = bytearray(4)
    fcntl.ioctl(fd, termios.FIONREAD, buf)
    return int.from_bytes(buf, sys.byteorder)


def drain(fd: int) -> None:
    """Read and drop what is waiting on ``fd`` now (a socket's ``tcflush``)."""
    while select.select([fd], [], [], 0)[0]:
        try:
            if not os.read(fd, 4096):
                return
        except BlockingIOError:
            return
