"""The guardian: a small process that turns torque off when ``locoadapt run`` dies.

The XM430's Bus Watchdog(98) stops a servo whose host went silent, but the firmware keeps
torque on: after ``kill -9`` of a run (or a crash of the interpreter) the robot holds its
last pose under torque until someone switches the power off. The guardian closes that gap
on the host side.

:class:`DynamixelPlant <locoadapt.hardware.dynamixel.DynamixelPlant>` (with
``DynamixelConfig.guardian``, as ``locoadapt run --backend dynamixel`` sets it) starts it
right after opening the port, with :meth:`Guardian.start`:
``python -m locoadapt.hardware.guardian`` in a session of its own
(``start_new_session``: a SIGKILL of the run or of its process group, or a Ctrl-C in the
terminal, does not reach it), given through ``pass_fds``

- one end of a socket pair to the run (nothing else of the run: ``close_fds``),
- the run's own serial-port file descriptor (the same open file: the port's settings and
  its ``TIOCEXCL``; no reopen, which the exclusive port would refuse), and
- the descriptor that holds the port's ``flock`` (:class:`~locoadapt.hardware.dynamixel.
  PortLock`), so that no other program takes the bus before the guardian is done.

While the run lives the guardian only waits on the socket: it never reads or writes the
bus. It says :data:`READY` once it is set up; the plant waits for that before torque can be
turned on. Then:

- :data:`DONE` from the run (its own torque off confirmed by every servo, at the normal
  end, after Ctrl-C, SIGTERM, a fault): the guardian exits and writes nothing. The plant
  waits for it to exit before it closes the port.
- end of file (the run died: ``kill -9``, a crash; the kernel closes its end): the
  guardian waits until the bus is quiet (no reply byte for :data:`QUIET_S`, at most
  :data:`QUIET_MAX_S`: the run's last instruction may still be answered), drops the input,
  sends :data:`PADDING_BYTES` zero bytes (a packet the run left half-written is then
  complete, fails its CRC and is dropped; the servos resynchronise on the next Protocol
  2.0 header), then Torque Enable(64) = 0 as a broadcast Write and as a Sync Write to
  every servo of the calibration, :data:`REPEATS` times, through ``dynamixel_sdk``'s
  ``PacketHandler``; reads every servo's Torque Enable back (a unicast write where one
  still reads 1), says on stderr in one line how many confirmed, removes the dead run's
  port note and exits.

From the run's death to the torque-off packets takes the quiet wait and a few ms
(measured on the emulator: see tests/hardware/test_hw_safety.py), well inside the
240 ms watchdog (:data:`~locoadapt.hardware.safety.WATCHDOG_S`). If the guardian dies as
well (the host loses power), the servos hold under torque where the watchdog stopped them:
the firmware's behaviour, and the reason the robot needs a hardware e-stop.
"""

from __future__ import annotations

import os
import select
import socket
import subprocess
import sys
import time
from dataclasses import dataclass

MODULE = "locoadapt.hardware.guardian"
READY = b"R"
"""Guardian -> run: set up, watching."""
DONE = b"D"
"""Run -> guardian: torque is off, exit without writing."""
BROADCAST_ID = 0xFE
QUIET_S = 0.010
"""No byte from the bus for this long (s): the run's last exchange is over."""
QUIET_MAX_S = 0.050
"""Longest wait for a quiet bus (s) before the torque-off packets go anyway."""
PADDING_BYTES = 256
"""Zero bytes sent before the torque-off packets: more than the longest instruction packet
a run sends (the 18-servo Goal Position Sync Write, 104 bytes), so a packet left
half-written by the dead run is completed, fails its CRC and is dropped."""
REPEATS = 3
"""Times the broadcast Write and the Sync Write of Torque Enable = 0 are sent."""
REPEAT_GAP_S = 0.002
"""Pause between the repeats (s)."""
CONFIRM_TRIES = 3
"""Reads of one servo's Torque Enable before it counts as unconfirmed."""
READY_TIMEOUT_S = 60.0
"""Failsafe for the guardian's start (s; a Python start, far less when idle)."""
EXIT_TIMEOUT_S = 10.0
"""Failsafe for the guardian's exit after :data:`DONE` or end of file (s)."""


class GuardianError(Exception):
    """The guardian could not be started (the plant raises it as a hardware fault)."""


@dataclass(frozen=True)
class GuardianConfig:
    """What the guardian process is given (its command line, in this order).

    Attributes:
        socket_fd: its end of the socket pair to the run.
        port_fd: the run's serial-port descriptor (shared open file).
        lock_fd: the descriptor holding the port's ``flock`` (-1: none).
        port: the port's name (messages, the port note).
        baud: the bus baud rate (the SDK's packet timeouts).
        latency_timer_ms: the adapter's latency figure (the SDK's packet timeouts).
        run_pid: the run's process ID (messages, the port note).
        ids: the servo IDs to confirm (the broadcast reaches every servo).
        torque_enable_address: Torque Enable's address (the run's control table; the
            guardian imports no more than the SDK, so that it starts in tens of ms).
    """

    socket_fd: int
    port_fd: int
    lock_fd: int
    port: str
    baud: int
    latency_timer_ms: float
    run_pid: int
    ids: tuple[int, ...]
    torque_enable_address: int

    def argv(self) -> list[str]:
        return [str(self.socket_fd), str(self.port_fd), str(self.lock_fd), self.port,
                str(self.baud), repr(float(self.latency_timer_ms)), str(self.run_pid),
                ",".join(str(i) for i in self.ids), str(self.torque_enable_address)]

    @classmethod
    def from_argv(cls, argv: list[str]) -> GuardianConfig:
        if len(argv) != 9:
            raise ValueError(f"expected 9 arguments, got {len(argv)}")
        s, p, lk, port, baud, lat, pid, ids, address = argv
        return cls(int(s), int(p), int(lk), port, int(baud), float(lat), int(pid),
                   tuple(int(i) for i in ids.split(",") if i), int(address))


# --- the run's side -------------------------------------------------------------------
class Guardian:
    """The run's handle on its guardian process (see the module docstring)."""

    def __init__(self, proc: subprocess.Popen, sock: socket.socket) -> None:
        self.proc = proc
        self._sock = sock

    @property
    def pid(self) -> int:
        return self.proc.pid

    @classmethod
    def start(cls, port_fd: int, lock_fd: int, port: str, baud: int,
              latency_timer_ms: float, ids: tuple[int, ...],
              torque_enable_address: int) -> Guardian:
        """Start the guardian (it is not watching before :meth:`wait_ready`)."""
        mine, theirs = socket.socketpair()
        cfg = GuardianConfig(theirs.fileno(), port_fd, lock_fd, port, baud, latency_timer_ms,
                             os.getpid(), tuple(ids), torque_enable_address)
        fds = tuple(fd for fd in (cfg.socket_fd, port_fd, lock_fd) if fd >= 0)
        try:
            proc = subprocess.Popen([sys.executable, "-m", MODULE, *cfg.argv()],
                                    pass_fds=fds, start_new_session=True,
                                    stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
        except OSError as err:
            mine.close()
            raise GuardianError(f"cannot start the guardian process: {err}") from None
        finally:
            theirs.close()
        return cls(proc, mine)

    def wait_ready(self, timeout_s: float = READY_TIMEOUT_S) -> None:
        """Return once the guardian watches; a GuardianError if it does not say so."""
        self._sock.settimeout(timeout_s)
        try:
            got = self._sock.recv(1)
        except OSError:  # socket.timeout is an OSError
            got = b""
        finally:
            self._sock.settimeout(None)
        if got != READY:
            self.stop(done=True)
            raise GuardianError(f"the guardian process did not start (exit status "
                                f"{self.proc.returncode})")

    def stop(self, done: bool) -> None:
        """End the guardian: ``done`` (torque is off) tells it to exit without writing;
        otherwise it gets end of file and turns torque off itself. Waits for its exit
        (:data:`EXIT_TIMEOUT_S`; a guardian told ``done`` that is still there then is
        killed)."""
        try:
            if done:
                self._sock.sendall(DONE)
        except OSError:     # it is gone already
            pass
        finally:
            self._sock.close()
        try:
            self.proc.wait(EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            if done:
                self.proc.kill()
                self.proc.wait()


# --- the guardian's side --------------------------------------------------------------
_port_class = None


def _fd_port_class():
    """``dynamixel_sdk.PortHandler`` over an inherited descriptor: no open, no close of
    the device, no change of its settings (they belong to the shared open file)."""
    global _port_class
    if _port_class is not None:
        return _port_class
    import termios

    import dynamixel_sdk as sdk

    from locoadapt.hardware.transport import bytes_waiting, drain

    class FdPort(sdk.PortHandler):
        def __init__(self, fd: int, name: str, baud: int, latency_timer_ms: float) -> None:
            super().__init__(name)
            self.fd = fd
            self.is_open = True
            self.baudrate = baud
            self.tx_time_per_byte = 1000.0 * 10 / baud     # ms, 10 bits per byte
            self.latency_timer_ms = latency_timer_ms

        def openPort(self):  # noqa: N802 (SDK name)
            return True

        def closePort(self):  # noqa: N802
            self.is_open = False

        def clearPort(self):  # noqa: N802
            try:
                termios.tcflush(self.fd, termios.TCIFLUSH)
            except termios.error:       # an emulated bus's socket
                drain(self.fd)

        def setBaudRate(self, baudrate):  # noqa: N802 (the run set it)
            return baudrate == self.baudrate

        def getBytesAvailable(self):  # noqa: N802
            return bytes_waiting(self.fd)

        def readPort(self, length):  # noqa: N802
            ready, _, _ = select.select([self.fd], [], [], 0.001)
            if not ready:
                return b""
            try:
                return os.read(self.fd, length)
            except BlockingIOError:
                return b""

        def writePort(self, packet):  # noqa: N802
            data = memoryview(bytes(packet))
            sent, deadline = 0, time.monotonic() + 0.1
            while sent < len(data) and time.monotonic() < deadline:
                try:
                    sent += os.write(self.fd, data[sent:])
                except BlockingIOError:
                    select.select([], [self.fd], [], 0.005)
            return sent

        def setPacketTimeout(self, packet_length):  # noqa: N802
            self.packet_start_time = self.getCurrentTime()
            self.packet_timeout = (self.tx_time_per_byte * packet_length
                                   + self.latency_timer_ms * 2.0 + 2.0)

    _port_class = FdPort
    return FdPort


def _wait_quiet(fd: int) -> None:
    """Read (and drop) what the bus still sends until :data:`QUIET_S` passes without a
    byte, at most :data:`QUIET_MAX_S`."""
    end = time.monotonic() + QUIET_MAX_S
    while True:
        left = end - time.monotonic()
        if left <= 0:
            return
        ready, _, _ = select.select([fd], [], [], min(QUIET_S, left))
        if not ready:
            return
        try:
            if not os.read(fd, 4096):
                return
        except BlockingIOError:
            pass


def torque_off(cfg: GuardianConfig) -> tuple[int, ...]:
    """Torque Enable = 0 on every servo (module docstring); returns the IDs that did not
    confirm."""
    import dynamixel_sdk as sdk

    port = _fd_port_class()(cfg.port_fd, cfg.port, cfg.baud, cfg.latency_timer_ms)
    ph = sdk.PacketHandler(2.0)
    address = cfg.torque_enable_address
    _wait_quiet(cfg.port_fd)
    port.clearPort()
    port.writePort(bytes(PADDING_BYTES))
    sync = sdk.GroupSyncWrite(port, ph, address, 1)
    for dxl_id in cfg.ids:
        sync.addParam(dxl_id, [0])
    for k in range(REPEATS):
        if k:
            time.sleep(REPEAT_GAP_S)
        port.is_using = False
        ph.write1ByteTxOnly(port, BROADCAST_ID, address, 0)
        port.is_using = False
        sync.txPacket()
    failed = []
    for dxl_id in cfg.ids:
        for _ in range(CONFIRM_TRIES):
            port.is_using = False
            value, result, _ = ph.read1ByteTxRx(port, dxl_id, address)
            if result == sdk.COMM_SUCCESS and value == 0:
                break
            if result == sdk.COMM_SUCCESS:
                port.is_using = False
                ph.write1ByteTxRx(port, dxl_id, address, 0)
        else:
            failed.append(dxl_id)
    return tuple(failed)


def _remove_note(cfg: GuardianConfig) -> None:
    """The dead run's port note (PortLock's), if it still names the run: the guardian
    holds the lock, so no other program wrote it since."""
    import tempfile
    from pathlib import Path

    real = os.path.realpath(cfg.port)
    note = Path(tempfile.gettempdir()) / ("locoadapt-port" + real.replace("/", "_")
                                          + ".holder")
    try:
        if note.read_text().startswith(f"process {cfg.run_pid} "):
            note.unlink()
    except OSError:
        pass


def _exclusive_off(fd: int) -> None:
    """``TIOCNXCL``, as the run's own close does (the port opens again for others)."""
    import fcntl
    import termios

    try:
        fcntl.ioctl(fd, termios.TIOCNXCL)
    except (OSError, AttributeError):
        pass


def _say(line: str) -> None:
    try:
        print(line, file=sys.stderr, flush=True)
    except OSError:     # the run's stderr is gone (a closed pipe)
        pass


def watch(cfg: GuardianConfig) -> int:
    """The guardian's life: ready, wait, then exit (DONE) or turn torque off (EOF)."""
    import dynamixel_sdk  # noqa: F401  (imported before the run can die)

    _fd_port_class()
    sock = socket.socket(fileno=cfg.socket_fd)
    os.fstat(cfg.port_fd)       # the port descriptor arrived (OSError otherwise)
    sock.sendall(READY)
    while True:
        try:
            got = sock.recv(64)
        except InterruptedError:
            continue
        except OSError:
            got = b""
        if not got or DONE in got:
            break
    sock.close()
    if got:
        return 0
    t0 = time.monotonic()
    try:
        failed = torque_off(cfg)
    except OSError as err:
        _say(f"locoadapt guardian: the run (process {cfg.run_pid}) died; torque off on "
             f"{cfg.port} failed: {err}: switch the servo power off")
        return 1
    took_ms = (time.monotonic() - t0) * 1e3
    n = len(cfg.ids)
    ok = f"{n - len(failed)} of {n} servos confirm"
    if failed:
        ok += f" (not: IDs {', '.join(str(i) for i in failed)}: switch the servo power off)"
    _say(f"locoadapt guardian: the run (process {cfg.run_pid}) died without turning torque "
         f"off; Torque Enable = 0 sent to every servo on {cfg.port} in {took_ms:.0f} ms; "
         f"{ok}")
    _exclusive_off(cfg.port_fd)
    _remove_note(cfg)
    return 0 if not failed else 1


def main(argv: list[str] | None = None) -> int:
    try:
        cfg = GuardianConfig.from_argv(list(sys.argv[1:] if argv is None else argv))
    except ValueError as err:
        _say(f"locoadapt guardian: bad arguments ({err}); it is started by the Dynamixel "
             f"plant, not by hand")
        return 2
    return watch(cfg)


if __name__ == "__main__":
    sys.exit(main())
