"""What keeps the real MORF in one piece: the joint speed limit, the rest pose, the bus
watchdog setting, and the hardware-fault exit status.

Every joint command a hardware plant sends (the start ramp, the gait, the sit-down) passes
through :class:`RateLimiter`: from one tick to the next no joint target moves by more than
``MAX_JOINT_SPEED_RADPS / control_rate_hz`` (4.8 rad/s, the XM430-W350's no-load speed at
12 V: a servo cannot follow a faster command anyway, it would only slam into its current
limit). At 60 Hz that is 0.08 rad per tick. The gait of the shipped weights needs 1.7 rad/s
at 0.3 Hz and 3.2 rad/s at 0.6 Hz (measured: finite differences of the commands), so the
limit shapes only the start and frequencies above about 0.9 Hz.

The rest pose (:data:`REST_POSE_RAD`) puts the belly on the ground: CF raised to 1.3 rad,
the tibia folded to -2.0 rad, so that each foot (the tibia 0.128 m long at 0.7 rad below
the horizontal, from a femur end 0.067 m above the CF axis) ends about 1.5 cm above the
CF axis, well above the bottom of the body box (4 cm below it): the legs cannot hold the
body up, whatever the feet's friction. (A first choice, CF 0.9 / FT -1.6, left the feet
2 mm above the belly on paper; after walking, the feet's friction held the body 1.2 cm
above the ground, measured in the MuJoCo emulator.) Sitting down is a rate-limited ramp
to it; torque goes off only after the body has had :data:`SIT_SETTLE_S` to land.
"""

from __future__ import annotations

import numpy as np

from locoadapt.hardware import _robot

MAX_JOINT_SPEED_RADPS = _robot.ServoFigures().no_load_speed_radps
"""Fastest any joint command may move (rad/s): the XM430-W350's no-load speed, 4.8 rad/s."""

REST_JOINT_RAD: dict[str, float] = {"tc": 0.0, "cf": 1.3, "ft": -2.0}
"""Rest pose per joint type (rad): body on the ground, feet just off it."""

REST_POSE_RAD: np.ndarray = np.array([REST_JOINT_RAD[t] for t in _robot.JOINT_TYPES])
"""(18,) rest pose, leg-major."""

SIT_S = 2.0
"""Least duration of the sit-down ramp (s); longer where the rate limit needs it."""
SIT_SETTLE_S = 0.5
"""Time holding the rest pose before torque off (s), for the body to land."""

WATCHDOG_UNIT_S = 0.020
"""Bus Watchdog(98) unit: 20 ms (e-manual)."""
WATCHDOG_S = 0.24
"""Bus Watchdog set at start: 240 ms (12 units of 20 ms, 14 ticks at 60 Hz). A servo that hears no
instruction packet for that long stops where it is (e-manual: Goal values become
read-only, Bus Watchdog reads -1) until the watchdog is cleared (the next run does).
100 ms tripped in an ordinary 30 s run on the 2-core development machine under a load of
about 12 (the loop stalled once for longer)."""

HARDWARE_FAULT_EXIT = 3
"""Exit status of a command that a hardware fault ended (a servo error, a lost bus or
adapter); torque is off. 2 stays bad input, 1 a run that failed."""


def watchdog_units(seconds: float) -> int:
    """Bus Watchdog(98) value for ``seconds`` (1..127 units of 20 ms)."""
    units = round(seconds / WATCHDOG_UNIT_S)
    if not 1 <= units <= 127:
        raise ValueError(f"bus watchdog {seconds:g} s: expected 0.02 to 2.54 s")
    return units


class RateLimiter:
    """Limit how far each joint's command moves per tick.

    ``limit(command)`` returns the command moved at most ``max_step_rad`` per joint from
    the previous output (the first call's reference is :meth:`reset`'s pose) and counts the
    limited joint-ticks (``total_limited``).
    """

    def __init__(self, control_rate_hz: float,
                 max_speed_radps: float = MAX_JOINT_SPEED_RADPS) -> None:
        if not control_rate_hz > 0 or not max_speed_radps > 0:
            raise ValueError("control_rate_hz and max_speed_radps must be > 0")
        self.max_speed_radps = float(max_speed_radps)
        self.max_step_rad = self.max_speed_radps / float(control_rate_hz)
        self.previous: np.ndarray | None = None
        self.total_limited = 0

    def reset(self, pose_rad: np.ndarray) -> None:
        """The pose the next command starts from (the present joint positions)."""
        self.previous = np.asarray(pose_rad, dtype=float).reshape(-1).copy()

    def limit(self, command_rad: np.ndarray) -> np.ndarray:
        cmd = np.asarray(command_rad, dtype=float)
        shape = cmd.shape
        cmd = cmd.reshape(-1)
        if self.previous is None:
            self.previous = cmd.copy()
            return cmd.reshape(shape)
        step = np.clip(cmd - self.previous, -self.max_step_rad, self.max_step_rad)
        out = self.previous + step
        self.total_limited += int(np.count_nonzero(np.abs(out - cmd) > 1e-12))
        self.previous = out.copy()
        return out.reshape(shape)

    def ticks_to(self, start_rad: np.ndarray, target_rad: np.ndarray,
                 at_least_s: float) -> int:
        """Ticks of a straight ramp from ``start_rad`` to ``target_rad`` that takes at least
        ``at_least_s`` and moves no joint faster than the limit."""
        rate = self.max_speed_radps / self.max_step_rad
        dist = float(np.max(np.abs(np.asarray(target_rad) - np.asarray(start_rad))))
        return max(1, round(at_least_s * rate), int(np.ceil(dist / self.max_step_rad - 1e-9)))


class HardwareFault(Exception):
    """The robot's hardware failed (a servo's hardware error, a bus that stopped answering,
    a lost adapter); torque has been turned off. One-line message naming the servo and the
    error; the command line exits with :data:`HARDWARE_FAULT_EXIT`. Not bad input."""
