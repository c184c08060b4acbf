"""A Dynamixel Protocol 2.0 bus of XM430-W350 servos, emulated on a pseudo-terminal.

The emulator opens a pty (``os.openpty``, raw mode; or a Unix socket with
``transport="socket"``, :mod:`locoadapt.hardware.transport`) and answers Protocol 2.0
instruction packets arriving on it for ``n`` XM430-W350s (IDs 1..18 by default), each with its own
control table (:mod:`locoadapt.hardware.control_table`). Any program that opens the pty's
slave path as a serial port, in particular the *unmodified* ``dynamixel_sdk``
``PortHandler``, sees a bus of servos: ping (unicast and broadcast), read and write of any
address range, sync read, fast sync read, sync write, reboot; torque enable, goal position,
present current / velocity / position, hardware error status, model number (1020) and
firmware version.

Physics, behind one small interface (:class:`Physics`):

- ``servo`` mode (:class:`ServoPhysics`): every servo is the project's servo model
  (:class:`~locoadapt.hardware.servo_model.ServoModel`: torque-speed line, saturating P
  controller, armature + link inertia, no gravity) integrated at 1.2 kHz, advanced lazily
  to the present each time a packet arrives (and every 50 ms while the bus is idle, so
  that no reply waits for a long integration); no thread of its own, no busy-waiting.
- ``mujoco`` mode (:class:`MujocoPhysics`): the MORF MuJoCo model stepped in real time at
  240 Hz by a background thread (hardware-in-the-loop): goal positions become the
  simulated servos' targets, present position / velocity / current come from the
  simulation, and the body position is logged (:meth:`BusEmulator.body_log`) so that a
  test can measure walking speed; with ``pose_file`` it also publishes the body's pose
  (position and roll, pitch, yaw) at every step to a :mod:`~locoadapt.hardware.pose_file`,
  which ``locoadapt run --body-pose-file`` logs. The simulation starts when torque is first enabled
  (until then the robot hangs in the scene's hold weld, which the simulation releases
  1 s later). A servo with torque off is limp: its simulated target follows the joint,
  so it gives no holding torque and the body falls (the model's back-EMF damping stays,
  so it sinks a little slower than a coasting motor would). Torque switches are logged
  with the body height (:meth:`BusEmulator.torque_log`).

Servo angles map to joint angles through a :class:`~locoadapt.hardware.calibration.
Calibration` (the default: IDs 1..18 in joint order, direction +1, offset 0).

Time: the emulated clock is ``time_scale`` x wall time (default 1: real time); a test can
run 10 s of robot time in 2.5 s with ``time_scale=4`` and a 240 Hz pacer.

Fault injection (:class:`FaultConfig` at start, or the ``drop_next`` / ``corrupt_next`` /
``set_delay`` / ``set_silent`` / ``inject_hardware_error`` methods at run time):

- dropped status packets (a probability, or the next ``n``): the servo executes the
  instruction but its reply never arrives;
- corrupted status packets: the reply's CRC is wrong;
- slow replies: a servo's reply comes ``delay_ms`` late (the servos after it in a sync read
  wait for it, as on a real half-duplex bus); replies still due when the master sends its
  next instruction (it timed out) are dropped, as the bus is then taken;
- a servo that stops answering (from the start or after some seconds): it still hears and
  executes instructions (as with a broken reply line) but never sends a status packet;
- a hardware error bit on an ID (overload, overheating, input voltage, ...): Hardware
  Error Status(70) gets the bit, every status packet of that servo carries the alert bit
  (0x80), and if the bit is in Shutdown(63) (default: overload, electrical shock,
  overheating) the servo turns its torque off and refuses to turn it on until rebooted.

Optional ``wire_timing`` delays each reply by the bytes' transmission time at the baud rate
(10 bits per byte), as a real bus would; by default the pty answers as fast as it can.

The servos start configured as docs/real_robot.md requires (Return Delay Time(9) 0, Baud
Rate(8) at ``baud``; ``return_delay_time=250`` gives the factory value). Return Delay Time
delays each reply by 2 us per unit, as the firmware does.

Bus Watchdog(98), as the e-manual describes it: with a value of 1..127 (20 ms units) and
torque on, a servo that receives no instruction packet for that long stops (its goal
becomes its present position), Bus Watchdog reads -1 (255) and the goal values turn
read-only (a write is answered with a Data Range error) until Bus Watchdog is written 0.
The firmware keeps torque on (the servo holds where it stopped); the serving thread
wakes for the watchdog's deadline, so it trips within a few ms of it.

A master whose port is set to another XM430 baud rate than the bus's is not heard (its
bytes are noise to the servos), so ``servo scan --all-bauds`` finds the bus's rate.

Not modelled: profiles, the indirect address area, bulk read/write.

:class:`BusEmulator` serves from a background thread of the calling process (run-time fault
injection available); :class:`EmulatorProcess` runs it in its own process (no shared
interpreter lock). ``locoadapt emulate --mode servo|mujoco`` prints the
pty path and serves until Ctrl-C.
"""

from __future__ import annotations

import collections
import math
import os
import random
import select
import struct
import sys
import termios
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from locoadapt.hardware import _robot
from locoadapt.hardware import control_table as ct
from locoadapt.hardware import protocol as pr
from locoadapt.hardware.calibration import Calibration
from locoadapt.hardware.servo_model import ServoModel, ServoModelConfig, default_inertia_kgm2
from locoadapt.hardware.transport import TRANSPORTS

DEFAULT_IDS: tuple[int, ...] = tuple(range(1, _robot.N_JOINTS + 1))
DEFAULT_FIRMWARE_VERSION = 46
"""Firmware version the emulated servos report (X430: fast sync read from v45)."""
BITS_PER_BYTE = 10
"""UART framing: start bit + 8 data bits + stop bit."""
PRESENT_VOLTAGE_UNITS = 120
"""Present Input Voltage(144) of a healthy servo: 12.0 V."""
LOW_VOLTAGE_UNITS = 90
"""Present Input Voltage with an input voltage error: 9.0 V (below the 9.5 V limit)."""
PRESENT_TEMPERATURE_C = 35
OVERHEATED_TEMPERATURE_C = 81
PWM_LIMIT_UNITS = 885
"""Present PWM(124) at full PWM (the PWM Limit default, 0.113 % per unit)."""
MODES = ("servo", "mujoco")
INSTRUCTION_LOG_LENGTH = 20_000
"""Instruction packets kept in :attr:`BusEmulator.instruction_log` (about 2.5 min of a
60 Hz loop)."""
IDLE_SYNC_S = 0.05
"""When no packet arrives for this long (wall s), the serving thread advances the servo
model anyway (about 1 % of a core), so a reply never waits for a long integration."""


# --- configuration -----------------------------------------------------------------------
@dataclass(frozen=True)
class FaultConfig:
    """Faults injected from the start.

    Attributes:
        drop_probability: chance that a status packet is dropped (0..1).
        corrupt_probability: chance that a status packet's CRC is corrupted (0..1).
        delay_ms: extra delay of every status packet (ms).
        fault_ids: IDs the three faults above apply to (None: all).
        silent: (id, after_s) pairs: the servo stops answering ``after_s`` seconds of
            emulated time after start (0: never answers).
        hardware_errors: (id, bits, after_s): Hardware Error Status bits set on ``id``
            after ``after_s`` seconds.
        seed: random seed of the probabilistic faults.
    """

    drop_probability: float = 0.0
    corrupt_probability: float = 0.0
    delay_ms: float = 0.0
    fault_ids: tuple[int, ...] | None = None
    silent: tuple[tuple[int, float], ...] = ()
    hardware_errors: tuple[tuple[int, int, float], ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("drop_probability", "corrupt_probability"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {v}")
        if self.delay_ms < 0 or not math.isfinite(self.delay_ms):
            raise ValueError(f"delay_ms must be >= 0, got {self.delay_ms}")


@dataclass(frozen=True)
class EmulatorConfig:
    """The emulated bus.

    Attributes:
        mode: ``"servo"`` or ``"mujoco"`` physics.
        ids: servo IDs on the bus.
        baud: the bus baud rate (bit/s); only used by ``wire_timing`` and Baud Rate(8).
        model_number: Model Number(0) the servos report (1020 = XM430-W350).
        firmware_version: Firmware Version(6).
        time_scale: emulated seconds per wall-clock second.
        wire_timing: delay replies by their transmission time at ``baud``.
        calibration: servo <-> joint mapping (default :meth:`Calibration.default`).
        initial_joint_pos: (18,) initial joint angles (rad); default the standing pose
            (``mujoco`` mode always starts at the simulation's standing pose).
        servo_model: servo model options (``servo`` mode).
        mujoco_rate_hz: simulation stepping rate (``mujoco`` mode).
        return_delay_time: Return Delay Time(9) of every servo at start (2 us units; the
            factory value is 250).
        body_log_length: body positions kept (``mujoco`` mode).
        pose_file: publish the simulated body pose to this pose file
            (:mod:`~locoadapt.hardware.pose_file`; ``mujoco`` mode only).
        faults: faults injected from the start.
        transport: how programs reach the bus, a name in
            :data:`~locoadapt.hardware.transport.TRANSPORTS`: ``"pty"`` (a serial port
            for any program) or ``"socket"`` (no kernel worker thread between the bytes
            and their reader; opened through ``BusPort``).
    """

    mode: str = "servo"
    ids: tuple[int, ...] = DEFAULT_IDS
    baud: int = 1_000_000
    model_number: int = ct.MODEL_NUMBER_XM430_W350
    firmware_version: int = DEFAULT_FIRMWARE_VERSION
    time_scale: float = 1.0
    wire_timing: bool = False
    calibration: Calibration | None = None
    initial_joint_pos: tuple[float, ...] | None = None
    servo_model: ServoModelConfig = field(default_factory=ServoModelConfig)
    mujoco_rate_hz: float = 240.0
    body_log_length: int = 200_000
    pose_file: str | None = None
    faults: FaultConfig = field(default_factory=FaultConfig)
    return_delay_time: int = 0
    transport: str = "pty"

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.transport not in TRANSPORTS:
            raise ValueError(f"transport must be one of {tuple(TRANSPORTS)}, got "
                             f"{self.transport!r}")
        ids = tuple(int(i) for i in self.ids)
        if not ids or len(set(ids)) != len(ids) or not all(0 <= i <= pr.MAX_ID for i in ids):
            raise ValueError(f"ids must be distinct integers 0..252, got {self.ids}")
        object.__setattr__(self, "ids", ids)
        if not self.time_scale > 0:
            raise ValueError("time_scale must be > 0")
        if self.baud not in ct.BAUD_TO_VALUE:
            raise ValueError(f"baud {self.baud} is not an XM430 rate {sorted(ct.BAUD_TO_VALUE)}")
        if not 0 <= self.return_delay_time <= 254:
            raise ValueError("return_delay_time must be 0..254")
        if self.mode == "mujoco" and len(ids) != _robot.N_JOINTS and self.calibration is None:
            raise ValueError(f"mujoco mode drives the {_robot.N_JOINTS} joints of MORF: "
                             f"needs {_robot.N_JOINTS} IDs, got {len(ids)}")
        if self.pose_file is not None and self.mode != "mujoco":
            raise ValueError("a pose file needs mujoco mode (servo mode simulates no body)")
        f = self.faults
        named = ([("fault_ids", i) for i in (f.fault_ids or ())]
                 + [("silent", i) for i, _ in f.silent]
                 + [("hardware_errors", i) for i, _, _ in f.hardware_errors])
        for what, i in named:
            if i not in ids:
                raise ValueError(f"{what}: servo {i} is not on the emulated bus (IDs "
                                 f"{_id_text(ids)})")


_TERMIOS_RATES = {getattr(termios, f"B{b}"): b for b in ct.BAUD_TO_VALUE
                  if hasattr(termios, f"B{b}")}
"""termios speed constant -> bit/s, for the XM430 rates termios names."""


def _id_text(ids: Sequence[int]) -> str:
    s = sorted(ids)
    return f"{s[0]}..{s[-1]}" if s == list(range(s[0], s[-1] + 1)) else ",".join(map(str, s))


# --- physics -----------------------------------------------------------------------------
class Physics:
    """What moves the emulated servos. Arrays are per servo, in servo angles (rad, 0 at
    2048 counts), rad/s and N m."""

    n: int

    def start(self, clock) -> None:
        """Start; ``clock()`` returns the emulated time (s)."""

    def stop(self) -> None:
        """Stop (join any thread)."""

    def sync(self, now_s: float) -> None:
        """Bring the state up to the emulated time ``now_s``."""

    def set_goal(self, index: int, servo_rad: float) -> None:
        raise NotImplementedError

    def set_torque(self, index: int, on: bool) -> None:
        raise NotImplementedError

    def present(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, torque, pwm fraction in [-1, 1])."""
        raise NotImplementedError

    def body_log(self) -> np.ndarray:
        """(n, 4) rows of (time, x, y, z) of the robot's body; empty without a body."""
        return np.zeros((0, 4))


class ServoPhysics(Physics):
    """The project's servo model on each servo, advanced lazily by the serving thread."""

    def __init__(self, n: int, inertia_kgm2: np.ndarray, initial_servo_rad: np.ndarray,
                 config: ServoModelConfig | None = None) -> None:
        self.n = n
        self.model = ServoModel(inertia_kgm2, config, position=initial_servo_rad)

    def sync(self, now_s: float) -> None:
        self.model.advance_to(now_s)

    def set_goal(self, index: int, servo_rad: float) -> None:
        self.model.goal[index] = servo_rad

    def set_torque(self, index: int, on: bool) -> None:
        self.model.torque_on[index] = on

    def present(self):
        m = self.model
        err = np.clip((m.goal - m.position) / m.config.figures.full_pwm_error_rad, -1, 1)
        pwm = np.where(m.torque_on, err, 0.0)
        return m.position.copy(), m.velocity.copy(), m.torque.copy(), pwm


class MujocoPhysics(Physics):
    """The MORF MuJoCo model stepped in real time by a background thread.

    ``index_of_joint[j]`` is the servo index driving joint ``j``; directions and offsets
    map servo angles to joint angles.
    """

    MAX_LAG_S = 0.25
    """If the thread falls this far behind real time it stops catching up."""

    def __init__(self, calibration: Calibration, servo_ids: Sequence[int],
                 rate_hz: float = 240.0, body_log_length: int = 200_000,
                 pose_file: str | None = None) -> None:
        self.n = len(servo_ids)
        pos = {i: k for k, i in enumerate(servo_ids)}
        missing = [i for i in calibration.ids if i not in pos]
        if missing:
            raise ValueError(f"calibration IDs {missing} are not on the emulated bus")
        self._joint_servo = np.array([pos[i] for i in calibration.ids])
        self._dir = calibration.directions
        self._off = calibration.offsets_rad
        self.robot = _robot.MujocoRobot(control_rate_hz=rate_hz)
        self.period_s = self.robot.control_period_s
        self._full_pwm_error_rad = _robot.ServoFigures().full_pwm_error_rad
        self._lock = threading.Lock()
        self._goal = np.zeros(self.n)
        self._torque_on = np.zeros(self.n, dtype=bool)
        self._pos = np.zeros(self.n)
        self._vel = np.zeros(self.n)
        self._tau = np.zeros(self.n)
        self._log: collections.deque = collections.deque(maxlen=body_log_length)
        self._pose = None
        if pose_file is not None:
            from locoadapt.hardware.pose_file import PoseFileWriter

            self._pose = PoseFileWriter(pose_file)
        self._publish(self.robot.state)
        self._goal[:] = self._pos
        self._started = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._clock = None
        self.lag_resets = 0
        self.steps = 0

    def _publish(self, s: _robot.RobotState) -> None:
        servo_pos = self._off + self._dir * s.joint_pos
        self._pos[self._joint_servo] = servo_pos
        self._vel[self._joint_servo] = self._dir * s.joint_vel
        self._tau[self._joint_servo] = self._dir * s.joint_torque
        self._log.append((s.time_s, *s.body_pos))
        if self._pose is not None:
            self._pose.write(s.time_s, s.body_pos, s.body_rpy)

    def start(self, clock) -> None:
        self._clock = clock
        self._thread = threading.Thread(target=self._run, name="emulator-mujoco", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._started.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self._pose is not None and (self._thread is None or not self._thread.is_alive()):
            self._pose.close()
            self._pose = None

    def _run(self) -> None:
        self._started.wait()
        if self._stop.is_set():
            return
        t_next = self._clock()
        while not self._stop.is_set():
            with self._lock:
                held = ~self._torque_on
                goal = self._goal.copy()
                goal[held] = self._pos[held]  # torque off: the target follows (limp)
            joint_targets = self._dir * (goal[self._joint_servo] - self._off)
            state = self.robot.step(joint_targets)
            with self._lock:
                self._publish(state)
            self.steps += 1
            t_next += self.period_s
            now = self._clock()
            if now - t_next > self.MAX_LAG_S:
                t_next = now
                self.lag_resets += 1
            wait = t_next - now
            if wait > 0 and self._stop.wait(wait / self._clock_scale()):
                break

    def _clock_scale(self) -> float:
        return getattr(self._clock, "scale", 1.0)

    def set_goal(self, index: int, servo_rad: float) -> None:
        with self._lock:
            self._goal[index] = servo_rad

    def set_torque(self, index: int, on: bool) -> None:
        with self._lock:
            self._torque_on[index] = on
        if on:
            self._started.set()

    def present(self):
        with self._lock:
            err = np.clip((self._goal - self._pos) / self._full_pwm_error_rad, -1, 1)
            pwm = np.where(self._torque_on, err, 0.0)
            return self._pos.copy(), self._vel.copy(), self._tau.copy(), pwm

    def body_log(self) -> np.ndarray:
        with self._lock:
            return np.array(self._log, dtype=float).reshape(-1, 4)


class _Clock:
    """Emulated time: ``scale`` x wall seconds since construction."""

    def __init__(self, scale: float) -> None:
        self.scale = float(scale)
        self._t0 = time.perf_counter()

    def __call__(self) -> float:
        return (time.perf_counter() - self._t0) * self.scale


# --- servos ------------------------------------------------------------------------------
class _Servo:
    """One emulated servo: its control table and fault flags."""

    def __init__(self, index: int, dxl_id: int, config: EmulatorConfig) -> None:
        self.index = index
        self.table = bytearray(ct.TABLE_SIZE)
        for e in ct.ENTRIES:
            self.put(e, e.default)
        self.put(ct.MODEL_NUMBER, config.model_number)
        self.put(ct.FIRMWARE_VERSION, config.firmware_version)
        self.put(ct.ID, dxl_id)
        self.put(ct.BAUD_RATE, ct.BAUD_TO_VALUE[config.baud])
        self.put(ct.PRESENT_INPUT_VOLTAGE, PRESENT_VOLTAGE_UNITS)
        self.put(ct.PRESENT_TEMPERATURE, PRESENT_TEMPERATURE_C)
        self.put(ct.RETURN_DELAY_TIME, config.return_delay_time)
        self.silent = False
        self.shutdown = False
        self.heard_at = 0.0
        """Emulated time of the last instruction packet (the bus watchdog's reference)."""

    @property
    def id(self) -> int:
        return self.table[ct.ID.address]

    def get(self, e: ct.Entry) -> int:
        return ct.decode_value(e, self.table, e.address)

    def put(self, e: ct.Entry, value: int) -> None:
        self.table[e.address:e.end] = ct.encode_value(e, value)

    @property
    def error_byte(self) -> int:
        return pr.ALERT_BIT if self.table[ct.HARDWARE_ERROR_STATUS.address] else 0


_PRESENT = struct.Struct("<HBBhhiiii")  # 120 tick, 122 moving, 123 moving status,
# 124 PWM, 126 current, 128 velocity, 132 position, 136 velocity / 140 position trajectory
_PRESENT_ADDR = ct.REALTIME_TICK.address
assert _PRESENT.size == ct.POSITION_TRAJECTORY.end - _PRESENT_ADDR
_I32, _U32 = struct.Struct("<i"), struct.Struct("<I")
_GOAL_ADDR = ct.GOAL_POSITION.address
_TORQUE_ADDR = ct.TORQUE_ENABLE.address
_SRL_ADDR = ct.STATUS_RETURN_LEVEL.address
_ID_ADDR = ct.ID.address
_MOVING_THR_ADDR = ct.MOVING_THRESHOLD.address
_RDT_ADDR = ct.RETURN_DELAY_TIME.address
_BW_ADDR = ct.BUS_WATCHDOG.address
WATCHDOG_UNIT_S = 0.020
"""Bus Watchdog(98) unit (e-manual: 20 ms)."""
WATCHDOG_ERROR = 0xFF
"""Bus Watchdog(98) after it tripped: -1 as a signed byte."""
RETURN_DELAY_UNIT_S = 2e-6
"""Return Delay Time(9) unit (e-manual: 2 us)."""
_GOAL_ENTRIES = (ct.GOAL_PWM, ct.GOAL_CURRENT, ct.GOAL_VELOCITY, ct.GOAL_POSITION)
_MIN_POS_ADDR = ct.MIN_POSITION_LIMIT.address
_MAX_POS_ADDR = ct.MAX_POSITION_LIMIT.address
_ENTRY_OF = [None] * ct.TABLE_SIZE
for _e in ct.ENTRIES:
    for _a in range(_e.address, _e.end):
        _ENTRY_OF[_a] = _e


@dataclass
class EmulatorStats:
    """Counters of the emulated bus."""

    packets_in: int = 0
    corrupt_in: int = 0
    status_out: int = 0
    dropped: int = 0
    corrupted: int = 0
    delayed: int = 0
    abandoned: int = 0
    """Scheduled replies dropped because the master sent a new instruction first."""
    baud_mismatch: int = 0
    """Reads ignored because the master's port was set to another XM430 baud rate."""
    by_instruction: collections.Counter = field(default_factory=collections.Counter)


# --- the bus -----------------------------------------------------------------------------
class BusEmulator:
    """Protocol 2.0 bus of emulated XM430-W350s on a pty, served by a background thread.

    Use as a context manager (or :meth:`start` / :meth:`stop`); :attr:`port` is the path to
    open with ``dynamixel_sdk.PortHandler``.
    """

    def __init__(self, config: EmulatorConfig | None = None,
                 physics: Physics | None = None) -> None:
        self.config = config or EmulatorConfig()
        cfg = self.config
        self.calibration = cfg.calibration or Calibration.default()
        self._servos = [_Servo(k, i, cfg) for k, i in enumerate(cfg.ids)]
        self._by_id = {s.id: s for s in self._servos}
        self._clock = _Clock(cfg.time_scale)
        self.physics = physics or self._make_physics()
        # initial goal = present position
        pos, _, _, _ = self.physics.present()
        for s in self._servos:
            s.put(ct.GOAL_POSITION, int(ct.rad_to_counts(pos[s.index])))
        self._lock = threading.RLock()
        self._rng = random.Random(cfg.faults.seed)
        f = cfg.faults
        self._drop_p, self._corrupt_p, self._delay_s = (
            f.drop_probability, f.corrupt_probability, f.delay_ms / 1000.0)
        self._fault_ids = None if f.fault_ids is None else set(f.fault_ids)
        self._drop_next: list[tuple[int, set | None]] = []
        self._corrupt_next: list[tuple[int, set | None]] = []
        self._delay_by_id: dict[int, float] = {}
        self._timed: list[tuple[float, str, int, int]] = sorted(
            [(t, "silent", i, 0) for i, t in f.silent]
            + [(t, "hw", i, bits) for i, bits, t in f.hardware_errors])
        self.stats = EmulatorStats()
        self._bus_free_at = 0.0
        self._pending: collections.deque[tuple[float, bytes]] = collections.deque()
        self._transport = TRANSPORTS[cfg.transport]()
        self._wake_r = self._wake_w = -1
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self._port = ""
        self.error: BaseException | None = None
        self._torque_events: list[tuple[float, int, bool, float]] = []
        self.watchdog_trips: list[tuple[float, int, float]] = []
        """(emulated time, servo ID, silent for s) of every bus watchdog that tripped."""
        self.torque_enable_writes: list[tuple[float, int, int]] = []
        """(emulated time, servo ID, value) of every write of Torque Enable, accepted or
        refused."""
        self.instruction_log: collections.deque[tuple[float, int, int, int]] = (
            collections.deque(maxlen=INSTRUCTION_LOG_LENGTH))
        """(emulated time, instruction, packet ID, start address or -1) of the last
        :data:`INSTRUCTION_LOG_LENGTH` instruction packets (who sent what, when)."""

    def _make_physics(self) -> Physics:
        cfg = self.config
        if cfg.mode == "mujoco":
            return MujocoPhysics(self.calibration, cfg.ids, cfg.mujoco_rate_hz,
                                 cfg.body_log_length, cfg.pose_file)
        joint_inertia = default_inertia_kgm2(cfg.servo_model.figures)
        init_joint = (_robot.STANDING_POSE_RAD if cfg.initial_joint_pos is None
                      else np.asarray(cfg.initial_joint_pos, dtype=float))
        init_servo = self.calibration.joint_to_servo_rad(init_joint)
        inertia = np.full(len(cfg.ids), cfg.servo_model.figures.armature_kgm2)
        servo_pos = np.zeros(len(cfg.ids))
        index = {i: k for k, i in enumerate(cfg.ids)}
        for j, dxl_id in enumerate(self.calibration.ids):
            if dxl_id in index:
                inertia[index[dxl_id]] = joint_inertia[j]
                servo_pos[index[dxl_id]] = init_servo[j]
        # start exactly on a position count, as a real encoder reads
        servo_pos = ct.counts_to_rad(ct.rad_to_counts(servo_pos))
        return ServoPhysics(len(cfg.ids), inertia, servo_pos, cfg.servo_model)

    # --- lifecycle ---------------------------------------------------------------------
    @property
    def port(self) -> str:
        """Path to open as the serial port: the pty's slave, or the socket."""
        return self._port

    def now(self) -> float:
        """Emulated time (s) since the emulator was built."""
        return self._clock()

    def start(self) -> BusEmulator:
        if self._thread is not None:
            return self
        self._port = self._transport.open()
        self._wake_r, self._wake_w = os.pipe()
        self.physics.start(self._clock)
        self._thread = threading.Thread(target=self._serve, name="bus-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        if self._thread is None:
            return
        self._stopping.set()
        os.write(self._wake_w, b"x")
        self._thread.join(timeout=5.0)
        self.physics.stop()
        self._transport.close()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._thread = None

    def __enter__(self) -> BusEmulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # --- run-time fault injection ------------------------------------------------------
    def drop_next(self, n: int = 1, ids: Iterable[int] | None = None) -> None:
        """Drop the next ``n`` status packets (of ``ids``, default any servo)."""
        with self._lock:
            self._drop_next.append([int(n), None if ids is None else set(ids)])

    def corrupt_next(self, n: int = 1, ids: Iterable[int] | None = None) -> None:
        """Corrupt the CRC of the next ``n`` status packets (of ``ids``)."""
        with self._lock:
            self._corrupt_next.append([int(n), None if ids is None else set(ids)])

    def set_delay(self, delay_ms: float, ids: Iterable[int] | None = None) -> None:
        """Delay the replies of ``ids`` (default all servos) by ``delay_ms``."""
        with self._lock:
            for i in (self.config.ids if ids is None else ids):
                self._delay_by_id[int(i)] = max(0.0, delay_ms) / 1000.0

    def set_silent(self, dxl_id: int, silent: bool = True) -> None:
        """Make servo ``dxl_id`` stop (or resume) answering."""
        with self._lock:
            self._by_id[dxl_id].silent = silent

    def inject_hardware_error(self, dxl_id: int, bits: int) -> None:
        """Set Hardware Error Status bits on ``dxl_id`` (the firmware's reaction follows)."""
        with self._lock:
            self._set_hw_error(self._by_id[dxl_id], bits)

    def clear_faults(self) -> None:
        with self._lock:
            self._drop_p = self._corrupt_p = self._delay_s = 0.0
            self._drop_next.clear()
            self._corrupt_next.clear()
            self._delay_by_id.clear()
            self._timed.clear()
            for s in self._servos:
                s.silent = False

    # --- inspection --------------------------------------------------------------------
    def torque_enabled(self) -> dict[int, bool]:
        """ID -> Torque Enable(64)."""
        with self._lock:
            return {s.id: bool(s.get(ct.TORQUE_ENABLE)) for s in self._servos}

    def read_entry(self, dxl_id: int, entry: ct.Entry) -> int:
        """A control-table value of one servo (present values refreshed first)."""
        with self._lock:
            self._refresh_present()
            return self._by_id[dxl_id].get(entry)

    def goal_counts(self) -> dict[int, int]:
        with self._lock:
            return {s.id: s.get(ct.GOAL_POSITION) for s in self._servos}

    def body_log(self) -> np.ndarray:
        """(n, 4) rows (time s, x, y, z m) of the body (``mujoco`` mode)."""
        return self.physics.body_log()

    def servo_positions_rad(self) -> np.ndarray:
        """Servo angles (rad) in the order of ``config.ids`` (synced to now)."""
        with self._lock:
            self.physics.sync(self.now())
            return self.physics.present()[0]

    # --- serving -----------------------------------------------------------------------
    def _serve(self) -> None:
        """Serving loop: wait in ``select`` for instruction bytes, the next scheduled reply
        or the idle timeout; never spins."""
        parser = pr.PacketParser()
        pending = self._pending
        transport = self._transport
        try:
            while not self._stopping.is_set():
                timeout = IDLE_SYNC_S if not pending else max(
                    0.0, pending[0][0] - time.perf_counter())
                with self._lock:
                    due = self._watchdog_due()
                if due is not None:
                    timeout = min(timeout, max(0.0, (due - self.now()) / self._clock.scale))
                ready, _, _ = select.select([*transport.wait_fds(), self._wake_r], [], [],
                                            timeout)
                if self._wake_r in ready:
                    break
                data = transport.read(ready) if ready else None
                if data:
                    arrival = time.perf_counter()
                    if not self._baud_matches():
                        # the master talks at another baud rate: the servos see noise
                        self.stats.baud_mismatch += 1
                        continue
                    if pending:
                        # the master sent a new instruction: it gave up waiting, and the
                        # servos that had not answered yet drop their replies
                        self.stats.abandoned += len(pending)
                        pending.clear()
                    for packet in parser.feed(data):
                        with self._lock:
                            replies = self._handle(packet)
                        self._schedule(replies, arrival, packet)
                elif not pending and not ready:
                    # idle: keep the lazily integrated physics near the present, so that
                    # the next packet does not pay for a long backlog
                    with self._lock:
                        self.physics.sync(self.now())
                        self._check_watchdogs(self.now())
                self._flush_due()
        except BaseException as err:  # surfaced to tests through .error
            self.error = err
            raise

    def _baud_matches(self) -> bool:
        """Whether the master's port speed (the pty's termios, which the master side sees)
        is the bus's baud rate; a speed that is no XM430 rate (a program that never set
        one) counts as matching."""
        speed = self._transport.speed()
        if speed is None:
            return True
        rate = _TERMIOS_RATES.get(speed)
        return rate is None or rate == self.config.baud

    def _schedule(self, replies: list[tuple[float, bytes]], arrival: float, packet) -> None:
        """Queue replies at their due times: per-reply delays (slow servos delay the ones
        after them, as on a half-duplex bus) and the optional wire timing."""
        cfg = self.config
        if cfg.wire_timing:
            byte_s = BITS_PER_BYTE / cfg.baud
            raw_len = len(packet.raw) if isinstance(packet, pr.CorruptPacket) else len(
                packet.encode())
            t = max(arrival, self._bus_free_at) + raw_len * byte_s
        else:
            byte_s = 0.0
            t = arrival
        for delay_s, data in replies:
            t += delay_s + len(data) * byte_s
            self._pending.append((t, data))
        self._bus_free_at = t

    def _flush_due(self) -> None:
        """Write every queued reply whose time has come (consecutive ones in one write)."""
        pending = self._pending
        if not pending:
            return
        now = time.perf_counter()
        out = bytearray()
        while pending and pending[0][0] <= now:
            out += pending.popleft()[1]
        if out:
            self._write(out)

    def _write(self, data: bytes | bytearray) -> None:
        self._transport.write(bytes(data))

    # --- instruction handling (called with the lock held) -------------------------------
    def _apply_timed_faults(self, now: float) -> None:
        while self._timed and self._timed[0][0] <= now:
            _, kind, dxl_id, bits = self._timed.pop(0)
            s = self._by_id.get(dxl_id)
            if s is None:
                continue
            if kind == "silent":
                s.silent = True
            else:
                self._set_hw_error(s, bits)

    def _set_hw_error(self, s: _Servo, bits: int) -> None:
        self.physics.sync(self.now())
        s.put(ct.HARDWARE_ERROR_STATUS, bits & 0xFF)
        if bits & ct.HardwareError.INPUT_VOLTAGE:
            s.put(ct.PRESENT_INPUT_VOLTAGE, LOW_VOLTAGE_UNITS)
        if bits & ct.HardwareError.OVERHEATING:
            s.put(ct.PRESENT_TEMPERATURE, OVERHEATED_TEMPERATURE_C)
        if bits & s.get(ct.SHUTDOWN):
            s.shutdown = True
            if s.get(ct.TORQUE_ENABLE):
                self._log_torque(s, False)
            s.put(ct.TORQUE_ENABLE, 0)
            self.physics.set_torque(s.index, False)

    def _watchdog_due(self) -> float | None:
        """Emulated time at which the next bus watchdog trips (None: none armed)."""
        due = None
        for s in self._servos:
            units = s.table[_BW_ADDR]
            if 1 <= units <= 127 and s.table[_TORQUE_ADDR]:
                t = s.heard_at + units * WATCHDOG_UNIT_S
                due = t if due is None or t < due else due
        return due

    def _check_watchdogs(self, now: float) -> None:
        """Trip every armed watchdog whose servo heard nothing for its time: the servo
        stops where it is, Bus Watchdog reads -1, goals turn read-only."""
        for s in self._servos:
            units = s.table[_BW_ADDR]
            if (1 <= units <= 127 and s.table[_TORQUE_ADDR]
                    and now - s.heard_at > units * WATCHDOG_UNIT_S):
                self.physics.sync(now)
                pos = float(self.physics.present()[0][s.index])
                s.put(ct.GOAL_POSITION, int(ct.rad_to_counts(pos)))
                self.physics.set_goal(s.index, float(ct.counts_to_rad(
                    ct.rad_to_counts(pos))))
                s.table[_BW_ADDR] = WATCHDOG_ERROR
                self.watchdog_trips.append((now, s.id, now - s.heard_at))

    def _log_torque(self, s: _Servo, on: bool) -> None:
        log = self.physics.body_log()
        z = float(log[-1, 3]) if len(log) else float("nan")
        self._torque_events.append((self.now(), s.id, bool(on), z))

    def torque_log(self) -> list[tuple[float, int, bool, float]]:
        """(emulated time, servo ID, torque on, body height m or NaN) of every change of
        Torque Enable (writes, shutdowns, reboots), oldest first."""
        with self._lock:
            return list(self._torque_events)

    def _handle(self, packet) -> list[tuple[float, bytes]]:
        """Execute one instruction; returns the status packets to send, with delays."""
        now = self.now()
        self.stats.packets_in += 1
        self._apply_timed_faults(now)
        self.physics.sync(now)
        if isinstance(packet, pr.InstructionPacket):
            self._check_watchdogs(now)  # a packet late for its watchdog comes too late
            for s in self._servos:
                s.heard_at = now
            p = packet.params
            self.instruction_log.append((now, int(packet.instruction), packet.id,
                                         p[0] | (p[1] << 8) if len(p) >= 2 and
                                         packet.instruction != pr.Instruction.PING else -1))
        if isinstance(packet, pr.CorruptPacket):
            self.stats.corrupt_in += 1
            s = self._by_id.get(packet.id)
            return self._status(s, pr.ErrorNumber.CRC) if s is not None else []
        if not isinstance(packet, pr.InstructionPacket):
            return []  # a status packet on the bus (echo, another master): ignore
        inst, params, pid = packet.instruction, packet.params, packet.id
        self.stats.by_instruction[inst] += 1
        try:
            if inst == pr.Instruction.PING:
                targets = self._servos if pid == pr.BROADCAST_ID else (
                    [self._by_id[pid]] if pid in self._by_id else [])
                out = []
                for s in targets:
                    fw = s.get(ct.FIRMWARE_VERSION)
                    out += self._status(s, 0, ct.encode_value(ct.MODEL_NUMBER, s.get(
                        ct.MODEL_NUMBER)) + bytes((fw,)), level=0)
                return out
            if inst == pr.Instruction.READ:
                s = self._by_id.get(pid)
                if s is None:
                    return []
                address, length = pr.parse_address_length(params)
                if address + length > ct.TABLE_SIZE or length == 0:
                    return self._status(s, pr.ErrorNumber.ACCESS, level=1)
                self._refresh_present()
                return self._status(s, 0, bytes(s.table[address:address + length]), level=1)
            if inst == pr.Instruction.WRITE:
                if len(params) < 3:
                    raise pr.PacketError("write without data")
                address = params[0] | (params[1] << 8)
                targets = self._servos if pid == pr.BROADCAST_ID else (
                    [self._by_id[pid]] if pid in self._by_id else [])
                out = []
                for s in targets:
                    answers = s.table[_SRL_ADDR] >= 2  # the level before this write counts
                    err = self._write_table(s, address, params[2:])
                    if pid != pr.BROADCAST_ID and answers:
                        out += self._status(s, err, level=0)
                return out
            if inst == pr.Instruction.SYNC_WRITE:
                address, _, data = pr.parse_sync_write(params)
                for dxl_id, d in data.items():
                    s = self._by_id.get(dxl_id)
                    if s is not None:
                        self._write_table(s, address, d)
                return []
            if inst in (pr.Instruction.SYNC_READ, pr.Instruction.FAST_SYNC_READ):
                address, length = pr.parse_address_length(params)
                ids = list(params[4:])
                if address + length > ct.TABLE_SIZE or length == 0:
                    return []
                self._refresh_present()
                if inst == pr.Instruction.SYNC_READ:
                    out = []
                    for dxl_id in ids:
                        s = self._by_id.get(dxl_id)
                        if s is not None:
                            out += self._status(
                                s, 0, bytes(s.table[address:address + length]), level=1)
                    return out
                return self._fast_sync_read(ids, address, length)
            if inst == pr.Instruction.REBOOT:
                s = self._by_id.get(pid)
                if s is None:
                    return []
                out = self._status(s, 0, level=2)
                self._reboot(s)
                return out
            s = self._by_id.get(pid)
            return self._status(s, pr.ErrorNumber.INSTRUCTION) if s is not None else []
        except pr.PacketError:
            s = self._by_id.get(pid)
            return self._status(s, pr.ErrorNumber.DATA_LENGTH) if s is not None else []

    def _reboot(self, s: _Servo) -> None:
        if s.get(ct.TORQUE_ENABLE):
            self._log_torque(s, False)
        s.put(ct.HARDWARE_ERROR_STATUS, 0)
        s.put(ct.TORQUE_ENABLE, 0)
        s.put(ct.PRESENT_INPUT_VOLTAGE, PRESENT_VOLTAGE_UNITS)
        s.put(ct.PRESENT_TEMPERATURE, PRESENT_TEMPERATURE_C)
        s.shutdown = False
        if s.get(ct.BUS_WATCHDOG) == WATCHDOG_ERROR:
            s.put(ct.BUS_WATCHDOG, 0)
        self.physics.set_torque(s.index, False)

    def _write_table(self, s: _Servo, address: int, data: bytes) -> int:
        """Apply a write; returns the error number for the status packet."""
        if address == _GOAL_ADDR and len(data) == 4:  # the 60 Hz path
            if s.table[_BW_ADDR] == WATCHDOG_ERROR:
                return pr.ErrorNumber.DATA_RANGE  # goals are read-only after the watchdog
            v = _I32.unpack_from(data)[0]
            if not (_U32.unpack_from(s.table, _MIN_POS_ADDR)[0] <= v
                    <= _U32.unpack_from(s.table, _MAX_POS_ADDR)[0]):
                return pr.ErrorNumber.DATA_LIMIT
            s.table[_GOAL_ADDR:_GOAL_ADDR + 4] = data
            self.physics.set_goal(s.index, (v - ct.POSITION_CENTRE_COUNTS) * ct.RAD_PER_COUNT)
            return pr.ErrorNumber.NONE
        end = address + len(data)
        if end > ct.TABLE_SIZE or not data:
            return pr.ErrorNumber.ACCESS
        a = address
        entries = []
        while a < end:
            e = _ENTRY_OF[a]
            if e is None or e.address != a:
                return pr.ErrorNumber.ACCESS
            if e.end > end:
                return pr.ErrorNumber.DATA_LENGTH
            if not e.writable:
                return pr.ErrorNumber.ACCESS
            if e.eeprom and s.get(ct.TORQUE_ENABLE):
                return pr.ErrorNumber.ACCESS
            entries.append(e)
            a = e.end
        values = [(e, ct.decode_value(e, data, e.address - address)) for e in entries]
        for e, v in values:
            if e is ct.TORQUE_ENABLE:
                self.torque_enable_writes.append((self.now(), s.id, v))
        for e, v in values:  # validate everything before changing anything
            if e is ct.TORQUE_ENABLE and v not in (0, 1):
                return pr.ErrorNumber.DATA_RANGE
            if e is ct.BUS_WATCHDOG and v > 127:
                return pr.ErrorNumber.DATA_RANGE
            if e in _GOAL_ENTRIES and s.table[_BW_ADDR] == WATCHDOG_ERROR:
                return pr.ErrorNumber.DATA_RANGE
            if e is ct.GOAL_POSITION and not (
                    s.get(ct.MIN_POSITION_LIMIT) <= v <= s.get(ct.MAX_POSITION_LIMIT)):
                return pr.ErrorNumber.DATA_LIMIT
            if e is ct.TORQUE_ENABLE and v == 1 and s.shutdown:
                return pr.ErrorNumber.RESULT_FAIL
            if e is ct.ID and (v > pr.MAX_ID or (v in self._by_id and v != s.id)):
                return pr.ErrorNumber.DATA_RANGE
        for e, v in values:
            if e is ct.TORQUE_ENABLE and bool(v) != bool(s.table[_TORQUE_ADDR]):
                self._log_torque(s, bool(v))
            s.put(e, v)
            if e is ct.GOAL_POSITION:
                self.physics.set_goal(s.index, float(ct.counts_to_rad(v)))
            elif e is ct.TORQUE_ENABLE:
                self.physics.set_torque(s.index, bool(v))
            elif e is ct.ID:
                self._by_id = {x.id: x for x in self._servos}
        return pr.ErrorNumber.NONE

    def _refresh_present(self) -> None:
        """Write the physics state into every servo's present-value registers
        (Realtime Tick(120) .. Position Trajectory(140), one struct per servo)."""
        pos, vel, tau, pwm = self.physics.present()
        on = np.array([s.table[_TORQUE_ADDR] for s in self._servos], dtype=bool)
        pos_c = ct.rad_to_counts(pos).tolist()
        vel_u = ct.radps_to_velocity(vel)
        moving_thr = np.array([_U32.unpack_from(s.table, _MOVING_THR_ADDR)[0]
                               for s in self._servos])
        moving = (np.abs(vel_u) > moving_thr).tolist()
        cur_u = np.where(on, np.clip(ct.torque_nm_to_current(tau), -32768, 32767), 0).tolist()
        pwm_u = np.where(on, np.rint(pwm * PWM_LIMIT_UNITS), 0).astype(np.int64).tolist()
        vel_u = vel_u.tolist()
        tick = int(self.now() * 1000.0) % 32768
        for s in self._servos:
            k = s.index
            goal = _I32.unpack_from(s.table, _GOAL_ADDR)[0]
            _PRESENT.pack_into(s.table, _PRESENT_ADDR, tick, int(moving[k]), 0, pwm_u[k],
                               cur_u[k], vel_u[k], pos_c[k], 0, goal)

    def _fault_applies(self, s: _Servo) -> bool:
        return self._fault_ids is None or s.id in self._fault_ids

    def _take(self, queue: list, s: _Servo) -> bool:
        for item in queue:
            n, ids = item
            if ids is None or s.id in ids:
                item[0] -= 1
                if item[0] <= 0:
                    queue.remove(item)
                return True
        return False

    def _status(self, s: _Servo | None, error: int, params: bytes = b"",
                level: int = 2) -> list[tuple[float, bytes]]:
        """The (delay, bytes) reply of servo ``s``, after faults; [] if it sends none.

        ``level``: the lowest Status Return Level(68) at which this reply is sent (0: ping,
        1: reads, 2: everything)."""
        if s is None or s.silent:
            return []
        if s.table[_SRL_ADDR] < level:
            return []
        rdt_s = s.table[_RDT_ADDR] * RETURN_DELAY_UNIT_S
        if not (self._drop_next or self._corrupt_next or self._delay_by_id or self._drop_p
                or self._corrupt_p or self._delay_s):  # no fault configured: fast path
            self.stats.status_out += 1
            return [(rdt_s, pr.status(s.table[_ID_ADDR], error | s.error_byte, params))]
        delay = self._delay_by_id.get(s.id, 0.0) + rdt_s
        applies = self._fault_applies(s)
        if applies:
            delay += self._delay_s
        if self._take(self._drop_next, s) or (
                applies and self._drop_p and self._rng.random() < self._drop_p):
            self.stats.dropped += 1
            return []
        raw = pr.status(s.id, error | s.error_byte, params)
        if self._take(self._corrupt_next, s) or (
                applies and self._corrupt_p and self._rng.random() < self._corrupt_p):
            raw = raw[:-2] + bytes((raw[-2] ^ 0xFF, raw[-1]))
            self.stats.corrupted += 1
        if delay:
            self.stats.delayed += 1
        self.stats.status_out += 1
        return [(delay, raw)]

    def _fast_sync_read(self, ids: list[int], address: int, length: int):
        """One status packet for all ``ids``; a missing, silent or dropped servo breaks the
        chain (the packet stops there and the master times out)."""
        entries = []
        delay = 0.0
        broken = False
        corrupt = False
        for dxl_id in ids:
            s = self._by_id.get(dxl_id)
            if s is None or s.silent:
                broken = True
                break
            applies = self._fault_applies(s)
            delay += self._delay_by_id.get(s.id, 0.0) + (self._delay_s if applies else 0.0)
            if self._take(self._drop_next, s) or (
                    applies and self._drop_p and self._rng.random() < self._drop_p):
                self.stats.dropped += 1
                broken = True
                break
            if self._take(self._corrupt_next, s) or (
                    applies and self._corrupt_p and self._rng.random() < self._corrupt_p):
                corrupt = True
            entries.append((s.id, s.error_byte, bytes(s.table[address:address + length])))
        full_len = len(ids) * (4 + length) + 1
        if not entries:
            return []
        raw = pr.fast_sync_read_status(entries)
        if broken:  # header announces every servo, the bytes stop at the break
            raw = raw[:5] + bytes((full_len & 0xFF, full_len >> 8)) + raw[7:-2]
        elif corrupt:
            raw = raw[:-2] + bytes((raw[-2] ^ 0xFF, raw[-1]))
            self.stats.corrupted += 1
        self.stats.status_out += 1
        return [(delay, raw)]


# --- in a separate process --------------------------------------------------------------
class EmulatorProcess:
    """The emulator in its own process (``locoadapt emulate``), so that it does not share the
    interpreter lock with the program under test.

    ``args`` are the command-line options (``["--mode", "servo", "--time-scale", "4"]``);
    :attr:`port` is the pty path the process printed. Run-time fault injection is not
    available this way (use the command-line fault options).
    """

    def __init__(self, args: Sequence[str] = (), timeout_s: float = 300.0) -> None:
        import subprocess

        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "locoadapt.cli", "emulate", *args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        # the port line (the process imports MuJoCo first); timeout_s is a failsafe far
        # above the idle start-up time (about 2 s)
        ready, _, _ = select.select([self._proc.stdout], [], [], timeout_s)
        line = self._proc.stdout.readline() if ready else ""
        if not line.startswith("locoadapt emulator (") or ": " not in line:
            self.stop()
            raise RuntimeError(f"emulator process did not print its port line within "
                               f"{timeout_s:g} s: got {line!r}")
        self.port = line.rsplit(": ", 1)[1].strip()

    def stop(self) -> int:
        """Ctrl-C the process and wait; returns its exit status."""
        import signal

        if self._proc.poll() is None:
            self._proc.send_signal(signal.SIGINT)
            try:
                self._proc.communicate(timeout=10)
            except Exception:
                self._proc.kill()
                self._proc.communicate()
        return self._proc.returncode

    def __enter__(self) -> EmulatorProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


# --- command line ------------------------------------------------------------------------
def parse_ids(text: str) -> tuple[int, ...]:
    """'1-18' or '1,2,5-7' -> IDs (each 0..252, no repeats; ValueError otherwise)."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if "-" in part:
            a, b = (int(x) for x in part.split("-", 1))
            for v in (a, b):
                if not 0 <= v <= pr.MAX_ID:
                    raise ValueError(f"servo ID {v} is outside 0..{pr.MAX_ID}")
            if b < a:
                raise ValueError(f"ID range {part} is empty")
            out += range(a, b + 1)
        elif part:
            v = int(part)
            if not 0 <= v <= pr.MAX_ID:
                raise ValueError(f"servo ID {v} is outside 0..{pr.MAX_ID}")
            out.append(v)
    if len(set(out)) != len(out):
        raise ValueError("an ID is listed twice")
    return tuple(out)


def serve(config: EmulatorConfig, out=None, stop: threading.Event | None = None) -> int:
    """Start an emulator, print its port on one line, serve until Ctrl-C (or ``stop``)."""
    out = out or sys.stdout
    ids = config.ids
    with BusEmulator(config) as emu:
        waiter = stop or threading.Event()
        try:    # Ctrl-C right after the port line is still a clean stop
            print(f"locoadapt emulator ({config.mode} mode, {len(ids)} x XM430-W350, IDs "
                  f"{ids[0]}..{ids[-1]}): {emu.port}", file=out, flush=True)
            while not waiter.wait(0.5):
                if emu.error is not None:
                    print(f"locoadapt emulator: failed: {emu.error}", file=out, flush=True)
                    return 1
        except KeyboardInterrupt:
            pass
    print("locoadapt emulator: stopped", file=out, flush=True)
    return 0
