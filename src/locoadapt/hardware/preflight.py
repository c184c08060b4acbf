"""Preflight: the servo settings the back end relies on, checked at connect, each failure a
named check with its fix.

Per servo (read through the caller's ``read(id, entry)``; the same on a real bus and on
the emulator):

``operating_mode``
    Operating Mode(11) must be 3 (position control). Fix: write 3.
``return_delay_time``
    Return Delay Time(9) must be 0 (2 us units; the factory 250 delays every reply by
    500 us, 9 ms for a sync read of 18 servos: more than half a 60 Hz tick). Fix: write 0.
``position_limits``
    Min / Max Position Limit(52 / 48) must contain the joint's range mapped through the
    calibration (the firmware refuses goals outside its limits). Fix: write the joint's
    range (in counts), so that the firmware enforces the joint limits too.
``baud_rate``
    Baud Rate(8) must be the rate the bus is driven at (always true for a servo that
    answers; kept so that the report lists it).

Fixes write the EEPROM area, which needs torque off: ``fix=True`` turns the servo's torque
off first. The hardware error status is not a preflight check: a servo with a hardware
error is a fault (``locoadapt servo reboot``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from locoadapt.hardware import control_table as ct

PREFLIGHT_CHECKS = ("operating_mode", "return_delay_time", "position_limits", "baud_rate")
"""The checks, in the order they run."""


@dataclass(frozen=True)
class Finding:
    """One failed check on one servo.

    Attributes:
        check: one of :data:`PREFLIGHT_CHECKS`.
        dxl_id: the servo.
        text: what is wrong ("return_delay_time is 250 (500 us per reply), expected 0").
        writes: the (entry, value) writes that fix it (empty: no write can).
        fixed: True once the fix was written and read back.
    """

    check: str
    dxl_id: int
    text: str
    writes: tuple[tuple[ct.Entry, int], ...] = ()
    fixed: bool = False


def joint_limit_counts(calibration, limits) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) Present Position counts of each joint's range, per joint (calibration
    order); a direction of -1 swaps the ends."""
    a = calibration.joint_to_counts(limits.lower_rad)
    b = calibration.joint_to_counts(limits.upper_rad)
    return np.minimum(a, b), np.maximum(a, b)


def run_preflight(read: Callable[[int, ct.Entry], int],
                  write: Callable[[int, ct.Entry, int], None],
                  calibration, limits, baud: int, *, fix: bool = False,
                  ids: Sequence[int] | None = None) -> list[Finding]:
    """The failed checks of every servo of ``calibration`` (or of ``ids``); with ``fix``
    each is fixed (torque off, the writes, a read back) and returned with ``fixed``."""
    low, high = joint_limit_counts(calibration, limits)
    index = {dxl_id: j for j, dxl_id in enumerate(calibration.ids)}
    findings: list[Finding] = []
    for dxl_id in (calibration.ids if ids is None else ids):
        found: list[Finding] = []
        mode = read(dxl_id, ct.OPERATING_MODE)
        if mode != ct.OperatingMode.POSITION:
            name = (ct.OperatingMode(mode).name.lower().replace("_", " ")
                    if mode in ct.OperatingMode._value2member_map_ else "unknown")
            found.append(Finding("operating_mode", dxl_id,
                                 f"operating_mode is {mode} ({name}), expected 3 (position "
                                 f"control)", ((ct.OPERATING_MODE, 3),)))
        rdt = read(dxl_id, ct.RETURN_DELAY_TIME)
        if rdt != 0:
            found.append(Finding("return_delay_time", dxl_id,
                                 f"return_delay_time is {rdt} ({2 * rdt} us per reply), "
                                 f"expected 0", ((ct.RETURN_DELAY_TIME, 0),)))
        j = index.get(dxl_id)
        if j is not None:
            lo, hi = read(dxl_id, ct.MIN_POSITION_LIMIT), read(dxl_id, ct.MAX_POSITION_LIMIT)
            want_lo, want_hi = int(low[j]), int(high[j])
            if lo > want_lo or hi < want_hi:
                found.append(Finding(
                    "position_limits", dxl_id,
                    f"position limits {lo}..{hi} do not contain the joint's range "
                    f"{want_lo}..{want_hi} (counts)",
                    ((ct.MIN_POSITION_LIMIT, want_lo), (ct.MAX_POSITION_LIMIT, want_hi))))
        value = read(dxl_id, ct.BAUD_RATE)
        if ct.BAUD_RATES.get(value) != baud:
            want = ct.BAUD_TO_VALUE.get(baud)
            found.append(Finding("baud_rate", dxl_id,
                                 f"baud_rate is {value} ({ct.BAUD_RATES.get(value, '?')} "
                                 f"bps), expected {want} ({baud} bps)"))
        if fix and found:
            write(dxl_id, ct.TORQUE_ENABLE, 0)
            fixed = []
            for f in found:
                ok = bool(f.writes)
                for entry, v in f.writes:
                    write(dxl_id, entry, v)
                    ok = ok and read(dxl_id, entry) == v
                fixed.append(Finding(f.check, f.dxl_id, f.text, f.writes, fixed=ok))
            found = fixed
        findings += found
    return findings


def format_findings(findings: Sequence[Finding], label: Callable[[int], str]) -> list[str]:
    """One line per finding: 'servo 3 (lf_ft): return_delay_time: ... [fixed]'."""
    return [f"{label(f.dxl_id)}: {f.check}: {f.text}" + (" [fixed]" if f.fixed else "")
            for f in findings]
