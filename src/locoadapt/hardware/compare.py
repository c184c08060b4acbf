"""Bus versus direct: the same commands through the SDK + emulator and through the servo
model driven directly, compared joint by joint.

:func:`bus_vs_direct` runs a hand-made sine pattern per joint (:func:`sine_commands`) for
``seconds`` of robot time through :class:`~locoadapt.hardware.dynamixel.DynamixelPlant`
talking to a ``servo``-mode :class:`~locoadapt.hardware.emulator.BusEmulator` (paced in
real time, optionally ``time_scale`` times faster), then through
:class:`~locoadapt.hardware.servo_model.ServoModelPlant`, and returns the differences of the
joint trajectories. What remains is what the bus adds: position quantisation (4096
counts/rev, about 1.5 mrad), the time the read takes after the write, and the loop's
timing jitter (scaled by ``time_scale``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from locoadapt.hardware import _robot

AMPLITUDE_RAD = {"tc": 0.20, "cf": 0.20, "ft": 0.30}
"""Sine amplitude per joint type (rad); the pattern spans up to twice this around the
standing pose, inside the joint limits (TC: +-25 deg on the front and hind legs)."""


def sine_commands(n_ticks: int, control_rate_hz: float = _robot.CONTROL_RATE_HZ,
                  base_frequency_hz: float = 0.5, frequency_step_hz: float = 0.05,
                  ) -> np.ndarray:
    """(n_ticks, 18) joint targets: the standing pose plus one sine per joint.

    Joint ``j`` plays ``A_type (sin(2 pi f_j t + phi_j) - sin(phi_j))`` with
    ``f_j = base + j x step`` (0.5 .. 1.35 Hz) and ``phi_j = 0.7 j``; it starts exactly at
    the standing pose, peak speeds stay near 2.5 rad/s, half the servo's no-load speed.
    """
    t = np.arange(n_ticks)[:, None] / control_rate_hz
    j = np.arange(_robot.N_JOINTS)[None, :]
    amp = np.array([AMPLITUDE_RAD[k] for k in _robot.JOINT_TYPES])[None, :]
    freq = base_frequency_hz + frequency_step_hz * j
    phase = 0.7 * j
    return _robot.STANDING_POSE_RAD[None, :] + amp * (
        np.sin(2 * math.pi * freq * t + phase) - np.sin(phase))


@dataclass(frozen=True)
class BusVsDirect:
    """Result of :func:`bus_vs_direct` (rad unless noted)."""

    ticks: int
    robot_seconds: float
    time_scale: float
    read_mode: str
    emulator: str
    max_diff_rad: float
    p99_diff_rad: float
    mean_diff_rad: float
    rms_diff_rad: float
    max_diff_per_joint_rad: np.ndarray
    motion_range_rad: float
    """Smallest peak-to-peak range of a joint's trajectory (the comparison is not trivial)."""
    bus_cycle_median_ms: float
    bus_cycle_p99_ms: float
    pacing: dict
    total_retries: int
    total_failed_ticks: int
    bus_joint_pos: np.ndarray
    direct_joint_pos: np.ndarray

    def summary(self) -> dict:
        return {"ticks": self.ticks, "robot_s": self.robot_seconds,
                "time_scale": self.time_scale, "read_mode": self.read_mode,
                "emulator": self.emulator,
                "max_diff_mrad": self.max_diff_rad * 1e3,
                "p99_diff_mrad": self.p99_diff_rad * 1e3,
                "mean_diff_mrad": self.mean_diff_rad * 1e3,
                "rms_diff_mrad": self.rms_diff_rad * 1e3,
                "bus_cycle_median_ms": self.bus_cycle_median_ms,
                "bus_cycle_p99_ms": self.bus_cycle_p99_ms,
                "lateness_p99_ms": self.pacing["lateness_p99_ms"],
                "misses": self.pacing["misses"], "retries": self.total_retries}


def bus_vs_direct(seconds: float = 10.0, time_scale: float = 1.0,
                  control_rate_hz: float = _robot.CONTROL_RATE_HZ, read_mode: str = "sync",
                  latency_timer_ms: float = 1.0, emulator: str = "thread") -> BusVsDirect:
    """Run :func:`sine_commands` through the bus and directly; compare (module docstring).

    ``emulator``: ``"thread"`` (in this process) or ``"process"`` (its own process, no
    shared interpreter lock; the servo model must then be the default one).
    """
    from locoadapt.hardware.dynamixel import DynamixelConfig, DynamixelPlant
    from locoadapt.hardware.emulator import BusEmulator, EmulatorConfig, EmulatorProcess
    from locoadapt.hardware.pacing import Pacer
    from locoadapt.hardware.servo_model import ServoModelConfig, ServoModelPlant

    n = max(1, round(seconds * control_rate_hz))
    cmds = sine_commands(n, control_rate_hz)
    servo_cfg = ServoModelConfig(control_rate_hz=control_rate_hz)
    wall_rate = control_rate_hz * time_scale
    bus = np.empty((n, _robot.N_JOINTS))
    cycles = np.empty(n)
    if emulator == "process":
        if control_rate_hz != _robot.CONTROL_RATE_HZ:
            raise ValueError("the emulator process runs the default servo model (60 Hz)")
        emu_cm = EmulatorProcess(["--mode", "servo", "--time-scale", str(time_scale)])
    else:
        emu_cm = BusEmulator(EmulatorConfig(time_scale=time_scale, servo_model=servo_cfg))
    with emu_cm as emu:
        plant = DynamixelPlant(DynamixelConfig(
            emu.port, control_rate_hz=wall_rate, read_mode=read_mode,
            latency_timer_ms=latency_timer_ms))
        with plant:
            plant.reset()
            pacer = Pacer(wall_rate)
            pacer.start()
            obs = None
            for k in range(n):
                pacer.wait()
                obs = plant.step(cmds[k][None])
                bus[k] = obs.joint_pos[0]
                cycles[k] = obs.timing.cycle_s
            pacing = pacer.stats().as_dict()
            retries, failed = obs.status.total_retries, obs.status.total_failed_ticks
    direct_plant = ServoModelPlant(servo_cfg)
    direct_plant.reset()
    direct = np.array([direct_plant.step(c[None]).joint_pos[0] for c in cmds])
    diff = np.abs(bus - direct)
    return BusVsDirect(
        p99_diff_rad=float(np.percentile(diff, 99)), emulator=emulator,
        ticks=n, robot_seconds=n / control_rate_hz, time_scale=time_scale,
        read_mode=read_mode, max_diff_rad=float(diff.max()),
        mean_diff_rad=float(diff.mean()), rms_diff_rad=float(np.sqrt((diff ** 2).mean())),
        max_diff_per_joint_rad=diff.max(axis=0),
        motion_range_rad=float(np.ptp(direct, axis=0).min()),
        bus_cycle_median_ms=float(np.median(cycles) * 1e3),
        bus_cycle_p99_ms=float(np.percentile(cycles, 99) * 1e3),
        pacing=pacing, total_retries=retries, total_failed_ticks=failed,
        bus_joint_pos=bus, direct_joint_pos=direct)
