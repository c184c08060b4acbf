"""Plain functions behind the hardware commands (``locoadapt servo scan|read|calibrate|
check|reboot``, ``locoadapt emulate``); the argument parsing lives in ``locoadapt.cli``.

Each returns an exit status and prints to ``out`` (default stdout). Bad input (a port that
does not open or is in use, an unsupported baud rate, bad fault options) raises
:class:`~locoadapt.errors.UserError`, which ``locoadapt.cli`` prints on one line with
exit status 2; a hardware fault raises :class:`~locoadapt.hardware.safety.HardwareFault`
(exit status :data:`~locoadapt.hardware.safety.HARDWARE_FAULT_EXIT`, 3).
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Iterable, Sequence

import numpy as np

from locoadapt.errors import UserError
from locoadapt.hardware import control_table as ct


def servo_scan(port: str, baud: int = 1_000_000, ids: Iterable[int] | None = None,
               out=None, latency_timer_ms: float = 16.0, all_bauds: bool = False) -> int:
    """Print the servos found on ``port`` (ID, model, firmware, hardware error); with
    ``all_bauds`` at every baud rate the SDK can set (new servos ship at 57,600).

    Returns 0 when at least one servo answered, 1 when none did.
    """
    from locoadapt.hardware.dynamixel import SDK_BAUD_RATES
    from locoadapt.hardware.scan import format_scan, scan

    out = out or sys.stdout
    found = 0
    for rate in (SDK_BAUD_RATES if all_bauds else (baud,)):
        servos = scan(port, rate, ids, latency_timer_ms=latency_timer_ms)
        found += len(servos)
        if servos or not all_bauds:
            print(format_scan(servos, port, rate), file=out, flush=True)
    if all_bauds and not found:
        print(f"0 servo(s) on {port} at any of "
              f"{', '.join(f'{b:,}' for b in SDK_BAUD_RATES)} baud", file=out, flush=True)
    return 0 if found else 1


class Bus:
    """A port and the SDK's packet handler, with retried reads and confirmed writes, for
    the one-shot servo commands (read, calibrate, check, reboot). Every transaction is
    tried as the plant's connect-time ones are (:class:`~locoadapt.hardware.dynamixel.
    DynamixelConfig` ``connect_attempts`` and ``connect_retry_s``): at least ``attempts``
    times and for at least ``retry_s``, the input cleared before each retry (a late reply
    of the last try must not count). Measured: 5 tries without the time floor, 34 ms
    each, once missed servos 1 and 2 of an emulated bus whose pseudo-terminal stalled
    (the docs-commands test on an idle machine)."""

    def __init__(self, port: str, baud: int, latency_timer_ms: float = 16.0,
                 attempts: int = 5, retry_s: float = 3.0) -> None:
        from locoadapt.hardware.dynamixel import PROTOCOL_VERSION, open_port, require_sdk

        self.sdk = require_sdk()
        self.name, self.attempts, self.retry_s = port, attempts, retry_s
        self.port = open_port(port, baud, latency_timer_ms)
        self.ph = self.sdk.PacketHandler(PROTOCOL_VERSION)
        self._eeprom: dict[int, bytes] = {}

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc) -> None:
        self.port.closePort()

    def _tries(self, floor: bool = True):
        """Tries of one transaction (see the class docstring); ``floor`` False: the
        attempts alone."""
        import time

        t0, k = time.monotonic(), 0
        while k < self.attempts or (floor and time.monotonic() - t0 < self.retry_s):
            if k:
                self.port.clearPort()
            yield k
            k += 1

    def ping(self, dxl_id: int, floor: bool = True) -> int | None:
        """Model number, None if the servo does not answer."""
        for _ in self._tries(floor):
            model, result, _ = self.ph.ping(self.port, dxl_id)
            if result == self.sdk.COMM_SUCCESS:
                return int(model)
        return None

    def read(self, dxl_id: int, entry: ct.Entry) -> int:
        """A value; EEPROM values from one cached read of the EEPROM area (a late reply
        of a retried read then carries the same bytes)."""
        if entry.eeprom:
            if dxl_id not in self._eeprom:
                self._eeprom[dxl_id] = self._block(dxl_id, 0, ct.TORQUE_ENABLE.address,
                                                   "its EEPROM area")
            return ct.decode_value(entry, self._eeprom[dxl_id], entry.address)
        return ct.decode_value(entry, self._block(dxl_id, entry.address, entry.size,
                                                  entry.name), 0)

    def _block(self, dxl_id: int, address: int, length: int, name: str) -> bytes:
        from locoadapt.hardware.dynamixel import describe_result

        result = 0
        for _ in self._tries():
            data, result, _ = self.ph.readTxRx(self.port, dxl_id, address, length)
            if result == self.sdk.COMM_SUCCESS and len(data) == length:
                return bytes(data)
            result = result if result != self.sdk.COMM_SUCCESS else -3002
        raise UserError(f"servo {dxl_id}: cannot read {name} on {self.name} "
                        f"({describe_result(result)})")

    def write(self, dxl_id: int, entry: ct.Entry, value: int) -> None:
        from locoadapt.hardware.dynamixel import describe_result

        fn = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx,
              4: self.ph.write4ByteTxRx}[entry.size]
        raw = int(value) & ((1 << (8 * entry.size)) - 1)
        self._eeprom.pop(dxl_id, None)
        result = error = 0
        for _ in self._tries():
            result, error = fn(self.port, dxl_id, entry.address, raw)
            if result == self.sdk.COMM_SUCCESS and not (error & 0x7F):
                return
        raise UserError(f"servo {dxl_id}: cannot write {entry.name} = {value} on "
                        f"{self.name} ({describe_result(result)}, error 0x{error:02X})")

    def require(self, ids: Iterable[int]) -> None:
        """Every one of ``ids`` answers a ping (UserError naming the missing ones); once
        one is missing, the others get the attempts without the time floor (a bus without
        power would otherwise take a floor per servo)."""
        missing = []
        for i in ids:
            if self.ping(i, floor=not missing) is None:
                missing.append(i)
        if missing:
            raise UserError(f"{len(missing)} servo(s) do not answer on {self.name}: "
                            f"{', '.join(map(str, missing[:8]))}"
                            f"{' ...' if len(missing) > 8 else ''} (check power, wiring, "
                            f"--baud and the calibration)")


def _calibration(path):
    from locoadapt.hardware.calibration import Calibration

    return Calibration.default() if path is None else Calibration.load(path)


def servo_read(port: str, baud: int = 1_000_000, calibration=None, out=None) -> int:
    """Print each joint's servo, Present Position (counts) and angle (servo and joint,
    rad and degrees, through the calibration); also the hardware error status."""
    import math

    out = out or sys.stdout
    cal = _calibration(calibration)
    with Bus(port, baud) as bus:
        bus.require(cal.ids)
        counts = [bus.read(j.id, ct.PRESENT_POSITION) for j in cal.joints]
        errors = [bus.read(j.id, ct.HARDWARE_ERROR_STATUS) for j in cal.joints]
    joint = cal.counts_to_joint(counts)
    print(f"{'joint':<6} {'id':>3} {'counts':>6} {'servo_rad':>9} {'joint_rad':>9} "
          f"{'joint_deg':>9}  hardware error", file=out)
    for j, c, q, e in zip(cal.joints, counts, joint, errors, strict=True):
        servo = float(ct.counts_to_rad(c))
        print(f"{j.joint:<6} {j.id:>3} {c:>6} {servo:>+9.4f} {q:>+9.4f} "
              f"{math.degrees(q):>+9.2f}  {ct.describe_hardware_error(e)}", file=out)
    out.flush()
    return 0


CALIBRATION_SECOND_POSE_RAD = {"tc": 0.35, "cf": 0.35, "ft": -1.75}
"""The second pose of ``servo calibrate`` (rad, per joint type): each foot swung forward
by 20 degrees, the femur lifted 20 degrees, the tibia folded down 100 degrees (the standing
pose with the TC forward). Every joint moves at least 0.35 rad from the zero pose, so the
direction of each servo shows."""


def servo_calibrate(port: str, out_path, baud: int = 1_000_000, ids=None, out=None,
                    ask=None) -> int:
    """Walk the user through the calibration and write the file (validated, atomically).

    1. torque off (the legs move by hand); every servo of ``ids`` (default 1..18 in joint
       order) must answer;
    2. the zero pose (every joint at 0: TC straight out, femur horizontal, tibia in line
       with the femur): ``offset_rad`` = the servo angle there;
    3. the second pose (:data:`CALIBRATION_SECOND_POSE_RAD`): ``direction`` = the sign of
       the servo's move against the joint's; a joint that moved less than half the
       expected angle is an error naming it (nothing written).
    """
    from locoadapt.hardware import _robot
    from locoadapt.hardware.calibration import Calibration, JointLimits

    out = out or sys.stdout
    ask = ask or input      # the prompts (tests and other front ends pass their own)
    ids = list(range(1, _robot.N_JOINTS + 1)) if ids is None else list(ids)
    if len(ids) != _robot.N_JOINTS:
        raise UserError(f"--ids: need {_robot.N_JOINTS} IDs in joint order "
                        f"({', '.join(_robot.JOINT_NAMES)}), got {len(ids)}")
    second = np.array([CALIBRATION_SECOND_POSE_RAD[t] for t in _robot.JOINT_TYPES])
    with Bus(port, baud) as bus:
        bus.require(ids)
        for i in ids:
            bus.write(i, ct.TORQUE_ENABLE, 0)
        print("torque is off on every servo: the legs move by hand", file=out, flush=True)
        ask("1/2: put every joint at its zero (TC straight out from the body, femur "
            "horizontal, tibia in line with the femur), then press Enter ")
        zero = np.array([ct.counts_to_rad(bus.read(i, ct.PRESENT_POSITION)) for i in ids])
        ask("2/2: swing each foot forward 20 deg, lift each femur 20 deg, fold each tibia "
            "down 100 deg (the standing pose, feet forward), then press Enter ")
        pose = np.array([ct.counts_to_rad(bus.read(i, ct.PRESENT_POSITION)) for i in ids])
    moved = pose - zero
    small = np.flatnonzero(np.abs(moved) < 0.5 * np.abs(second))
    if len(small):
        j = int(small[0])
        raise UserError(f"servo calibrate: {_robot.JOINT_NAMES[j]} (servo {ids[j]}) moved "
                        f"{moved[j]:+.2f} rad between the two poses, expected about "
                        f"{second[j]:+.2f} rad: nothing written, start again")
    direction = np.where(np.sign(moved) == np.sign(second), 1, -1)
    data = {"format": "locoadapt-calibration", "version": 1, "robot": "morf",
            "notes": "written by locoadapt servo calibrate",
            "joints": {name: {"id": int(i), "direction": int(d), "offset_rad": round(float(o), 6)}
                       for name, i, d, o in zip(_robot.JOINT_NAMES, ids, direction, zero,
                                                strict=True)}}
    cal = Calibration.from_dict(data, source=str(out_path), limits=JointLimits.default())
    cal.save(out_path)
    print(f"calibration written to {out_path} ({int(np.sum(direction < 0))} joints with "
          f"direction -1)", file=out, flush=True)
    return 0


def servo_check(port: str, baud: int = 1_000_000, calibration=None, fix: bool = False,
                out=None) -> int:
    """The preflight checks (:mod:`locoadapt.hardware.preflight`) of every servo of the
    calibration, and the adapter's latency timer; ``fix`` writes the right values.
    Returns 0 when every check passes (after the fixes), 1 otherwise."""
    from locoadapt.hardware.calibration import JointLimits
    from locoadapt.hardware.dynamixel import adapter_latency_timer_ms, latency_timer_fix
    from locoadapt.hardware.preflight import PREFLIGHT_CHECKS, format_findings, run_preflight

    out = out or sys.stdout
    cal = _calibration(calibration)
    with Bus(port, baud) as bus:
        bus.require(cal.ids)
        findings = run_preflight(bus.read, bus.write, cal, JointLimits.default(), baud,
                                 fix=fix)
    lines = format_findings(findings, cal.label)
    latency = adapter_latency_timer_ms(port)
    latency_ok = latency is None or latency == 1
    for line in lines:
        print(line, file=out)
    if not latency_ok:
        print(f"adapter: latency_timer is {latency:g} ms, expected 1: "
              f"{latency_timer_fix(port)}", file=out)
    failed = [f for f in findings if not f.fixed]
    print(f"{len(cal.ids)} servos, checks {', '.join(PREFLIGHT_CHECKS)}: "
          + ("all passed" if not findings else
             f"{len(findings) - len(failed)} fixed, {len(failed)} failed"
             + ("" if fix or not failed else " (--fix writes the right values)"))
          + ("" if latency is not None else "; no latency timer in sysfs for this port"),
          file=out, flush=True)
    return 0 if not failed and latency_ok else 1


def servo_reboot(port: str, ids: Sequence[int], baud: int = 1_000_000, out=None) -> int:
    """Reboot ``ids`` (Protocol 2.0 Reboot: clears a hardware error and its shutdown;
    torque comes back off); prints each servo's hardware error status afterwards.
    Returns 0 when every servo came back without an error, 1 otherwise."""
    import time

    out = out or sys.stdout
    with Bus(port, baud) as bus:
        bus.require(ids)
        for i in ids:
            for _ in range(bus.attempts):
                result, _ = bus.ph.reboot(bus.port, i)
                if result == bus.sdk.COMM_SUCCESS:
                    break
        bad = 0
        for i in ids:
            deadline = time.monotonic() + 2.0   # a real servo boots in about 0.5 s
            model = bus.ping(i)
            while model is None and time.monotonic() < deadline:
                model = bus.ping(i)
            bits = bus.read(i, ct.HARDWARE_ERROR_STATUS)
            bad += bool(bits)
            print(f"servo {i}: rebooted, hardware error {ct.describe_hardware_error(bits)}, "
                  f"torque off", file=out)
    out.flush()
    return 0 if not bad else 1


def emulate(mode: str = "servo", ids: Sequence[int] | None = None, *, baud: int = 1_000_000,
            time_scale: float = 1.0, wire_timing: bool = False, drop: float = 0.0,
            corrupt: float = 0.0, delay_ms: float = 0.0,
            fault_ids: Sequence[int] | None = None,
            silent: Sequence[tuple[int, float]] = (),
            hw_errors: Sequence[tuple[int, str, float]] = (), seed: int = 0,
            return_delay_time: int = 0, pose_file: str | None = None,
            transport: str = "pty", out=None, stop: threading.Event | None = None) -> int:
    """Start the bus emulator, print its port on one line, serve until Ctrl-C (or ``stop``).

    ``silent``: (id, after_s) servos that stop answering; ``hw_errors``: (id, name,
    after_s) with ``name`` one of overload, overheating, voltage, shock, encoder (several
    joined by '+'); ``pose_file``: the pose file the ``mujoco`` mode publishes the body
    pose to; ``transport``: a name in :data:`~locoadapt.hardware.transport.TRANSPORTS`.
    """
    from locoadapt.hardware.emulator import DEFAULT_IDS, EmulatorConfig, FaultConfig, serve

    hw = []
    for dxl_id, names, after in hw_errors:
        bits = 0
        for name in str(names).split("+"):
            if name not in ct.HARDWARE_ERROR_NAMES:
                raise UserError(f"hardware error {name!r}: expected one of "
                                f"{', '.join(ct.HARDWARE_ERROR_NAMES)}")
            bits |= ct.HARDWARE_ERROR_NAMES[name]
        hw.append((int(dxl_id), bits, float(after)))
    try:
        faults = FaultConfig(drop_probability=drop, corrupt_probability=corrupt,
                             delay_ms=delay_ms,
                             fault_ids=None if fault_ids is None else tuple(fault_ids),
                             silent=tuple((int(i), float(t)) for i, t in silent),
                             hardware_errors=tuple(hw), seed=seed)
        config = EmulatorConfig(mode=mode, ids=tuple(ids) if ids else DEFAULT_IDS, baud=baud,
                                time_scale=time_scale, wire_timing=wire_timing, faults=faults,
                                return_delay_time=return_delay_time, pose_file=pose_file,
                                transport=transport)
    except ValueError as err:
        raise UserError(f"emulate: {err}") from None
    return serve(config, out=out, stop=stop)
