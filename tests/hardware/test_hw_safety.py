"""Safety on the robot path (issue 21), against the emulator through the real SDK: no jump
at the start and a per-joint command rate limit on every back end, the sit-down before
torque off (the body height in MuJoCo mode), the guardian that turns torque off after
``kill -9`` of the run, the bus watchdog when the guardian dies too, the preflight checks
and ``--fix``, the tight connect check, a fault in the ramp, the servo commands (read,
calibrate, check, reboot, scan --all-bauds), the exclusive port and the timing health
report."""

from __future__ import annotations

import csv
import io
import os
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest

pytest.importorskip("dynamixel_sdk")

from locoadapt.cli import main  # noqa: E402
from locoadapt.errors import UserError  # noqa: E402
from locoadapt.experiments.course import ControllerSpec  # noqa: E402
from locoadapt.experiments.run_robot import RunConfig, run_robot, timing_health  # noqa: E402
from locoadapt.hardware import _robot  # noqa: E402
from locoadapt.hardware import control_table as ct  # noqa: E402
from locoadapt.hardware import protocol as pr  # noqa: E402
from locoadapt.hardware.calibration import Calibration  # noqa: E402
from locoadapt.hardware.dynamixel import DynamixelConfig, DynamixelPlant, open_port  # noqa: E402
from locoadapt.hardware.guardian import MODULE as GUARDIAN_MODULE  # noqa: E402
from locoadapt.hardware.guardian import Guardian  # noqa: E402
from locoadapt.hardware.pacing import Pacer  # noqa: E402
from locoadapt.hardware.safety import (  # noqa: E402
    MAX_JOINT_SPEED_RADPS,
    REST_POSE_RAD,
    WATCHDOG_S,
)
from locoadapt.learn.weights import load_shipped  # noqa: E402

FIXED = ControllerSpec(adaptive=False, frequency_hz=0.30)
MAX_STEP = MAX_JOINT_SPEED_RADPS / _robot.CONTROL_RATE_HZ
NAMES = _robot.JOINT_NAMES


def _log(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    cmd = np.array([[float(r[f"cmd_{n}"]) for n in NAMES] for r in rows])
    pos = np.array([[float(r[f"pos_{n}"]) for n in NAMES] for r in rows])
    return rows, cmd, pos


def _check_rate(cmd, start):
    steps = np.abs(np.diff(np.vstack([start, cmd]), axis=0))
    assert steps.max() <= MAX_STEP + 1e-9, (steps.max(), MAX_STEP)


# --- no jump, rate limit, sit-down --------------------------------------------------------
def test_servo_model_run_ramps_without_a_jump_and_sits_down(tmp_path):
    out = run_robot(RunConfig(backend="servo-model", controller=FIXED, seconds=2,
                              time_scale=4, log=tmp_path / "log.csv"), load_shipped())
    rows, cmd, pos = _log(tmp_path / "log.csv")
    phases = [r["phase"] for r in rows]
    assert phases[0] == "ramp" and phases[-1] == "sit" and "walk" in phases
    # the ramp ends at the gait's first command: the first walk command moves no more
    # than the limit from the last ramp command (before: 0.60 rad in one tick)
    _check_rate(cmd, _robot.STANDING_POSE_RAD)
    k = phases.index("walk")
    assert np.abs(cmd[k] - cmd[k - 1]).max() <= MAX_STEP + 1e-9
    assert np.abs(cmd[k - 1] - _robot.STANDING_POSE_RAD).max() > 0.3   # ramped to the gait
    assert np.allclose(cmd[-1], REST_POSE_RAD) and np.abs(pos[-1] - REST_POSE_RAD).max() < 0.05
    assert out["sat_down"] is True and out["sit_ticks"] > 0 and out["ramp_ticks"] >= 120


def test_sim_backend_limits_the_command_rate(tmp_path):
    run_robot(RunConfig(backend="sim", controller=FIXED, seconds=1.6,
                        log=tmp_path / "log.csv"), load_shipped())
    _, cmd, _ = _log(tmp_path / "log.csv")
    _check_rate(cmd, _robot.STANDING_POSE_RAD)
    # the gait's first command is 0.6 rad from the standing pose: the limit binds
    assert np.abs(np.diff(cmd, axis=0)).max() == pytest.approx(MAX_STEP)


def test_bus_run_limits_every_command_and_ends_in_the_rest_pose(make_emulator, tmp_path,
                                                               stall_ticks):
    emu = make_emulator(time_scale=4.0)
    start = Calibration.default().servo_to_joint_rad(emu.servo_positions_rad())
    out = run_robot(RunConfig(backend="dynamixel", controller=FIXED, port=emu.port,
                              seconds=2, time_scale=4.0, latency_timer_ms=16,
                              watchdog_s=0.5, log=tmp_path / "log.csv",
                              max_failed_ticks=stall_ticks(60 * 4.0)), load_shipped())
    rows, cmd, pos = _log(tmp_path / "log.csv")
    _check_rate(cmd, start)
    assert out["sat_down"] is True
    # every servo went torque-off after the last sit-down command, at the rest pose
    offs = [e for e in emu.torque_log() if not e[2]]
    assert len(offs) == 18 and not any(emu.torque_enabled().values())
    assert np.abs(pos[-1] - REST_POSE_RAD).max() < 0.05
    assert np.abs(Calibration.default().servo_to_joint_rad(emu.servo_positions_rad())
                  - REST_POSE_RAD).max() < 0.05


@pytest.mark.parametrize("sit", [True, False])
def test_mujoco_body_lands_before_torque_off(make_emulator, until, sit, stall_ticks):
    """MuJoCo mode simulates torque-off (the body falls): with the sit-down the body is
    within 1 cm of its rest height when torque goes off; without it (--no-sit), it drops
    by more than that afterwards (so the check can fail)."""
    emu = make_emulator(mode="mujoco")
    run_robot(RunConfig(backend="dynamixel", controller=FIXED, port=emu.port, seconds=0.5,
                        latency_timer_ms=16, watchdog_s=1.0, sit=sit,
                        max_failed_ticks=stall_ticks(60)), load_shipped())
    off = [e for e in emu.torque_log() if not e[2]]
    assert len(off) == 18
    t_off, z_off = off[-1][0], off[-1][3]
    until(lambda: emu.body_log()[-1, 0] > t_off + 1.5, 300,
          "1.5 s of simulated time after torque off")
    log = emu.body_log()
    z_rest = log[log[:, 0] > t_off + 1.5][0, 3]
    if sit:
        assert abs(z_off - z_rest) < 0.01, (z_off, z_rest)
        assert z_rest < 0.06            # on its belly (the standing height is 0.11 m)
    else:
        assert z_off - z_rest > 0.01, (z_off, z_rest)


# --- faults --------------------------------------------------------------------------------
def test_overload_in_the_ramp_is_a_fault_and_torque_is_never_re_enabled(make_emulator,
                                                                         capsys):
    emu = make_emulator()
    injected = {}

    def inject():
        # the 25th goal write: in the 120-tick start ramp
        while emu.stats.by_instruction[0x83] < 25 and not injected.get("stop"):
            threading.Event().wait(0.002)
        injected["t"] = emu.now()
        emu.inject_hardware_error(5, ct.HardwareError.OVERLOAD)

    thread = threading.Thread(target=inject, daemon=True)
    thread.start()
    try:
        code = main(["run", "--backend", "dynamixel", "--port", emu.port, "--seconds", "5",
                     "--controller", "fixed"])
    finally:
        injected["stop"] = True
        thread.join(30)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3, err
    assert len(err) == 1 and err[0].startswith("locoadapt: hardware fault: servo 5 (lm_cf) ")
    assert "overload" in err[0] and "servo reboot" in err[0]
    assert not any(emu.torque_enabled().values())
    assert not [w for w in emu.torque_enable_writes if w[0] > injected["t"] and w[2] == 1]


def test_reboot_clears_a_hardware_error(make_emulator, capsys):
    emu = make_emulator()
    emu.inject_hardware_error(5, ct.HardwareError.OVERLOAD)
    assert main(["run", "--backend", "dynamixel", "--port", emu.port, "--seconds", "1"]) == 3
    assert "servo reboot" in capsys.readouterr().err
    assert main(["servo", "reboot", "--port", emu.port, "--ids", "5"]) == 0
    assert "servo 5: rebooted, hardware error none" in capsys.readouterr().out
    assert emu.read_entry(5, ct.HARDWARE_ERROR_STATUS) == 0


def _guardians(port: str) -> dict[int, int]:
    """PID -> parent PID of every living guardian process of ``port`` (an exited one
    that its new parent has not reaped yet, a zombie, counts as gone)."""
    found = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/cmdline", "rb") as f:
                argv = f.read().split(b"\0")
            with open(f"/proc/{name}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if GUARDIAN_MODULE.encode() in argv and port.encode() in argv and fields[0] != "Z":
            found[int(name)] = int(fields[1])
    return found


def _walking_run(emu, until, **popen):
    """A ``run --backend dynamixel`` subprocess, walking (torque on, 30 more packets);
    returns it and its guardian's PID."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "locoadapt.cli", "run", "--backend", "dynamixel", "--port",
         emu.port, "--seconds", "600", "--latency-timer-ms", "16"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, **popen)
    try:
        until(lambda: all(emu.torque_enabled().values()) or proc.poll() is not None, 300,
              "the run to turn torque on")
        n = emu.stats.packets_in
        until(lambda: emu.stats.packets_in > n + 30 or proc.poll() is not None, 300,
              "the run's ticks")
        assert proc.poll() is None, proc.communicate()[1]
        guardians = _guardians(emu.port)
        assert list(guardians.values()) == [proc.pid], guardians    # the run's child
    except BaseException:
        proc.kill()
        proc.communicate()
        raise
    return proc, next(iter(guardians))


@pytest.mark.parametrize("target", ["process", "group"])
def test_kill_9_of_the_run_the_guardian_turns_torque_off_in_the_watchdog_time(
        make_emulator, until, target):
    """SIGKILL of the run (or of its whole process group): the guardian, in a session of
    its own, turns torque off on all 18 servos within WATCHDOG_S of the run's last packet
    (before any watchdog trips), nothing turns it on again, and the guardian is gone."""
    emu = make_emulator()
    proc, guardian = _walking_run(emu, until, start_new_session=target == "group")
    try:
        if target == "group":
            os.killpg(proc.pid, signal.SIGKILL)
        else:
            proc.send_signal(signal.SIGKILL)
        _, err = proc.communicate(timeout=300)  # its stderr ends when the guardian exits
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    until(lambda: not _guardians(emu.port), 60, "the guardian to exit")
    log = list(emu.instruction_log)
    # the guardian's first packet: the broadcast Write of Torque Enable (the run never
    # sends one); every packet before it is the run's
    k = log.index(next(e for e in log if e[1:] == (0x03, 0xFE, ct.TORQUE_ENABLE.address)))
    t_last = log[k - 1][0]
    assert (0x83, 0xFE, ct.GOAL_POSITION.address) in [e[1:] for e in log[k - 4:k]]  # walking
    off = {}
    for t, dxl_id, on, _ in emu.torque_log():
        if t > t_last and not on:
            off.setdefault(dxl_id, t)
    assert sorted(off) == list(range(1, 19))
    assert max(off.values()) - t_last < WATCHDOG_S, (max(off.values()) - t_last)
    assert not emu.watchdog_trips          # torque went off before any watchdog tripped
    assert not [w for w in emu.torque_enable_writes if w[0] > t_last and w[2] != 0]
    assert not any(emu.torque_enabled().values())
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"locoadapt guardian: the run (process {proc.pid}) died without turning torque off")
    assert lines[0].endswith("18 of 18 servos confirm"), lines
    assert guardian not in _guardians(emu.port)


def test_a_normal_end_leaves_no_guardian_and_the_guardian_writes_nothing(make_emulator):
    emu = make_emulator(time_scale=4.0)
    seen, stop = {}, threading.Event()

    def watch():                    # the guardian lives while the run does
        while not stop.is_set():
            seen.update(_guardians(emu.port))
            stop.wait(0.02)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    try:
        out = run_robot(RunConfig(backend="dynamixel", controller=FIXED, port=emu.port,
                                  seconds=0.2, time_scale=4.0, latency_timer_ms=16,
                                  watchdog_s=0.5, sit=False), load_shipped())
    finally:
        stop.set()
        thread.join(30)
    assert out["safe_state"] == "ok"
    assert len(seen) == 1 and list(seen.values()) == [os.getpid()], seen  # it ran
    assert not _guardians(emu.port)
    log = list(emu.instruction_log)
    # the last packet on the bus is the run's own confirmed torque off of servo 18; no
    # broadcast Write (the guardian's first packet) ever came
    assert log[-1][1:] == (0x03, 18, ct.TORQUE_ENABLE.address), log[-3:]
    assert not [e for e in log if e[1:3] == (0x03, 0xFE)]
    assert not any(emu.torque_enabled().values())


def test_the_guardian_resynchronises_after_a_half_written_packet(emulator, until):
    """A run killed in the middle of writing a packet leaves half of it on the bus: the
    guardian's padding completes it (a CRC error, dropped) and its own packets arrive."""
    import dynamixel_sdk as sdk

    port = open_port(emulator.port, 1_000_000)
    guardian = None
    try:
        ph = sdk.PacketHandler(2.0)
        for dxl_id in range(1, 19):
            until(lambda i=dxl_id: ph.write1ByteTxRx(port, i, ct.TORQUE_ENABLE.address, 1)
                  == (0, 0), 60, "a confirmed torque on")
        guardian = Guardian.start(port.ser.fileno(), port._lock.fileno(), emulator.port,
                                  1_000_000, 16.0, tuple(range(1, 19)),
                                  ct.TORQUE_ENABLE.address)
        guardian.wait_ready()
        goals = pr.sync_write(ct.GOAL_POSITION.address, 4,
                              {i: (2048).to_bytes(4, "little") for i in range(1, 19)})
        port.writePort(goals[:len(goals) // 2])     # 52 of its 104 bytes
        t_half = emulator.now()
        guardian.stop(done=False)       # end of file: as when the run dies
        assert guardian.proc.returncode == 0
    finally:
        if guardian is not None and guardian.proc.poll() is None:
            guardian.proc.kill()
            guardian.proc.wait()
        port.closePort()
    assert emulator.stats.corrupt_in == 1       # the half packet, completed by the padding
    off = [e for e in emulator.torque_log() if e[0] > t_half and not e[2]]
    assert sorted(e[1] for e in off) == list(range(1, 19))
    assert not any(emulator.torque_enabled().values())


def test_kill_9_of_the_run_and_its_guardian_trips_every_servos_bus_watchdog(make_emulator,
                                                                           until,
                                                                           raw_sdk_timeouts):
    """The host dies with its guardian (a power cut: SIGKILL of both, no cleanup): every
    servo's Bus Watchdog trips within the watchdog time of the last packet; the servo
    stops where it is and refuses new goals (the XM430 firmware keeps torque on and holds,
    as the e-manual describes)."""
    import dynamixel_sdk as sdk

    emu = make_emulator()
    proc, guardian = _walking_run(emu, until)
    try:
        assert all(emu.read_entry(i, ct.BUS_WATCHDOG) == round(WATCHDOG_S / 0.02)
                   for i in range(1, 19))
        os.kill(guardian, signal.SIGKILL)
        until(lambda: guardian not in _guardians(emu.port), 60, "the guardian to die")
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    until(lambda: len({t[1] for t in emu.watchdog_trips}) == 18, 300,
          "every servo's watchdog to trip")
    silent = [t[2] for t in emu.watchdog_trips]
    # tripped at the watchdog time (+ the serving thread's wake-up on this machine)
    assert min(silent) > WATCHDOG_S and max(silent) < WATCHDOG_S + 0.25, silent
    assert all(emu.read_entry(i, ct.BUS_WATCHDOG) == 0xFF for i in range(1, 19))
    assert all(emu.torque_enabled().values())       # the firmware holds under torque
    port = sdk.PortHandler(emu.port)
    assert port.openPort()
    try:
        ph = sdk.PacketHandler(2.0)
        reply = until(lambda: (lambda r: r if r[0] == 0 else None)(ph.write4ByteTxRx(
            port, 1, ct.GOAL_POSITION.address, 2048)), 60, "a write reply")
        assert reply[1] & 0x7F == 4        # Data Range error: goals are read-only
    finally:
        port.closePort()


# --- preflight, connect check ----------------------------------------------------------
def test_wrong_return_delay_time_and_operating_mode_found_and_fixed(make_emulator, capsys,
                                                                   until, raw_sdk_timeouts):
    import dynamixel_sdk as sdk

    emu = make_emulator(return_delay_time=250)
    port = sdk.PortHandler(emu.port)
    assert port.openPort()
    # a reply can miss the SDK's timeout on a loaded machine: write until it is confirmed
    until(lambda: sdk.PacketHandler(2.0).write1ByteTxRx(
        port, 7, ct.OPERATING_MODE.address, 1) == (0, 0), 60, "a confirmed write")
    port.closePort()
    with pytest.raises(UserError, match="preflight check return_delay_time failed: servo 1 "
                                        r"\(lf_tc\): return_delay_time is 250 .* 18 more"):
        DynamixelPlant(DynamixelConfig(emu.port), log=lambda line: None).reset()
    assert main(["servo", "check", "--port", emu.port]) == 1
    out = capsys.readouterr().out
    assert "servo 7 (lh_tc): operating_mode: operating_mode is 1 (velocity)" in out
    assert out.count("return_delay_time: return_delay_time is 250 (500 us per reply)") == 18
    assert main(["servo", "check", "--port", emu.port, "--fix"]) == 0
    out = capsys.readouterr().out
    assert out.count("[fixed]") == 19 and "19 fixed, 0 failed" in out
    assert main(["servo", "check", "--port", emu.port]) == 0
    assert "all passed" in capsys.readouterr().out
    assert emu.read_entry(7, ct.OPERATING_MODE) == 3
    assert emu.read_entry(1, ct.RETURN_DELAY_TIME) == 0


def test_run_with_fix_writes_the_settings_and_walks(make_emulator, capsys, stall_ticks):
    emu = make_emulator(return_delay_time=250)
    with pytest.raises(UserError, match="return_delay_time"):
        DynamixelPlant(DynamixelConfig(emu.port), log=lambda line: None).reset()
    cfg = RunConfig(backend="dynamixel", controller=FIXED, port=emu.port, seconds=0.5,
                    latency_timer_ms=16, fix=True, max_failed_ticks=stall_ticks(60),
                    watchdog_s=1.0)
    assert run_robot(cfg, load_shipped())["safe_state"] == "ok"
    assert "return_delay_time is 250 (500 us per reply), expected 0: fixed" in \
        capsys.readouterr().err


@pytest.mark.parametrize("offset", [0.2, 1.2])
def test_a_calibration_error_of_0_2_rad_is_caught_at_connect(emulator, offset):
    d = Calibration.default().to_dict()
    d["joints"]["lf_cf"]["offset_rad"] = offset
    cal = Calibration.from_dict(d)
    plant = DynamixelPlant(DynamixelConfig(emulator.port, expected_pose_rad=tuple(
        _robot.STANDING_POSE_RAD)), calibration=cal, log=lambda line: None)
    with pytest.raises(UserError, match=r"servo 2 \(lf_cf\) reads .* from the expected start"):
        plant.reset()
    assert not any(emulator.torque_enabled().values())
    ok = DynamixelPlant(DynamixelConfig(emulator.port, expected_pose_rad=tuple(
        _robot.STANDING_POSE_RAD)))
    ok.reset()                      # the right calibration passes the same check
    ok.close()


# --- servo commands ------------------------------------------------------------------------
def test_servo_read_prints_joint_angles(emulator, capsys):
    assert main(["servo", "read", "--port", emulator.port]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:3] == ["joint", "id", "counts"] and len(lines) == 19
    rows = {line.split()[0]: line.split() for line in lines[1:]}
    assert float(rows["lf_ft"][4]) == pytest.approx(-1.75, abs=0.002)
    assert float(rows["lf_cf"][4]) == pytest.approx(0.35, abs=0.002)


def test_servo_calibrate_writes_the_calibration_it_sees(make_emulator, tmp_path):
    """The user's two poses are played by the emulator: servo angles from a 'true'
    calibration (directions -1 on some joints, offsets); the file written is that one."""
    from locoadapt.hardware.cli import CALIBRATION_SECOND_POSE_RAD, servo_calibrate

    rng = np.random.default_rng(3)
    truth = Calibration.from_dict({
        "format": "locoadapt-calibration", "version": 1,
        "joints": {n: {"id": i + 1, "direction": int(rng.choice([-1, 1])),
                       "offset_rad": float(rng.uniform(0.0, 0.15))}
                   for i, n in enumerate(NAMES)}})
    emu = make_emulator()
    model = emu.physics.model
    second = np.array([CALIBRATION_SECOND_POSE_RAD[t] for t in _robot.JOINT_TYPES])
    poses = iter([np.zeros(18), second])

    def ask(prompt):
        with emu._lock:     # the user moves the legs (torque is off)
            model.position[:] = truth.joint_to_servo_rad(next(poses))
            model.velocity[:] = 0.0

    path = tmp_path / "cal.json"
    assert servo_calibrate(emu.port, path, ask=ask, out=io.StringIO()) == 0
    got = Calibration.load(path)
    assert [j.direction for j in got.joints] == [j.direction for j in truth.joints]
    assert np.abs(got.offsets_rad - truth.offsets_rad).max() < 2 * ct.RAD_PER_COUNT


def test_servo_calibrate_refuses_a_joint_that_did_not_move(emulator, tmp_path):
    from locoadapt.hardware.cli import servo_calibrate

    with pytest.raises(UserError, match="lf_tc .* moved"):
        servo_calibrate(emulator.port, tmp_path / "cal.json", ask=lambda p: None,
                        out=io.StringIO())
    assert not (tmp_path / "cal.json").exists()


def test_scan_all_bauds_finds_servos_shipped_at_57600(make_emulator, capsys):
    emu = make_emulator(baud=57_600, transport="pty")    # a port speed
    assert main(["servo", "scan", "--port", emu.port]) == 1
    assert capsys.readouterr().out.startswith("0 servo(s)")
    assert main(["servo", "scan", "--port", emu.port, "--all-bauds"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("18 servo(s) on") and "at 57,600 baud" in out
    assert "at 9,600 baud" not in out and "at 1,000,000 baud" not in out


# --- the port, timing -------------------------------------------------------------------
def test_a_second_run_on_the_port_is_refused_and_the_first_finishes(make_emulator, until,
                                                                    capsys):
    emu = make_emulator()
    proc = subprocess.Popen(
        [sys.executable, "-m", "locoadapt.cli", "run", "--backend", "dynamixel", "--port",
         emu.port, "--seconds", "2", "--latency-timer-ms", "16", "--controller", "fixed"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        until(lambda: all(emu.torque_enabled().values()) or proc.poll() is not None, 300,
              "the first run to turn torque on")
        code = main(["run", "--backend", "dynamixel", "--port", emu.port, "--seconds", "1"])
        err = capsys.readouterr().err.strip().splitlines()
        out, first_err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert code == 2 and len(err) == 1
    assert f"serial port {emu.port} is in use by process {proc.pid}" in err[0]
    assert proc.returncode == 0, first_err
    assert "sat_down: True" in out


def test_timing_health_warns_above_one_percent_late():
    class Clock:
        t = 0.0

        def __call__(self):
            return self.t

    clock = Clock()

    def sleep(dt):
        clock.t += dt

    pacer = Pacer(60.0, clock=clock, sleep=sleep)
    pacer.start()
    for k in range(200):
        pacer.wait()
        if k in (50, 120, 170):         # 3 of 200 ticks 10 ms late (> half a tick)
            clock.t += 1 / 60 + 0.010
    health = timing_health(pacer)
    assert health["late_ticks"] == 3 and health["warning"] is True
    assert health["lateness_max_ms"] == pytest.approx(10.0, abs=0.01)
    pacer.start()
    for _ in range(200):
        pacer.wait()
    assert timing_health(pacer)["warning"] is False


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_and_sigterm_sit_down_before_torque_off(make_emulator, until, sig):
    emu = make_emulator()
    proc = subprocess.Popen(
        [sys.executable, "-m", "locoadapt.cli", "run", "--backend", "dynamixel", "--port",
         emu.port, "--seconds", "600", "--latency-timer-ms", "16", "--controller", "fixed"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        until(lambda: all(emu.torque_enabled().values()) or proc.poll() is not None, 300,
              "the run to turn torque on")
        n = emu.stats.by_instruction[0x83]
        until(lambda: emu.stats.by_instruction[0x83] > n + 150 or proc.poll() is not None,
              300, "the ramp and some gait ticks (150 goal writes)")
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 128 + sig, err           # 130 Ctrl-C, 143 SIGTERM
    assert not any(emu.torque_enabled().values())
    joints = Calibration.default().servo_to_joint_rad(emu.servo_positions_rad())
    assert np.abs(joints - REST_POSE_RAD).max() < 0.05     # sat down, then torque off
