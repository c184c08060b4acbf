"""The real-robot back end: 18 XM430-W350s on a Dynamixel bus, through ``dynamixel_sdk``.

:class:`DynamixelPlant` is the plant the 60 Hz loop drives on the real MORF (or on the bus
emulator, :mod:`locoadapt.hardware.emulator`, through exactly the same code path):

``reset() -> obs``
    Connects if needed (see below), reads the servos, writes each servo's present position
    as its goal (clipped to the joint limits) and turns torque on, so nothing jumps.
``step(commands) -> obs``
    ``commands`` (1, 18) joint targets (rad). Clips them to the joint limits (counted in
    ``obs.status``; an out-of-range value is never sent), converts them through the
    calibration, sends them with one Group Sync Write of Goal Position(116), then reads
    Present Current + Velocity + Position (the contiguous block 126..135) of every servo
    with one Sync Read (or Fast Sync Read). Does not sleep: the caller paces the loop
    (:class:`~locoadapt.hardware.pacing.Pacer`).
``close()``
    Turns torque off on every servo and closes the port. Also done by the context
    manager, on Ctrl-C (SIGINT), SIGTERM and SIGHUP, at interpreter exit and on every
    exception path.

Observation units: ``joint_pos`` rad (Present Position, 4096 counts/rev, through the
calibration), ``joint_vel`` rad/s (0.229 rev/min per unit), ``joint_torque`` N m estimated
from Present Current (2.69 mA per unit) times the torque constant 4.1 N m / 2.3 A =
1.78 N m/A (stall torque over stall current at 12 V, e-manual; gearbox losses included).

Connecting (``open()``, also called by ``reset()``) checks everything before anything
moves: the baud rate is one the XM430 supports (and the SDK can set), the port opens, every
servo of the calibration answers a ping, reports model number 1020 (XM430-W350), is in
position control mode, has no hardware error, and reads a joint angle within the joint
limits (plus a margin): otherwise a :class:`~locoadapt.errors.UserError` with one line
naming the servo, and no goal position is sent, torque is never enabled.

Fault handling (all counts in :class:`DynamixelConfig`):

- A read that fails (no status packet, corrupt status packet, timeout) is retried up to
  ``max_retries`` times within the tick, but no retry starts after
  ``retry_budget_fraction`` of the tick period has passed.
- A tick whose read still fails returns the last good measurements (``status.stale``) and
  the controller's targets are still sent.
- After ``max_failed_ticks`` consecutive failed ticks, or as soon as a servo reports a
  hardware error (alert bit or Hardware Error Status(70)), the plant enters the safe state
  ``hold``: the controller's targets are ignored and the last targets sent before the
  trouble are re-sent every tick; one line says what happened and which servo.
- ``torque_off_timeout_s`` (in ticks of the control period) after entering ``hold``, the
  plant turns torque off and ``step`` raises :class:`BusFault` (a ``UserError``) with one
  line. A loop should end the episode as soon as ``obs.status.safe_state != "ok"``.
- Ticks whose bus cycle took longer than the control period are counted
  (``bus_overruns``).

The SDK's packet timeout is ``bytes x 10 / baud + 2 x latency_timer_ms + 2 ms``; its
default latency figure is 16 ms (the FTDI default), i.e. a lost reply costs about 38 ms,
more than two ticks. With the adapter's USB latency timer set to 1 ms (see
docs/real_robot.md) set ``latency_timer_ms=1`` here: a lost reply then costs about 8 ms,
and a retry fits in the tick. :class:`BusPort` is the SDK's ``PortHandler`` with that
figure configurable and reads that block for at most ``read_block_s`` instead of
spinning (the SDK polls a non-blocking port in a loop otherwise).
"""

from __future__ import annotations

import atexit
import math
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from locoadapt.errors import UserError, install_hint
from locoadapt.hardware import control_table as ct
from locoadapt.hardware.calibration import Calibration, CommandLimiter, JointLimits
from locoadapt.hardware.plant import (
    SAFE_HOLD,
    SAFE_OK,
    SAFE_TORQUE_OFF,
    PlantObservation,
    PlantStatus,
    TickTiming,
    as_command_row,
)
from locoadapt.hardware.preflight import run_preflight
from locoadapt.hardware.safety import WATCHDOG_S, HardwareFault, watchdog_units
from locoadapt.hardware.transport import SocketSerial, is_socket

try:  # the 'hardware' extra
    import dynamixel_sdk as sdk
except ImportError:  # pragma: no cover - exercised only without the extra
    sdk = None

PROTOCOL_VERSION = 2.0
SDK_BAUD_RATES = (9_600, 57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)
"""XM430 baud rates that ``dynamixel_sdk.PortHandler`` (4.1) can set (it has no 4.5 Mbps)."""


_EEPROM_LENGTH = ct.TORQUE_ENABLE.address
"""Bytes 0..63: the EEPROM area, read in one transaction at connect."""


class BusFault(HardwareFault):
    """The bus failed during operation (or a servo reports a hardware error); torque has
    been turned off. One-line message; a hardware fault, not bad input."""


def require_sdk():
    """The ``dynamixel_sdk`` module, or a UserError telling how to install it."""
    if sdk is None:
        raise UserError("the Dynamixel back end needs dynamixel-sdk: install the extra "
                        f"with {install_hint('hardware')}")
    return sdk


def check_baud(baud: int) -> int:
    """``baud`` if the XM430 and the SDK support it, else a UserError."""
    if baud not in ct.BAUD_TO_VALUE:
        rates = ", ".join(f"{b:,}" for b in sorted(ct.BAUD_TO_VALUE))
        raise UserError(f"--baud {baud}: not an XM430-W350 baud rate ({rates})")
    if baud not in SDK_BAUD_RATES:
        raise UserError(f"--baud {baud}: dynamixel-sdk's PortHandler cannot set it; use one "
                        f"of {', '.join(f'{b:,}' for b in SDK_BAUD_RATES)}")
    return baud


_COMM_WORDS = {
    -1000: "port busy",
    -1001: "could not send the instruction packet",
    -1002: "no status packet",
    -2000: "bad instruction packet",
    -3001: "no status packet (timeout)",
    -3002: "corrupt status packet (bad CRC or truncated)",
    -9000: "not available",
}


def describe_result(result: int) -> str:
    """Words for an SDK communication result code."""
    return _COMM_WORDS.get(result, f"communication result {result}")


_port_class = None


def port_class():
    """:class:`BusPort`: ``dynamixel_sdk.PortHandler`` with a configurable latency figure
    and blocking reads (defined lazily so that importing this module needs no SDK)."""
    global _port_class
    if _port_class is not None:
        return _port_class
    base = require_sdk().PortHandler

    class BusPort(base):
        """The SDK's PortHandler with two changes, both timing only:

        - ``latency_timer_ms`` replaces the SDK's fixed 16 ms in the packet timeout
          (``bytes x tx_time + 2 x latency + 2 ms``);
        - reads block in ``select`` for up to ``read_block_s`` instead of returning at
          once, so the SDK's receive loop sleeps instead of spinning.
        """

        def __init__(self, port_name: str, latency_timer_ms: float = 16.0,
                     read_block_s: float = 0.001) -> None:
            super().__init__(port_name)
            self.latency_timer_ms = float(latency_timer_ms)
            self.read_block_s = float(read_block_s)

        def openPort(self):  # noqa: N802 (SDK name)
            self._lock = PortLock(self.port_name)   # before the SDK opens (and flushes) it
            try:
                return super().openPort()
            except BaseException:
                self._lock.release()
                raise

        def setupPort(self, cflag_baud):  # noqa: N802 (SDK name)
            self._in_setup = True   # the SDK closes and reopens: the lock stays
            try:
                ok = (self._setup_socket() if is_socket(self.port_name)
                      else super().setupPort(cflag_baud))
            finally:
                self._in_setup = False
            if ok and self.read_block_s > 0:
                self.ser.timeout = self.read_block_s
            if ok:
                _exclusive(self.ser.fileno(), True)
            return ok

        def _setup_socket(self) -> bool:
            """The SDK's ``setupPort`` with :class:`~locoadapt.hardware.transport.
            SocketSerial` in place of ``serial.Serial`` (an emulated bus's socket)."""
            if self.is_open:
                self.closePort()
            self.ser = SocketSerial(self.port_name, self.baudrate, timeout=0)
            self.is_open = True
            self.ser.reset_input_buffer()
            self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
            return True

        def closePort(self):  # noqa: N802 (SDK name)
            try:
                if getattr(self, "ser", None) is not None:
                    if self.ser.is_open:
                        _exclusive(self.ser.fileno(), False)
                    super().closePort()
            finally:
                lock = getattr(self, "_lock", None)
                if lock is not None and not getattr(self, "_in_setup", False):
                    lock.release()

        def setPacketTimeout(self, packet_length):  # noqa: N802 (SDK name)
            self.packet_start_time = self.getCurrentTime()
            self.packet_timeout = (self.tx_time_per_byte * packet_length
                                   + self.latency_timer_ms * 2.0 + 2.0)

    _port_class = BusPort
    return BusPort


def _exclusive(fd: int, on: bool) -> None:
    """``TIOCEXCL`` (``TIOCNXCL``): no further open of the tty by other (unprivileged)
    programs, e.g. DYNAMIXEL Wizard, while this one holds it."""
    import fcntl
    import termios

    try:
        fcntl.ioctl(fd, termios.TIOCEXCL if on else termios.TIOCNXCL)
    except (OSError, AttributeError):
        pass


class PortLock:
    """An exclusive ``flock`` on the serial device (root ignores ``TIOCEXCL``; a lock does
    not), taken before the port is opened, plus a note of the holder (PID and command) in
    the temporary folder, so that a second program is refused with one line naming it.
    The kernel drops the lock of a dead process."""

    def __init__(self, port: str) -> None:
        import fcntl
        import os
        import tempfile

        self.port = port
        self._fd = -1
        real = os.path.realpath(port)
        self.note = Path(tempfile.gettempdir()) / (
            "locoadapt-port" + real.replace("/", "_") + ".holder")
        # a socket (an emulated bus) cannot be opened as a file: its lock is a file beside
        # the holder's note
        self._lock_file = str(self.note.with_suffix(".lock")) if is_socket(port) else None
        locked = self._lock_file or port
        flags = os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK | (os.O_CREAT if self._lock_file
                                                           else 0)
        try:
            self._fd = os.open(locked, flags, 0o600)
        except OSError as err:
            raise UserError(f"cannot open serial port {port}: {_one_line(err)}") from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(self._fd)
            self._fd = -1
            try:
                holder = self.note.read_text().strip() or "another program"
            except OSError:
                holder = "another program"
            raise UserError(f"serial port {port} is in use by {holder}: one program at a "
                            f"time drives a bus") from None
        try:
            self.note.write_text(f"process {os.getpid()} ({' '.join(sys.argv)[:200]})\n")
        except OSError:
            pass

    def fileno(self) -> int:
        """The descriptor holding the lock (-1 once released)."""
        return self._fd

    def release(self) -> None:
        import os

        if self._fd >= 0:
            for path in (self.note, self._lock_file):
                try:
                    if path is not None:
                        os.unlink(path)
                except OSError:
                    pass
            os.close(self._fd)
            self._fd = -1


def adapter_latency_timer_ms(port: str) -> float | None:
    """The USB adapter's latency timer (ms) from sysfs
    (``/sys/bus/usb-serial/devices/ttyUSB0/latency_timer``), None where the port has none
    (a pty, an adapter without the setting)."""
    import os

    name = os.path.basename(os.path.realpath(port))
    try:
        return float(Path(f"/sys/bus/usb-serial/devices/{name}/latency_timer").read_text())
    except (OSError, ValueError):
        return None


def latency_timer_fix(port: str) -> str:
    """The command that sets the adapter's latency timer to 1 ms."""
    import os

    name = os.path.basename(os.path.realpath(port))
    return f"echo 1 | sudo tee /sys/bus/usb-serial/devices/{name}/latency_timer"


def open_port(port: str, baud: int, latency_timer_ms: float = 16.0,
              read_block_s: float = 0.001):
    """An open :class:`BusPort` at ``baud``, or a UserError naming the port."""
    check_baud(baud)
    BusPort = port_class()  # noqa: N806
    handler = BusPort(port, latency_timer_ms, read_block_s)
    try:
        ok = handler.openPort() and handler.setBaudRate(baud)
    except UserError:
        raise
    except Exception as err:  # serial.SerialException, OSError, ValueError
        handler.closePort()
        raise UserError(f"cannot open serial port {port}: {_one_line(err)}") from None
    if not ok:
        handler.closePort()
        raise UserError(f"cannot open serial port {port} at {baud} baud")
    return handler


def _serial_error() -> type:
    """``serial.SerialException`` (an OSError subclass in pyserial 3) or OSError."""
    try:
        import serial

        return serial.SerialException
    except ImportError:  # pragma: no cover
        return OSError


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


@dataclass(frozen=True)
class DynamixelConfig:
    """Options of :class:`DynamixelPlant`.

    Attributes:
        port: serial port (``/dev/ttyUSB0``, or the emulator's pty).
        baud: bus baud rate (bit/s), one of the XM430's (default 1,000,000).
        control_rate_hz: the loop's rate; sets the tick budget for retries and timeouts.
        read_mode: ``"sync"`` (Sync Read, per-servo status packets with error bytes) or
            ``"fast"`` (Fast Sync Read, one status packet; needs firmware >= 45).
        max_retries: re-reads within one tick after a failed read.
        retry_budget_fraction: no retry starts after this fraction of the tick period.
        max_failed_ticks: consecutive failed ticks before the safe state ``hold``.
        torque_off_timeout_s: time in ``hold`` (counted in ticks) before torque off.
        latency_timer_ms: the USB adapter's latency figure used in the SDK's timeouts.
        read_block_s: longest single blocking read inside the SDK's receive loop.
        hardware_error_check_ticks: with ``fast`` reads, ticks between reads of Hardware
            Error Status(70) (sync reads see the alert bit in every status packet).
        limit_check_margin_rad: at connect, a joint read further than this outside its
            limits means the calibration does not match the robot.
        expected_model: Model Number(0) required (1020 = XM430-W350).
        connect_attempts: tries of every connect-time transaction (ping, read, write,
            the first feedback read) before it counts as failed; 5 survives 5 % packet
            loss (a 3e-7 chance per transaction of five losses in a row).
        connect_retry_s: ... and every connect-time transaction is tried for at least
            this long (s) before it counts as failed (after a first missing servo, the
            other pings get the attempts only).
        watchdog_s: Bus Watchdog(98) set at reset (s, 20 ms units; 0: off): a servo
            that hears nothing for that long stops (the host died, the cable fell out).
        expected_pose_rad: (18,) joint angles the robot must be in at connect (None:
            only the joint-limit check), within ``pose_tolerance_rad``.
        pose_tolerance_rad: the connect check's tolerance (0.1 rad, 5.7 degrees).
        fix: write the right values where a preflight check fails (EEPROM, torque off).
        guardian: start the guardian process (:mod:`~locoadapt.hardware.guardian`) at
            connect, before torque can go on: if this process dies without turning
            torque off (``kill -9``, a crash), the guardian turns it off on every servo.
    """

    port: str
    baud: int = 1_000_000
    control_rate_hz: float = 60.0
    read_mode: str = "sync"
    max_retries: int = 2
    retry_budget_fraction: float = 0.75
    max_failed_ticks: int = 3
    torque_off_timeout_s: float = 1.0
    latency_timer_ms: float = 16.0
    read_block_s: float = 0.001
    hardware_error_check_ticks: int = 30
    limit_check_margin_rad: float = 0.35
    expected_model: int = ct.MODEL_NUMBER_XM430_W350
    connect_attempts: int = 5
    connect_retry_s: float = 3.0
    watchdog_s: float = WATCHDOG_S
    expected_pose_rad: tuple[float, ...] | None = None
    pose_tolerance_rad: float = 0.1
    fix: bool = False
    guardian: bool = False

    def __post_init__(self) -> None:
        if self.read_mode not in ("sync", "fast"):
            raise UserError(f"read_mode: expected 'sync' or 'fast', got {self.read_mode!r}")
        if self.max_retries < 0 or self.max_failed_ticks < 1 or self.connect_attempts < 1:
            raise UserError("max_retries >= 0, max_failed_ticks >= 1, connect_attempts >= 1")
        if not self.control_rate_hz > 0 or not self.torque_off_timeout_s >= 0:
            raise UserError("control_rate_hz must be > 0 and torque_off_timeout_s >= 0")
        if not self.latency_timer_ms >= 0:
            raise UserError("latency_timer_ms must be >= 0")
        if self.watchdog_s:
            try:
                watchdog_units(self.watchdog_s)
            except ValueError as err:
                raise UserError(str(err)) from None
        if self.expected_pose_rad is not None:
            object.__setattr__(self, "expected_pose_rad",
                               tuple(float(x) for x in self.expected_pose_rad))

    @property
    def control_period_s(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def torque_off_ticks(self) -> int:
        return max(1, math.ceil(self.torque_off_timeout_s * self.control_rate_hz - 1e-9))


@dataclass
class _Reading:
    ok: bool
    current: np.ndarray | None = None  # raw units per servo (calibration order)
    velocity: np.ndarray | None = None
    position: np.ndarray | None = None
    errors: dict[int, int] | None = None  # id -> status error byte (sync mode)
    failed_id: int | None = None
    result: int = 0


class DynamixelPlant:
    """18 XM430-W350s on a Dynamixel bus as the 60 Hz loop's plant (see module docstring).

    Args:
        config: port, baud and fault-handling options.
        calibration: joint -> servo mapping (default :meth:`Calibration.default`).
        limits: joint limits (default the robot's).
        log: where the one-line messages go (default: stderr).
    """

    def __init__(self, config: DynamixelConfig, calibration: Calibration | None = None,
                 limits: JointLimits | None = None,
                 log: Callable[[str], None] | None = None) -> None:
        require_sdk()
        self.config = config
        self.calibration = calibration or Calibration.default()
        self.limiter = CommandLimiter(limits)
        self.calibration.check_limits(self.limiter.limits)
        self.ids = self.calibration.ids
        self.n_joints = len(self.ids)
        self._log = log or (lambda line: print(line, file=sys.stderr, flush=True))
        self.port = None
        self.ph = None
        self.connected = False
        self.torque_on = False
        self.messages: list[str] = []
        self.preflight: list = []
        self.close_on_interrupt = True
        self.log_faults = True
        self._quiet = False
        self._eeprom: dict[int, bytes] = {}
        self._signals_installed: dict[int, object] = {}
        self._atexit = False
        self.guardian = None
        self._reset_counters()

    # ------------------------------------------------------------------ lifecycle
    def _reset_counters(self) -> None:
        n = self.n_joints
        self.tick = 0
        self.safe_state = SAFE_OK
        self.failed_ticks = 0
        self.total_failed_ticks = 0
        self.total_retries = 0
        self.bus_overruns = 0
        self.hold_ticks = 0
        self.hardware_errors: dict[int, int] = {}
        self._message: str | None = None
        self._streak: list[_Reading] = []
        self._last_pos = np.zeros(n)
        self._last_vel = np.zeros(n)
        self._last_tau = np.zeros(n)
        self._good_targets = np.zeros(n)  # last targets sent while reads were good
        self._sent_targets = np.zeros(n)
        self._t0 = time.perf_counter()
        self.limiter.reset_counts()

    def open(self) -> DynamixelPlant:
        """Connect and check the bus (module docstring); nothing moves."""
        if self.connected:
            return self
        cfg = self.config
        self._eeprom = {}
        self.port = open_port(cfg.port, cfg.baud, cfg.latency_timer_ms, cfg.read_block_s)
        try:
            if cfg.guardian:    # starts while the checks below run
                self._start_guardian()
            self.ph = sdk.PacketHandler(PROTOCOL_VERSION)
            self._check_servos()
            self._make_groups()
            reading = self._read_feedback_retrying(cfg.connect_attempts)
            if not reading.ok:
                raise UserError(f"cannot read the servos on {cfg.port}: "
                                f"{self._failure_text(reading)}")
            self._store(reading)
            self._check_positions()
            if self.guardian is not None:
                self._wait_for_guardian()
        except BaseException:
            self._stop_guardian()      # nothing was turned on
            self._close_port()
            raise
        self.connected = True
        self._install_guards()
        return self

    def reset(self) -> PlantObservation:
        """Connect if needed, hold the present pose with torque on; tick 0."""
        self.open()
        try:
            self._reset_counters()
            reading = self._read_feedback_retrying(self.config.connect_attempts)
            if not reading.ok:
                raise UserError(f"cannot read the servos on {self.config.port}: "
                                f"{self._failure_text(reading)}")
            self._store(reading)
            targets, _ = self.limiter.clip(self._last_pos)
            self.limiter.reset_counts()
            self._send_goals(targets)
            self._good_targets = targets.copy()
            self._set_watchdog()
            self._torque(True)
        except BaseException:
            self.close()
            raise
        self._t0 = time.perf_counter()
        return self._observation(np.zeros(self.n_joints, dtype=bool), stale=False,
                                 retries=0, failed_ids=(), timing=TickTiming())

    def _set_watchdog(self) -> None:
        """Bus Watchdog(98): cleared (0, which also clears a watchdog error a killed run
        left), then ``watchdog_s`` in 20 ms units on every servo."""
        units = watchdog_units(self.config.watchdog_s) if self.config.watchdog_s else 0
        for dxl_id in self.ids:
            self._write_value(dxl_id, ct.BUS_WATCHDOG, 0)
            if units:
                self._write_value(dxl_id, ct.BUS_WATCHDOG, units)

    def close(self) -> None:
        """Torque off on every servo, close the port (idempotent)."""
        try:
            if self.port is not None and self.connected:
                self._torque_off_all()
        finally:
            # this process tried itself (and says what did not confirm): the guardian
            # exits without writing
            self._stop_guardian()
            self._close_port()
            self.connected = False
            self._remove_guards()

    def __enter__(self) -> DynamixelPlant:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:  # last resort; close() is the normal path
        try:
            if getattr(self, "connected", False):
                self.close()
        except Exception:
            pass

    # ------------------------------------------------------------------ stepping
    def step(self, commands: np.ndarray) -> PlantObservation:
        """Send (1, 18) joint targets (rad), read the servos; one control tick."""
        if not self.connected or not self.torque_on:
            raise UserError("DynamixelPlant.step before reset()")
        t_start = time.perf_counter()
        cfg = self.config
        try:
            cmd = as_command_row(commands, self.n_joints)
            clipped, mask = self.limiter.clip(cmd)
            targets = clipped if self.safe_state == SAFE_OK else self._good_targets
            self._send_goals(targets)
            t_written = time.perf_counter()
            reading, retries = self._read_with_retries(t_start)
            t_read = time.perf_counter()
            self.tick += 1
            self.total_retries += retries
            failed_ids: tuple[int, ...] = ()
            if reading.ok:
                self._store(reading)
                self.failed_ticks = 0
                self._streak = []
                if self.safe_state == SAFE_OK:
                    self._good_targets = targets.copy()
                self._check_hardware_errors(reading)
                if (cfg.watchdog_s and self.safe_state == SAFE_OK
                        and self.tick % cfg.hardware_error_check_ticks == 0):
                    self._check_watchdog()
            else:
                self.failed_ticks += 1
                self.total_failed_ticks += 1
                if reading.failed_id is not None:
                    failed_ids = (reading.failed_id,)
                self._streak.append(reading)
                if self.failed_ticks >= cfg.max_failed_ticks and self.safe_state == SAFE_OK:
                    self._enter_hold(self._streak_text())
            if self.safe_state == SAFE_HOLD:
                self.hold_ticks += 1
                if self.hold_ticks >= cfg.torque_off_ticks:
                    self.close()  # torque off on every servo
                    self.safe_state = SAFE_TORQUE_OFF
                    line = (f"locoadapt: {self._message_reason()}; still in the safe state "
                            f"{cfg.torque_off_timeout_s:g} s later: torque turned off")
                    self._say_fault(line)
                    raise BusFault(line.removeprefix("locoadapt: "))
            cycle = time.perf_counter() - t_start
            if cycle > cfg.control_period_s:
                self.bus_overruns += 1
            timing = TickTiming(write_s=t_written - t_start, read_s=t_read - t_written,
                                cycle_s=cycle, wall_time_s=t_start - self._t0)
            return self._observation(mask, stale=not reading.ok, retries=retries,
                                     failed_ids=failed_ids, timing=timing)
        except KeyboardInterrupt:
            # Ctrl-C: torque off now, unless the caller sits the robot down first
            # (HardwarePlant sets close_on_interrupt = False and closes after the sit)
            if self.close_on_interrupt:
                self.close()
            raise
        except (OSError, _serial_error()) as err:  # the adapter is gone (unplugged, ...)
            self._quiet = True      # the fault's line says it all
            try:
                self.close()
            finally:
                self._quiet = False
            self.safe_state = SAFE_TORQUE_OFF
            line = (f"lost the bus on {cfg.port} ({_one_line(err)}); torque off could not "
                    f"be confirmed: switch the servo power off")
            self.messages.append(f"locoadapt: {line}")
            raise BusFault(line) from None
        except BaseException:  # a bus fault, a bug: torque off, then re-raise
            self.close()
            raise

    def leave_hold(self) -> bool:
        """Back to normal operation after a ``hold`` that lost replies only (no hardware
        error), e.g. to sit the robot down; returns whether it did. If the bus fails
        again, the plant holds again and the timeout turns torque off."""
        if self.safe_state != SAFE_HOLD or self.hardware_errors or not self.torque_on:
            return False
        self.safe_state = SAFE_OK
        self.hold_ticks = self.failed_ticks = 0
        self._streak = []
        return True

    def move_to(self, target_rad: np.ndarray, duration_s: float, pacer=None):
        """Ramp the targets from the present position to ``target_rad`` over
        ``duration_s`` (paced by ``pacer``, default a real-time pacer at the loop rate)."""
        from locoadapt.hardware.pacing import Pacer

        pacer = pacer or Pacer(self.config.control_rate_hz)
        start = self._last_pos.copy()
        target = as_command_row(target_rad, self.n_joints)
        n = max(1, round(duration_s * self.config.control_rate_hz))
        obs = None
        pacer.start()
        for k in range(1, n + 1):
            pacer.wait()
            obs = self.step(start + (target - start) * (k / n))
            if obs.status.safe_state != SAFE_OK:
                break
        return obs

    # ------------------------------------------------------------------ internals
    def _say(self, line: str) -> None:
        self.messages.append(line)
        self._log(line)

    def _say_fault(self, line: str) -> None:
        """A fault's line: kept in ``messages``, logged unless ``log_faults`` is False
        (a caller that reports the fault as its own one line, e.g. ``locoadapt run``)."""
        self.messages.append(line)
        if self.log_faults:
            self._log(line)

    def _who(self, reading: _Reading) -> str:
        if reading.failed_id is not None:
            return self.calibration.label(reading.failed_id)
        return f"fast sync read of {len(self.ids)} servos"

    def _streak_text(self) -> str:
        """'servo 4 (lm_tc): no status packet (timeout) for 3 consecutive ticks', naming
        the servo that failed first in the streak (later failures of other servos are
        usually late replies of the first one confusing the reads) and the others."""
        first = self._streak[0]
        text = (f"{self._who(first)}: {describe_result(first.result)} for "
                f"{self.failed_ticks} consecutive ticks")
        others = []
        for r in self._streak[1:]:
            if r.failed_id not in (None, first.failed_id) and r.failed_id not in others:
                others.append(r.failed_id)
        if others:
            text += " (then also " + ", ".join(self.calibration.label(i) for i in others) + ")"
        return text

    def _message_reason(self) -> str:
        return (self._message or "safe state").removeprefix("locoadapt: ").split(
            ": holding")[0]

    def _enter_hold(self, reason: str) -> None:
        self.safe_state = SAFE_HOLD
        self.hold_ticks = 0
        line = f"locoadapt: {reason}: holding the last good targets"
        self._message = line
        self._say_fault(line)

    def _observation(self, clipped, stale, retries, failed_ids, timing) -> PlantObservation:
        status = PlantStatus(
            safe_state=self.safe_state, stale=stale, failed_ticks=self.failed_ticks,
            total_failed_ticks=self.total_failed_ticks, retries=retries,
            total_retries=self.total_retries, clipped=clipped,
            total_clipped=self.limiter.total_clipped,
            hardware_errors=dict(self.hardware_errors), failed_ids=failed_ids,
            message=self._message, overruns=self.bus_overruns)
        return PlantObservation(
            time_s=np.array([self.tick * self.config.control_period_s]),
            joint_pos=self._last_pos.copy()[None],
            joint_vel=self._last_vel.copy()[None],
            joint_torque=self._last_tau.copy()[None],
            status=status, timing=timing)

    def _check_servos(self) -> None:
        cfg, ph, port = self.config, self.ph, self.port
        missing, wrong = [], []
        for dxl_id in self.ids:
            # once one servo is missing, the others get the attempts without the time
            # floor (a bus without power would otherwise take 18 x connect_retry_s)
            for _ in self._tries(floor=not missing):
                model, result, _ = ph.ping(port, dxl_id)
                if result == sdk.COMM_SUCCESS:
                    break
            if result != sdk.COMM_SUCCESS:
                missing.append(dxl_id)
            elif model != cfg.expected_model:
                wrong.append((dxl_id, model))
        if missing:
            names = ", ".join(self.calibration.label(i).removeprefix("servo ")
                              for i in missing[:6])
            more = f" and {len(missing) - 6} more" if len(missing) > 6 else ""
            raise UserError(
                f"{len(missing)} of {len(self.ids)} servos do not answer on {cfg.port} at "
                f"{cfg.baud:,} baud: {names}{more} (check power, wiring, IDs, --baud and "
                f"the calibration file)")
        if wrong:
            dxl_id, model = wrong[0]
            raise UserError(
                f"{self.calibration.label(dxl_id)} is model {model} "
                f"({ct.MODEL_NAMES.get(model, 'unknown')}), expected {cfg.expected_model} "
                f"({ct.MODEL_NAMES.get(cfg.expected_model, '?')})")
        for dxl_id in self.ids:
            bits = self._read_byte(dxl_id, ct.HARDWARE_ERROR_STATUS)
            if bits:
                raise BusFault(
                    f"{self.calibration.label(dxl_id)} reports hardware error 0x{bits:02X} "
                    f"({ct.describe_hardware_error(bits)}); torque stays off: fix the cause, "
                    f"then `locoadapt servo reboot --port {cfg.port} --ids {dxl_id}`")
        self.preflight = run_preflight(self._read_value, self._write_value, self.calibration,
                                       self.limiter.limits, cfg.baud, fix=cfg.fix)
        failed = [f for f in self.preflight if not f.fixed]
        for f in self.preflight:
            if f.fixed:
                self._say(f"locoadapt: preflight: {self.calibration.label(f.dxl_id)}: "
                          f"{f.check}: {f.text}: fixed")
        if failed:
            f = failed[0]
            more = f" (and {len(failed) - 1} more)" if len(failed) > 1 else ""
            fix = ("`--fix` writes the right values" if f.writes else
                   "no write fixes it: check the servo with DYNAMIXEL Wizard")
            raise UserError(f"preflight check {f.check} failed: "
                            f"{self.calibration.label(f.dxl_id)}: {f.text}{more}; {fix} "
                            f"(`locoadapt servo check --port {cfg.port} --fix`)")

    def _read_value(self, dxl_id: int, entry: ct.Entry) -> int:
        """One control-table value, tried as :meth:`_tries` says (UserError). A reply of
        the wrong length (a late reply of an earlier read) counts as a failure, and the
        input is flushed before each retry. EEPROM values come from one read of the
        servo's EEPROM block (cached until a write): a late reply of a retried read then
        carries the same bytes, where separate reads of same-sized entries could swap."""
        if entry.eeprom:
            block = self._eeprom.get(dxl_id)
            if block is None:
                block = self._eeprom[dxl_id] = self._read_block(dxl_id, 0, _EEPROM_LENGTH)
            return ct.decode_value(entry, block, entry.address)
        return ct.decode_value(entry, self._read_block(dxl_id, entry.address, entry.size), 0)

    def _read_block(self, dxl_id: int, address: int, length: int) -> bytes:
        result = 0
        for k in self._tries():
            self._free_port()
            if k:
                self.port.clearPort()
            data, result, _ = self.ph.readTxRx(self.port, dxl_id, address, length)
            if result == sdk.COMM_SUCCESS and len(data) == length:
                return bytes(data)
            result = result if result != sdk.COMM_SUCCESS else -3002
        name = ct.entry_at(address).name if length < _EEPROM_LENGTH else "its EEPROM area"
        raise UserError(f"{self.calibration.label(dxl_id)}: cannot read {name} "
                        f"({describe_result(result)})")

    def _write_value(self, dxl_id: int, entry: ct.Entry, value: int) -> None:
        """One confirmed write (UserError naming the servo if it is refused)."""
        write = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx,
                 4: self.ph.write4ByteTxRx}[entry.size]
        raw = int(value) & ((1 << (8 * entry.size)) - 1)
        self._eeprom.pop(dxl_id, None)
        for _ in self._tries():
            self._free_port()
            result, error = write(self.port, dxl_id, entry.address, raw)
            if result == sdk.COMM_SUCCESS and not (error & 0x7F):
                return
        raise UserError(f"{self.calibration.label(dxl_id)}: cannot write {entry.name} = "
                        f"{value} ({describe_result(result)}, error 0x{error:02X})")

    def _read_byte(self, dxl_id: int, entry: ct.Entry) -> int:
        return self._read_value(dxl_id, entry)

    def _check_positions(self) -> None:
        expected = self.config.expected_pose_rad
        if expected is not None:
            tol = self.config.pose_tolerance_rad
            off = self._last_pos - np.asarray(expected, dtype=float)
            bad = np.flatnonzero(np.abs(off) > tol)
            if len(bad):
                j = int(bad[np.argmax(np.abs(off[bad]))])
                jc = self.calibration.joints[j]
                raise UserError(
                    f"{self.calibration.label(jc.id)} reads {self._last_pos[j]:+.3f} rad, "
                    f"{off[j]:+.3f} rad from the expected start pose ({expected[j]:+.3f}; "
                    f"tolerance {tol:g} rad){_more(len(bad))}: the calibration does not "
                    f"match the robot, or the robot is not in the start pose (check id, "
                    f"direction and offset_rad with `locoadapt servo read`)")
        lim = self.limiter.limits
        margin = self.config.limit_check_margin_rad
        below = self._last_pos < lim.lower_rad - margin
        above = self._last_pos > lim.upper_rad + margin
        bad = np.flatnonzero(below | above)
        if len(bad):
            j = int(bad[0])
            jc = self.calibration.joints[j]
            raise UserError(
                f"{self.calibration.label(jc.id)} reads {self._last_pos[j]:+.2f} rad, outside "
                f"the joint limits [{lim.lower_rad[j]:+.2f}, {lim.upper_rad[j]:+.2f}] by more "
                f"than {margin:g} rad: the calibration does not match the robot (check its "
                f"id, direction and offset_rad)")

    def _make_groups(self) -> None:
        port, ph = self.port, self.ph
        self._gsw = sdk.GroupSyncWrite(port, ph, ct.GOAL_POSITION.address,
                                       ct.GOAL_POSITION.size)
        for dxl_id in self.ids:
            self._gsw.addParam(dxl_id, [0, 0, 0, 0])
        self._gsr = sdk.GroupSyncRead(port, ph, ct.FEEDBACK_ADDRESS, ct.FEEDBACK_LENGTH)
        for dxl_id in self.ids:
            self._gsr.addParam(dxl_id)
        self._gsr_hw = sdk.GroupSyncRead(port, ph, ct.HARDWARE_ERROR_STATUS.address, 1)
        for dxl_id in self.ids:
            self._gsr_hw.addParam(dxl_id)
        self._gsr_bw = sdk.GroupSyncRead(port, ph, ct.BUS_WATCHDOG.address, 1)
        for dxl_id in self.ids:
            self._gsr_bw.addParam(dxl_id)

    def _send_goals(self, targets_rad: np.ndarray) -> None:
        counts = self.calibration.joint_to_counts(targets_rad)
        for dxl_id, c in zip(self.ids, counts, strict=True):
            self._gsw.changeParam(dxl_id, list(int(c).to_bytes(4, "little", signed=True)))
        self._free_port()
        result = self._gsw.txPacket()
        if result != sdk.COMM_SUCCESS:
            raise BusFault(f"cannot send goal positions on {self.config.port}: "
                           f"{describe_result(result)}")
        self._sent_targets = np.asarray(targets_rad, dtype=float).copy()

    def _free_port(self) -> None:
        # an interrupted SDK call can leave the port flagged busy
        if self.port is not None:
            self.port.is_using = False

    def _read_feedback(self) -> _Reading:
        if self.config.read_mode == "fast":
            return self._read_fast()
        ph, port, n = self.ph, self.port, ct.FEEDBACK_LENGTH
        self._free_port()
        result = self._gsr.txPacket()
        if result != sdk.COMM_SUCCESS:
            return _Reading(False, result=result)
        k = len(self.ids)
        cur, vel, pos = np.empty(k), np.empty(k), np.empty(k)
        errors = {}
        for i, dxl_id in enumerate(self.ids):
            data, result, error = ph.readRx(port, dxl_id, n)
            if result != sdk.COMM_SUCCESS or len(data) != n:
                return _Reading(False, failed_id=dxl_id, result=result or -3002)
            cur[i], vel[i], pos[i] = ct.decode_feedback(bytes(data))
            if error:
                errors[dxl_id] = error
        return _Reading(True, cur, vel, pos, errors)

    def _read_fast(self) -> _Reading:
        self._free_port()
        result = self._gsr.fastSyncRead()
        if result != sdk.COMM_SUCCESS:
            return _Reading(False, result=result)
        k = len(self.ids)
        cur, vel, pos = np.empty(k), np.empty(k), np.empty(k)
        g = self._gsr
        for i, dxl_id in enumerate(self.ids):
            cur[i] = ct.to_signed(g.getData(dxl_id, ct.PRESENT_CURRENT.address, 2), 2)
            vel[i] = ct.to_signed(g.getData(dxl_id, ct.PRESENT_VELOCITY.address, 4), 4)
            pos[i] = ct.to_signed(g.getData(dxl_id, ct.PRESENT_POSITION.address, 4), 4)
        errors = {}
        if self.tick % self.config.hardware_error_check_ticks == 0:
            self._free_port()
            if self._gsr_hw.txRxPacket() == sdk.COMM_SUCCESS:
                for dxl_id in self.ids:
                    bits = self._gsr_hw.getData(dxl_id, ct.HARDWARE_ERROR_STATUS.address, 1)
                    if bits:
                        errors[dxl_id] = 0x80
        return _Reading(True, cur, vel, pos, errors)

    def _read_with_retries(self, t_start: float) -> tuple[_Reading, int]:
        cfg = self.config
        budget = cfg.retry_budget_fraction * cfg.control_period_s
        reading = self._read_feedback()
        first = reading
        retries = 0
        while (not reading.ok and retries < cfg.max_retries
               and time.perf_counter() - t_start < budget):
            retries += 1
            reading = self._read_feedback()
        if not reading.ok:
            # the first failure names the culprit: a retry often fails on a late reply
            # of the servo that failed first
            reading = first
        return reading, retries

    def _read_feedback_retrying(self, attempts: int) -> _Reading:
        """The connect-time feedback read, tried as :meth:`_tries` says."""
        reading = _Reading(False)
        for _ in self._tries():
            reading = self._read_feedback()
            if reading.ok:
                break
        return reading

    def _tries(self, floor: bool = True):
        """Tries of one connect-time transaction: at least ``connect_attempts``, and until
        ``connect_retry_s`` has passed (a loaded computer, a noisy bus)."""
        t0, k = time.monotonic(), 0
        floor_s = self.config.connect_retry_s if floor else 0.0
        while (k < self.config.connect_attempts or time.monotonic() - t0 < floor_s):
            yield k
            k += 1

    def _failure_text(self, reading: _Reading) -> str:
        return f"{self._who(reading)}: {describe_result(reading.result)}"

    def _store(self, r: _Reading) -> None:
        cal = self.calibration
        self._last_pos = cal.counts_to_joint(r.position)
        self._last_vel = cal.servo_to_joint_rate(ct.velocity_to_radps(r.velocity))
        self._last_tau = cal.servo_to_joint_rate(ct.current_to_torque_nm(r.current))

    def _check_hardware_errors(self, reading: _Reading) -> None:
        if not reading.errors:
            return
        for dxl_id, err in reading.errors.items():
            if not err & 0x80 or dxl_id in self.hardware_errors:
                continue
            bits = 0
            self._free_port()
            value, result, _ = self.ph.read1ByteTxRx(self.port, dxl_id,
                                                     ct.HARDWARE_ERROR_STATUS.address)
            if result == sdk.COMM_SUCCESS:
                bits = value
            self.hardware_errors[dxl_id] = bits
            what = (f"hardware error 0x{bits:02X} ({ct.describe_hardware_error(bits)})"
                    if bits else "a hardware error (alert bit)")
            shut = " and has shut down (torque off)" if bits & 0x34 else ""
            if self.safe_state == SAFE_OK:
                self._enter_hold(f"{self.calibration.label(dxl_id)} reports {what}{shut}")

    def _check_watchdog(self) -> None:
        """A servo whose bus watchdog tripped (the loop went silent for longer than
        ``watchdog_s``) has stopped and refuses goals: a fault (``hold``, then torque
        off). Read every ``hardware_error_check_ticks`` ticks; a failed read is ignored."""
        self._free_port()
        if self._gsr_bw.txRxPacket() != sdk.COMM_SUCCESS:
            return
        for dxl_id in self.ids:
            if self._gsr_bw.getData(dxl_id, ct.BUS_WATCHDOG.address, 1) == 0xFF:
                self.hardware_errors[dxl_id] = 0
                self._enter_hold(
                    f"{self.calibration.label(dxl_id)}: bus watchdog tripped (no packet for "
                    f"more than {self.config.watchdog_s:g} s: the loop stalled); the servo "
                    f"stopped and refuses goals")
                return

    def _torque(self, on: bool) -> list[int]:
        """Torque Enable on every servo, each confirmed by its status packet; returns the
        IDs that failed (raises a UserError when turning on fails)."""
        failed = []
        for dxl_id in self.ids:
            for _ in self._tries():
                self._free_port()
                result, error = self.ph.write1ByteTxRx(self.port, dxl_id,
                                                       ct.TORQUE_ENABLE.address, int(on))
                if result == sdk.COMM_SUCCESS and not (error & 0x7F):
                    break
            else:
                failed.append(dxl_id)
                if on:
                    raise BusFault(f"{self.calibration.label(dxl_id)}: cannot enable torque "
                                   f"({describe_result(result)}, error 0x{error:02X})")
        self.torque_on = on and not failed
        return failed

    def _torque_off_all(self) -> None:
        """Best effort: one broadcast sync write of Torque Enable = 0, then a confirmed
        write per servo. Never raises for a bus problem; says which servos did not
        confirm."""
        if self.port is None:
            return
        try:
            self._free_port()
            self.port.clearPort()
            g = sdk.GroupSyncWrite(self.port, self.ph, ct.TORQUE_ENABLE.address, 1)
            for dxl_id in self.ids:
                g.addParam(dxl_id, [0])
            g.txPacket()
            failed = self._torque(False)
        except Exception as err:  # the port itself is gone
            if not self._quiet:
                self._say(f"locoadapt: torque off failed on {self.config.port}: "
                          f"{_one_line(err)}")
            self.torque_on = False
            return
        if failed:
            names = ", ".join(self.calibration.label(i) for i in failed)
            self._say(f"locoadapt: torque off not confirmed by {names} (broadcast sent)")
        self.torque_on = False

    def _start_guardian(self) -> None:
        from locoadapt.hardware.guardian import Guardian, GuardianError

        lock = getattr(self.port, "_lock", None)
        cfg = self.config
        try:
            self.guardian = Guardian.start(
                self.port.ser.fileno(), -1 if lock is None else lock.fileno(), cfg.port,
                cfg.baud, cfg.latency_timer_ms, self.ids, ct.TORQUE_ENABLE.address)
        except GuardianError as err:
            raise BusFault(f"{err}; torque stays off") from None

    def _wait_for_guardian(self) -> None:
        from locoadapt.hardware.guardian import GuardianError

        try:
            self.guardian.wait_ready()
        except GuardianError as err:
            raise BusFault(f"{err}; torque stays off") from None

    def _stop_guardian(self) -> None:
        """The guardian exits without writing (waited for)."""
        guardian, self.guardian = self.guardian, None
        if guardian is not None:
            guardian.stop(done=True)

    def _close_port(self) -> None:
        if self.port is not None:
            try:
                self.port.closePort()
            except Exception:
                pass
        self.port = None

    # ------------------------------------------------------------------ guards
    def _install_guards(self) -> None:
        if not self._atexit:
            atexit.register(self.close)
            self._atexit = True
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
            if sig is None:
                continue
            try:
                self._signals_installed[sig] = signal.signal(sig, _raise_keyboard_interrupt)
            except (ValueError, OSError):
                pass

    def _remove_guards(self) -> None:
        if self._atexit:
            atexit.unregister(self.close)
            self._atexit = False
        for sig, old in list(self._signals_installed.items()):
            try:
                signal.signal(sig, old)
            except (ValueError, OSError, TypeError):
                pass
        self._signals_installed.clear()


def _more(n: int) -> str:
    return f" ({n - 1} more joint{'s' if n > 2 else ''} off too)" if n > 1 else ""


def _raise_keyboard_interrupt(signum, frame):
    """SIGTERM / SIGHUP behave like Ctrl-C: unwind, and the plant's cleanup turns torque
    off; the signal is noted so that the command exits with 128 + its number."""
    from locoadapt import signals

    signals.note(signum)
    raise KeyboardInterrupt(f"signal {signum}")
