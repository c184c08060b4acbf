"""DynamixelPlant through the real SDK against the emulator: normal ticks, limit clipping,
connect-time errors (nothing moves), every injected fault's reaction and message, and
torque off on close, Ctrl-C, signals and exceptions."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("dynamixel_sdk")

TEST_LATENCY_MS = 2.0
"""The SDK's latency figure in tests: a lost reply costs about 6 ms (ping) to 10 ms (sync
read of 18 servos) instead of about 38 ms, so one retry still starts within 75 % of a
60 Hz tick, with some margin for a loaded machine. The buses here are sockets
(tests/hardware/conftest.py ``TEST_TRANSPORT``): on a pty a stall of the kernel's worker
thread outlasted such a timeout on a loaded machine."""
from locoadapt.errors import UserError  # noqa: E402
from locoadapt.hardware import _robot  # noqa: E402
from locoadapt.hardware import control_table as ct  # noqa: E402
from locoadapt.hardware.calibration import Calibration  # noqa: E402
from locoadapt.hardware.dynamixel import BusFault, DynamixelConfig, DynamixelPlant  # noqa: E402
from locoadapt.hardware.pacing import Pacer  # noqa: E402
from locoadapt.hardware.plant import SAFE_HOLD, SAFE_OK  # noqa: E402

STAND = _robot.STANDING_POSE_RAD


def make_plant(emu, messages=None, calibration=None, **kw) -> DynamixelPlant:
    """A plant on ``emu``. The fault tests check the reactions, not real-time performance:
    their ticks are not paced, and a 20 Hz tick budget leaves room for the documented
    retries even on a loaded machine."""
    kw.setdefault("latency_timer_ms", TEST_LATENCY_MS)
    kw.setdefault("control_rate_hz", 20.0)
    kw.setdefault("torque_off_timeout_s", 0.3)  # 6 ticks at 20 Hz
    kw.setdefault("watchdog_s", 1.0)  # the watchdog's own tests set it; a loaded machine
    #                                   may stall an unpaced loop for 0.1 s
    log = messages.append if messages is not None else (lambda line: None)
    return DynamixelPlant(DynamixelConfig(emu.port, **kw), calibration=calibration, log=log)


def all_torque_off(emu) -> bool:
    return not any(emu.torque_enabled().values())


def test_reset_step_close(emulator, stall_ticks):
    # the loop's timing (no failed read at 60 Hz) is benchmarks/bench_bus.py's; here a
    # stall of the pseudo-terminal (tests/conftest.py BUS_STALL_S) must not hold the plant
    plant = make_plant(emulator, control_rate_hz=60.0, max_failed_ticks=stall_ticks(60))
    with plant:
        obs = plant.reset()
        assert all(emulator.torque_enabled().values())
        assert obs.joint_pos.shape == obs.joint_vel.shape == obs.joint_torque.shape == (1, 18)
        assert np.allclose(obs.joint_pos, STAND, atol=ct.RAD_PER_COUNT)
        pacer = Pacer(60.0)
        pacer.start()
        peak_vel = peak_tau = 0.0
        fresh = 0
        for k in range(30):  # 0.5 s in real time
            pacer.wait()
            obs = plant.step((STAND + 0.1 * np.sin(k / 10))[None])
            peak_vel = max(peak_vel, np.abs(obs.joint_vel).max())
            peak_tau = max(peak_tau, np.abs(obs.joint_torque).max())
            fresh += not obs.status.stale
        s = obs.status
        assert s.safe_state == SAFE_OK and fresh == 30 - s.total_failed_ticks
        assert fresh >= 30 - stall_ticks(60)
        assert obs.time_s[0] == pytest.approx(30 / 60)
        assert obs.timing.cycle_s > 0 and obs.timing.read_s > 0
        assert peak_vel > 0.1  # moving
        assert peak_tau > 0.05  # current -> torque
    assert all_torque_off(emulator) and not plant.connected


def test_commands_outside_the_limits_are_clipped_never_sent(emulator):
    with make_plant(emulator) as plant:
        plant.reset()
        cmd = STAND.copy()
        cmd[0] = 5.0  # lf_tc far beyond its upper limit
        cmd[17] = -9.0  # rh_ft far below its lower limit
        obs = plant.step(cmd[None])
        assert obs.status.clipped[0] and obs.status.clipped[17]
        assert obs.status.clipped.sum() == 2 and obs.status.total_clipped == 2
        plant.step(cmd[None])
        goals = emulator.goal_counts()
        cal = Calibration.default()
        assert goals[1] == cal.joint_to_counts(_robot.JOINT_UPPER_RAD)[0]
        assert goals[18] == cal.joint_to_counts(_robot.JOINT_LOWER_RAD)[17]
        assert plant.limiter.total_clipped == 4


def _connect_error(emu, calibration=None, error=UserError, **kw) -> str:
    before = emu.goal_counts()
    plant = make_plant(emu, calibration=calibration, **kw)
    with pytest.raises(error) as info:
        plant.reset()
    msg = str(info.value)
    assert "\n" not in msg
    assert all_torque_off(emu), "torque must never be enabled"
    assert emu.goal_counts() == before, "no goal position may be sent"
    assert emu.stats.by_instruction[0x83] == 0  # no sync write at all
    return msg


def test_bad_port():
    cfg = DynamixelConfig("/dev/does-not-exist-ttyUSB9")
    with pytest.raises(UserError, match="cannot open serial port /dev/does-not-exist"):
        DynamixelPlant(cfg).reset()


@pytest.mark.parametrize("baud, words", [(12345, "not an XM430-W350 baud rate"),
                                          (4_500_000, "cannot set it")])
def test_bad_baud(emulator, baud, words):
    with pytest.raises(UserError, match=words):
        make_plant(emulator, baud=baud).reset()


def test_missing_servo(make_emulator):
    msg = _connect_error(make_emulator(ids=tuple(range(1, 18))))
    assert "1 of 18 servos do not answer" in msg and "18 (rh_ft)" in msg


def test_wrong_model(make_emulator):
    msg = _connect_error(make_emulator(model_number=1060))
    assert msg.startswith("servo 1 (lf_tc) is model 1060 (XL430-W250), expected 1020")


def test_calibration_with_an_id_not_on_the_bus(emulator):
    d = Calibration.default().to_dict()
    d["joints"]["lm_cf"]["id"] = 42
    msg = _connect_error(emulator, calibration=Calibration.from_dict(d))
    assert "42 (lm_cf)" in msg and "calibration" in msg


def test_calibration_that_does_not_match_the_robot(emulator):
    d = Calibration.default().to_dict()
    d["joints"]["lf_ft"]["direction"] = -1  # the knee would read +1.75 rad
    msg = _connect_error(emulator, calibration=Calibration.from_dict(d))
    assert msg.startswith("servo 3 (lf_ft) reads +1.75 rad, outside the joint limits")
    assert "calibration does not match" in msg


def test_servo_in_the_wrong_operating_mode(emulator, raw_sdk_timeouts):
    import dynamixel_sdk as sdk

    port = sdk.PortHandler(emulator.port)
    port.openPort()
    results = []
    for _ in range(5):          # a one-off write without the plant's retries: retried here
        results.append(sdk.PacketHandler(2.0).write1ByteTxRx(port, 7,
                                                             ct.OPERATING_MODE.address, 1)[0])
        if results[-1] == sdk.COMM_SUCCESS:
            break
    port.closePort()
    assert results[-1] == sdk.COMM_SUCCESS, results
    msg = _connect_error(emulator)
    assert msg.startswith("preflight check operating_mode failed: servo 7 (lh_tc): "
                          "operating_mode is 1 (velocity), expected 3 (position control)")
    assert "--fix" in msg


def test_hardware_error_at_connect_is_a_fault_naming_the_reboot(emulator):
    emulator.inject_hardware_error(10, ct.HardwareError.OVERHEATING)
    msg = _connect_error(emulator, error=BusFault)
    assert msg.startswith("servo 10 (rf_tc) reports hardware error 0x04 (overheating)")
    assert f"locoadapt servo reboot --port {emulator.port} --ids 10" in msg
    assert not isinstance(BusFault("x"), UserError)   # a fault, not bad input


# --- faults during operation -----------------------------------------------------------
def _run(plant, ticks, cmd=STAND):
    obs = None
    for _ in range(ticks):
        obs = plant.step(cmd[None])
    return obs


@pytest.mark.parametrize("inject", ["drop", "corrupt"])
def test_one_lost_reply_is_retried_within_the_tick(emulator, inject):
    messages = []
    with make_plant(emulator, messages) as plant:
        plant.reset()
        _run(plant, 3)
        (emulator.drop_next if inject == "drop" else emulator.corrupt_next)(1, ids=[5])
        obs = plant.step(STAND[None])
        assert obs.status.retries == 1 and not obs.status.stale
        assert obs.status.safe_state == SAFE_OK
        obs = _run(plant, 5)
        assert obs.status.total_retries == 1 and obs.status.total_failed_ticks == 0
    assert messages == [] and all_torque_off(emulator)


def test_a_servo_that_stops_answering(emulator):
    messages = []
    plant = make_plant(emulator, messages)
    with pytest.raises(BusFault) as info:
        with plant:
            plant.reset()
            _run(plant, 5)
            held = emulator.goal_counts()
            emulator.set_silent(9)
            obs = plant.step(STAND[None])
            assert obs.status.stale and obs.status.failed_ids == (9,)
            assert obs.status.retries == plant.config.max_retries  # all retries used
            obs = plant.step(STAND[None])
            assert obs.status.safe_state == SAFE_OK and obs.status.failed_ticks == 2
            obs = plant.step((STAND + 0.2)[None])  # third failed tick: safe state
            assert obs.status.safe_state == SAFE_HOLD
            plant.step((STAND + 0.3)[None])  # from the next tick on, targets are ignored
            assert emulator.goal_counts() == held, "hold re-sends the last good targets"
            for _ in range(10):
                plant.step((STAND + 0.3)[None])  # ignored while holding
                assert emulator.goal_counts() == held
    # the first culprit is named; a stalled pseudo-terminal (tests/conftest.py BUS_STALL_S)
    # may add "(then also servo N)" for another servo late in the same streak
    assert messages[0].startswith("locoadapt: servo 9 (lh_ft): no status packet (timeout) "
                                  "for 3 consecutive ticks")
    assert messages[0].endswith(": holding the last good targets")
    assert str(info.value).startswith("servo 9 (lh_ft): no status packet (timeout) for 3 "
                                      "consecutive ticks; still in the safe state 0.3 s later: "
                                      "torque turned off")
    assert any("torque off not confirmed by servo 9 (lh_ft)" in m for m in messages)
    assert all_torque_off(emulator)  # the silent servo still heard the broadcast


def test_slow_replies(emulator):
    messages = []
    plant = make_plant(emulator, messages)
    with pytest.raises(BusFault, match=r"^servo 4 \(lm_tc\)"):
        with plant:
            plant.reset()
            emulator.set_delay(2.0, ids=[4])  # late, but within the packet timeout
            obs = _run(plant, 5)
            assert obs.status.safe_state == SAFE_OK and obs.status.total_failed_ticks == 0
            assert obs.timing.read_s >= 0.002
            emulator.set_delay(30.0, ids=[4])  # beyond the ~8 ms timeout: lost
            _run(plant, 20)
    assert "servo 4 (lm_tc): no status packet (timeout) for 3 consecutive ticks" in messages[0]
    assert all_torque_off(emulator)


@pytest.mark.parametrize("error, shut_down", [("overload", True), ("overheating", True),
                                               ("voltage", False)])
def test_hardware_error_bit(emulator, error, shut_down):
    messages = []
    plant = make_plant(emulator, messages)
    bits = ct.HARDWARE_ERROR_NAMES[error]
    with pytest.raises(BusFault):
        with plant:
            plant.reset()
            _run(plant, 3)
            emulator.inject_hardware_error(6, bits)
            obs = plant.step(STAND[None])
            assert obs.status.safe_state == SAFE_HOLD
            assert obs.status.hardware_errors == {6: int(bits)}
            assert emulator.torque_enabled()[6] is (not shut_down)
            _run(plant, 10)
    expected = (f"locoadapt: servo 6 (lm_ft) reports hardware error 0x{int(bits):02X} ({error})"
                + (" and has shut down (torque off)" if shut_down else "")
                + ": holding the last good targets")
    assert messages[0] == expected
    assert all_torque_off(emulator)


def test_random_drops_are_absorbed_by_retries(make_emulator):
    from locoadapt.hardware.emulator import FaultConfig

    emu = make_emulator(faults=FaultConfig(drop_probability=0.2, fault_ids=(3,), seed=1))
    with make_plant(emu) as plant:
        plant.reset()
        obs = _run(plant, 60)
        assert obs.status.total_retries > 0
        assert obs.status.safe_state == SAFE_OK
    assert emu.stats.dropped > 0 and all_torque_off(emu)


def test_fast_sync_read_mode(emulator):
    messages = []
    plant = make_plant(emulator, messages, read_mode="fast", hardware_error_check_ticks=1)
    with pytest.raises(BusFault):
        with plant:
            plant.reset()
            obs = _run(plant, 10, STAND + 0.05)
            assert obs.status.safe_state == SAFE_OK
            assert emulator.stats.by_instruction[0x8A] >= 10
            emulator.drop_next(1, ids=[11])
            assert plant.step(STAND[None]).status.retries == 1
            emulator.inject_hardware_error(2, ct.HardwareError.OVERLOAD)
            _run(plant, 3)
            assert plant.safe_state == SAFE_HOLD
            _run(plant, 10)
    assert messages[0].startswith("locoadapt: servo 2 (lf_cf) reports hardware error 0x20")
    assert all_torque_off(emulator)


# --- torque off on every way out --------------------------------------------------------
def test_ctrl_c_turns_torque_off(emulator):
    with pytest.raises(KeyboardInterrupt):
        with make_plant(emulator) as plant:
            plant.reset()
            _run(plant, 5)
            assert all(emulator.torque_enabled().values())
            raise KeyboardInterrupt
    assert all_torque_off(emulator)


def test_an_exception_inside_step_turns_torque_off(emulator):
    plant = make_plant(emulator)
    plant.reset()
    with pytest.raises(ValueError, match="shape"):
        plant.step(np.zeros(5))
    assert all_torque_off(emulator) and not plant.connected
    with pytest.raises(UserError, match="before reset"):
        plant.step(STAND[None])


_LOOP_SCRIPT = textwrap.dedent("""
    import json, sys
    import numpy as np
    from locoadapt.hardware import _robot
    from locoadapt.hardware.dynamixel import DynamixelConfig, DynamixelPlant
    from locoadapt.hardware.emulator import BusEmulator
    from locoadapt.hardware.pacing import Pacer

    with BusEmulator() as emu:
        # the SDK's default 16 ms latency figure and up to 30 s of connect retries:
        # generous on a loaded machine (this test is about signals, not timing)
        plant = DynamixelPlant(DynamixelConfig(emu.port, watchdog_s=1.0,
                                               connect_retry_s=30.0))
        try:
            with plant:
                plant.reset()
                pacer = Pacer(60.0)
                pacer.start()
                while True:
                    pacer.wait()
                    plant.step(_robot.STANDING_POSE_RAD[None])
                    if plant.tick == 5:
                        print("running", flush=True)
        except KeyboardInterrupt:
            print(json.dumps({"torque_on": any(emu.torque_enabled().values()),
                              "ticks": plant.tick}), flush=True)
            sys.exit(130)
""")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signals_turn_torque_off(sig, lines):
    """Event-driven: waits for the loop's "running" line, then for its JSON line after the
    signal; the timeouts are failsafes (idle: about 2 s to start, 0.1 s to stop)."""
    proc = subprocess.Popen([sys.executable, "-c", _LOOP_SCRIPT], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    err = lines(proc.stderr)
    out = lines(proc.stdout, err)
    try:
        out.wait(lambda line: line == "running", 300, "the loop's 'running' line")
        proc.send_signal(sig)
        result = json.loads(out.wait(lambda line: line.startswith("{"), 300,
                                     f"the JSON line after signal {sig}"))
        proc.wait(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err.lines
    assert result["torque_on"] is False and result["ticks"] > 0


def test_move_to_ramps_to_the_target(emulator):
    with make_plant(emulator, control_rate_hz=120.0) as plant:
        plant.reset()
        target = STAND + 0.1
        obs = plant.move_to(target, 0.25, pacer=Pacer(120.0))
        assert obs.status.safe_state == SAFE_OK and obs.time_s[0] == pytest.approx(30 / 120)
        goals = emulator.goal_counts()
        counts = Calibration.default().joint_to_counts(target)
        assert [goals[i] for i in range(1, 19)] == list(counts)
        assert np.all(obs.joint_pos[0] > STAND)  # on its way
