"""10 s of robot time (a sine per joint) through the SDK + servo-model emulator tracks the
same joint trajectories as the servo model driven directly; MuJoCo mode: the simulated
robot's joints follow the commands through the bus."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("dynamixel_sdk")

from locoadapt.hardware import _robot  # noqa: E402
from locoadapt.hardware.compare import bus_vs_direct, sine_commands  # noqa: E402
from locoadapt.hardware.dynamixel import DynamixelConfig, DynamixelPlant  # noqa: E402
from locoadapt.hardware.pacing import Pacer  # noqa: E402

TEST_LATENCY_MS = 2.0
"""The SDK's latency figure in tests: a lost reply costs about 6 ms (ping) to 10 ms (sync
read of 18 servos) instead of about 38 ms, so one retry still starts within 75 % of a
60 Hz tick, with some margin for a loaded machine."""


def test_bus_tracks_the_directly_driven_servo_model(record_property):
    # 10 s of robot time in 2.5 s: emulator clock and pacer both 4x real time
    r = bus_vs_direct(seconds=10.0, time_scale=4.0, latency_timer_ms=TEST_LATENCY_MS)
    for key, value in r.summary().items():
        record_property(key, value)
    print("bus vs direct:", r.summary())
    assert r.ticks == 600 and r.total_failed_ticks <= 6  # a loaded machine may lose one
    assert r.motion_range_rad > 0.3  # every joint really moved
    # the bus adds quantisation (1.5 mrad) and timing jitter (x4 here), nothing systematic
    assert r.mean_diff_rad < 0.01
    assert r.p99_diff_rad < 0.06
    assert r.max_diff_rad < 0.5


def test_sine_pattern_stays_inside_the_limits():
    cmds = sine_commands(600)
    assert np.allclose(cmds[0], _robot.STANDING_POSE_RAD)
    assert np.all(cmds >= _robot.JOINT_LOWER_RAD) and np.all(cmds <= _robot.JOINT_UPPER_RAD)
    assert np.abs(np.diff(cmds, axis=0)).max() * 60 < 3.0  # rad/s


def test_mujoco_mode_joints_follow_the_commands(make_emulator):
    time_scale = 2.0  # 3 s of simulated robot in 1.5 s
    rate = _robot.CONTROL_RATE_HZ * time_scale
    emu = make_emulator(mode="mujoco", time_scale=time_scale)
    n = 180
    t = np.arange(n) / _robot.CONTROL_RATE_HZ
    cmd = np.tile(_robot.STANDING_POSE_RAD, (n, 1))
    tc = np.array([j == "tc" for j in _robot.JOINT_TYPES])
    ft = np.array([j == "ft" for j in _robot.JOINT_TYPES])
    cmd[:, tc] += 0.2 * np.sin(2 * np.pi * t)[:, None]
    cmd[:, ft] += 0.15 * np.sin(2 * np.pi * t)[:, None]
    meas = np.empty_like(cmd)
    plant = DynamixelPlant(DynamixelConfig(emu.port, control_rate_hz=rate,
                                           latency_timer_ms=TEST_LATENCY_MS,
                                           watchdog_s=1.0))  # emulated s; robust to load
    with plant:
        obs = plant.reset()
        assert np.allclose(obs.joint_pos, _robot.STANDING_POSE_RAD, atol=0.01)
        pacer = Pacer(rate)
        pacer.start()
        for k in range(n):
            pacer.wait()
            meas[k] = plant.step(cmd[k][None]).joint_pos[0]
    log = emu.body_log()
    assert log.shape[1] == 4 and np.all(np.diff(log[:, 0]) > 0)
    assert log[-1, 0] > 2.0  # the simulation ran (released from the hold weld at 1 s)
    assert log[:, 3].min() > 0.05  # the body stayed up
    # after the release: the joints follow the commands with a few ticks of servo lag
    half = n // 2
    errors = [np.abs(meas[half + d:] - cmd[half:n - d]).mean() for d in range(8)]
    assert min(errors) < 0.06
    assert np.corrcoef(meas[half:, 0], cmd[half:, 0])[0, 1] > 0.8
    assert not any(emu.torque_enabled().values())
