"""Sensor readings of a batch of simulations, as ``(n_sims, ...)`` arrays.

:class:`Observation` is what the controller and the recorder see each control tick.
Everything is read from MuJoCo arrays bound by :class:`locoadapt.sim.simulation.BatchSimulation`;
this module only turns those raw arrays into physical quantities.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Observation:
    """One control tick of sensor data for ``n`` simulations (SI units, radians).

    Attributes:
        time_s: (n,) simulated time.
        joint_pos: (n, 18) joint positions (rad), leg-major (see robots.morf.constants).
        joint_vel: (n, 18) joint velocities (rad/s).
        joint_torque: (n, 18) net servo output torque (N m): actuator minus back-EMF damping.
        roll, pitch, yaw: (n,) IMU attitude (rad); yaw is continuous (no 2 pi jumps);
            pitch > 0 is nose down (right-handed about the body y axis).
        gyro: (n, 3) IMU angular velocity in the body frame (rad/s).
        foot_contact: (n, 6) bool, foot touching something (touch sensor > threshold).
        foot_speed: (n, 6) foot tip speed in the world frame (m/s).
        range_m: (n,) front optic distance sensor reading (m); -1 means nothing in range.
        obstacle: (n,) bool, the binary obstacle signal (range below the threshold).
        body_pos: (n, 3) base position (m) -- for metrics only, not for the controller.
        body_vel: (n, 3) base linear velocity in the world frame (m/s) -- metrics only.
    """

    time_s: np.ndarray
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    joint_torque: np.ndarray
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


def quat_to_rpy(quat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll, pitch, yaw (rad, ZYX Tait-Bryan) of (n, 4) unit quaternions (w, x, y, z)."""
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles (rad) to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


class YawUnwrapper:
    """Continuous yaw: accumulates wrapped increments so the yaw never jumps by 2 pi."""

    def __init__(self, n_sims: int):
        self._prev = np.zeros(n_sims)
        self._cont = np.zeros(n_sims)
        self._started = False

    def reset(self, yaw: np.ndarray) -> None:
        self._prev = np.array(yaw, dtype=float)
        self._cont = np.array(yaw, dtype=float)
        self._started = True

    def __call__(self, yaw: np.ndarray) -> np.ndarray:
        if not self._started:
            self.reset(yaw)
        self._cont = self._cont + wrap_angle(yaw - self._prev)
        self._prev = np.array(yaw, dtype=float)
        return self._cont.copy()


def obstacle_signal(range_m: np.ndarray, threshold_m: float) -> np.ndarray:
    """Binary obstacle signal of the front distance sensor: something nearer than the
    threshold (a miss, reported as -1, is no obstacle)."""
    return (range_m >= 0) & (range_m < threshold_m)
