"""Bad invocations of the robot commands (``run``, ``servo``, ``emulate``): one line on
stderr naming the option, exit status 2, no traceback, nothing started."""

from __future__ import annotations

import pytest

pytest.importorskip("dynamixel_sdk")

from locoadapt.cli import main  # noqa: E402


@pytest.mark.parametrize("argv, words", [
    # run durations shorter than the warm-up (were IndexError / KeyError / NaN)
    (["run", "--seconds", "0.5"], "at least 1.5 s"),
    (["run", "--seconds", "1"], "at least 1.5 s"),
    (["run", "--seconds", "1e-9"], "at least 1.5 s"),
    (["run", "--seconds", "1.02"], "at least 1.5 s"),
    (["run", "--backend", "servo-model", "--seconds", "1e-9"], "at least one tick"),
    # options a simulated run would ignore
    (["run", "--baud", "57600"], "--baud: only with --backend dynamixel"),
    (["run", "--latency-timer-ms", "1"], "--latency-timer-ms: only with --backend dynamixel"),
    (["run", "--backend", "servo-model", "--fix"], "--fix: only with --backend dynamixel"),
    (["run", "--start-pose", "rest"], "--start-pose: only with --backend dynamixel"),
    (["run", "--no-sit"], "--no-sit: only with a hardware backend"),
    (["emulate", "--transport", "usb"], "--transport: invalid choice: 'usb'"),
    (["run", "--max-failed-ticks", "5"], "--max-failed-ticks: only with --backend dynamixel"),
    (["run", "--watchdog-s", "1"], "--watchdog-s: only with --backend dynamixel"),
    (["run", "--backend", "dynamixel", "--port", "/dev/null", "--watchdog-s", "9"],
     "watchdog"),
    (["run", "--backend", "dynamixel", "--port", "/dev/null", "--max-failed-ticks", "0"],
     "--max-failed-ticks"),
    (["run", "--backend", "dynamixel", "--port", "/dev/null", "--start-pose", "lying"],
     "--start-pose"),
    (["run", "--body-pose-file", "pose.bin"], "--body-pose-file: only with a hardware backend"),
    (["run", "--backend", "dynamixel", "--port", "/dev/null", "--body-pose-file",
      "/nonexistent/pose.bin"], "--body-pose-file /nonexistent/pose.bin: no such file"),
    (["run", "--backend", "dynamixel", "--port", "/dev/null", "--body-pose-file",
      "/dev/null"], "--body-pose-file /dev/null: expected a pose file of 80 bytes"),
    (["emulate", "--pose-file", "pose.bin"], "a pose file needs mujoco mode"),
    (["emulate", "--mode", "mujoco", "--pose-file", "/nonexistent/pose.bin"],
     "--pose-file /nonexistent/pose.bin: cannot write it"),
    # emulator options naming servos that are not on the bus, impossible ID lists
    (["emulate", "--silent", "99"], "silent: servo 99 is not on the emulated bus"),
    (["emulate", "--hw-error", "99:overload"], "hardware_errors: servo 99 is not on"),
    (["emulate", "--fault-ids", "200"], "fault_ids: servo 200 is not on the emulated bus"),
    (["emulate", "--ids", "1-5", "--silent", "6@1"], "servo 6 is not on the emulated bus"),
    (["emulate", "--mode", "mujoco", "--ids", "1-17"], "needs 18 IDs, got 17"),
    (["emulate", "--ids", "1-9999999999"], "--ids"),
    (["emulate", "--ids", "5-1"], "--ids"),
    (["emulate", "--ids", "1,1"], "--ids"),
    (["emulate", "--return-delay-time", "300"], "return_delay_time must be 0..254"),
    # servo commands
    (["servo", "reboot", "--port", "/dev/null"], "--ids"),
    (["servo", "calibrate", "--port", "/dev/null"], "--out"),
    (["servo", "read", "--port", "/dev/nonexistent-bus"], "cannot open serial port"),
    (["servo", "check", "--port", "/dev/nonexistent-bus"], "cannot open serial port"),
    (["servo", "reboot", "--port", "/dev/nonexistent-bus", "--ids", "1"],
     "cannot open serial port"),
    (["servo", "scan", "--port", "/dev/nonexistent-bus", "--all-bauds"],
     "cannot open serial port"),
    (["servo", "read", "--port", "/dev/null", "--calibration", "/nonexistent/cal.json"],
     "cal.json"),
    (["servo", "calibrate", "--port", "/dev/null", "--out", "/nonexistent/dir/cal.json"],
     "--out"),
])
def test_bad_robot_invocations(argv, words, capsys):
    try:
        code = main(argv)
    except SystemExit as exit_:     # argparse's own one-line errors
        code = exit_.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert words in err[0], err[0]
    assert "Traceback" not in err[0]


def test_a_port_in_use_names_its_holder(emulator, capsys):
    from locoadapt.hardware.dynamixel import open_port

    first = open_port(emulator.port, 1_000_000)
    try:
        assert main(["servo", "scan", "--port", emulator.port]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1
        assert f"serial port {emulator.port} is in use by process " in err[0]
    finally:
        first.closePort()
    assert main(["servo", "scan", "--port", emulator.port]) == 0    # free again
