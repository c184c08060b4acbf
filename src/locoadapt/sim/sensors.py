"""Sensor readings of a batch of simulations, as ``(n_sims, ...)`` arrays, and sensor noise.

:class:`Observation` is what one control tick of the simulation reports: the true state.
:class:`SensorNoise` makes the noisy copy a controller sees (dm_control's "corruptor"): the
recorder and every metric keep the true readings.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from locoadapt.angles import wrap_angle


@dataclass
class Observation:
    """One control tick of sensor data for ``n`` simulations (SI units, radians).

    Attributes:
        time_s: (n,) simulated time.
        joint_pos: (n, J) joint positions (rad), leg-major (see the robot spec).
        joint_vel: (n, J) joint velocities (rad/s).
        joint_torque: (n, J) net servo output torque (N m): actuator minus back-EMF damping.
        applied_command: (n, J) the joint targets (rad) the servos held during the tick that
            just ended (the controller's command, delayed by the command latency and
            clipped): the commanded position the tracking error compares with.
        roll, pitch, yaw: (n,) IMU attitude (rad); yaw is continuous (no 2 pi jumps);
            pitch > 0 is nose down (right-handed about the body y axis).
        gyro: (n, 3) IMU angular velocity in the body frame (rad/s).
        foot_contact: (n, L) bool, foot touching something (touch sensor > threshold).
        foot_speed: (n, L) foot tip speed in the world frame (m/s).
        range_m: (n,) front optic distance sensor reading (m); -1 means nothing in range.
        obstacle: (n,) bool, the binary obstacle signal (range below the threshold).
        body_pos: (n, 3) base position (m) -- for metrics and path following.
        body_vel: (n, 3) base linear velocity in the world frame (m/s) -- metrics only.
        foot_speed_horizontal: (n, L) foot tip speed along the ground (m/s), or None
            where the plant has no feet to measure -- metrics only.
        motor_current_a: (n, J) the servo motors' winding current (A), or None -- the
            simulated motor's own (per-servo variation and motor performance included).
        motor_back_emf_v: (n, J) the motors' back-EMF (V), or None (as the current).
        top_range_m: (n,) the forward-up rangefinder over the nose (m; -1: nothing in
            range), or None where the robot has no such sensor (the low module's cue).
    """

    time_s: np.ndarray
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    joint_torque: np.ndarray
    applied_command: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    gyro: np.ndarray
    foot_contact: np.ndarray
    foot_speed: np.ndarray
    range_m: np.ndarray
    obstacle: np.ndarray
    body_pos: np.ndarray
    body_vel: np.ndarray
    foot_speed_horizontal: np.ndarray | None = None
    motor_current_a: np.ndarray | None = None
    motor_back_emf_v: np.ndarray | None = None
    top_range_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        # C order whatever the source's layout (MuJoCo's batch arrays sliced by column
        # come out in Fortran order): a reduction over a row's joints or legs then runs in
        # the same order for any batch size.
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray) and not v.flags.c_contiguous:
                setattr(self, f.name, np.ascontiguousarray(v))


@dataclass(frozen=True)
class SensorNoise:
    """Gaussian noise on what the controller reads, per tick.

    Attributes:
        yaw_std_rad: IMU heading noise (rad).
        joint_pos_std_rad: joint encoder read-out noise (rad).
    """

    yaw_std_rad: float = 0.0
    joint_pos_std_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ("yaw_std_rad", "joint_pos_std_rad"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"SensorNoise.{name}: expected a finite std >= 0, got {v}")

    @property
    def is_zero(self) -> bool:
        return self.yaw_std_rad == 0 and self.joint_pos_std_rad == 0

    def corrupt(self, obs: Observation, rng: np.random.Generator) -> Observation:
        """The noisy copy of ``obs`` the controller sees (``obs`` is not changed). Draws the
        heading noise, then the joint noise, from ``rng``; no draw at all when both stds
        are zero (then ``obs`` itself is returned)."""
        if self.is_zero:
            return obs
        changes = {}
        if self.yaw_std_rad > 0:
            changes["yaw"] = obs.yaw + rng.normal(0.0, self.yaw_std_rad, obs.yaw.shape)
        if self.joint_pos_std_rad > 0:
            changes["joint_pos"] = obs.joint_pos + rng.normal(
                0.0, self.joint_pos_std_rad, obs.joint_pos.shape)
        return replace(obs, **changes)


def quat_to_rpy(quat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll, pitch, yaw (rad, ZYX Tait-Bryan) of (n, 4) unit quaternions (w, x, y, z)."""
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


class YawUnwrapper:
    """Continuous yaw: accumulates wrapped increments so the yaw never jumps by 2 pi."""

    def __init__(self, n_sims: int):
        self._prev = np.zeros(n_sims)
        self._cont = np.zeros(n_sims)

    def reset(self, yaw: np.ndarray) -> None:
        self._prev = np.array(yaw, dtype=float)
        self._cont = np.array(yaw, dtype=float)

    def __call__(self, yaw: np.ndarray) -> np.ndarray:
        self._cont = self._cont + wrap_angle(yaw - self._prev)
        self._prev = np.array(yaw, dtype=float)
        return self._cont.copy()


def obstacle_signal(range_m: np.ndarray, threshold_m: float) -> np.ndarray:
    """Binary obstacle signal of the front distance sensor: something nearer than the
    threshold (a miss, reported as -1, is no obstacle)."""
    return (range_m >= 0) & (range_m < threshold_m)
