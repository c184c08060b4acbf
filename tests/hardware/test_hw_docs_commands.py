"""Docs that run: every ``locoadapt ...`` command of the README's "Running on the real
MORF" section and of docs/real_robot.md, executed against the emulator (the port, the
calibration file and the log path substituted, and a run's ``--max-failed-ticks`` and
``--watchdog-s`` raised),
in the order the docs give them. A new
command in those texts is picked up by the extraction; one that cannot run fails here."""

from __future__ import annotations

import re
import shlex
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dynamixel_sdk")

from locoadapt.cli import main  # noqa: E402
from locoadapt.hardware import _robot  # noqa: E402
from locoadapt.hardware.calibration import Calibration  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def documented_commands() -> list[tuple[str, str]]:
    """(source, command) of every `locoadapt ...` code span, in order."""
    readme = (ROOT / "README.md").read_text()
    a = readme.index("### Running on the real MORF")
    b = readme.index("\n### ", a + 1)
    out = []
    for source, text in (("README.md", readme[a:b]),
                         ("docs/real_robot.md", (ROOT / "docs/real_robot.md").read_text())):
        for span in re.findall(r"`(locoadapt [^`]*)`", text):
            out.append((source, " ".join(span.split())))
    return out


def test_the_docs_name_the_robot_commands():
    cmds = [c for _, c in documented_commands()]
    for sub in ("servo scan", "servo check", "servo calibrate", "servo read", "servo reboot",
                "run --backend dynamixel", "emulate --mode servo"):
        assert any(c.startswith(f"locoadapt {sub}") for c in cmds), sub
    assert not [c for c in cmds if "..." in c or "|" in c]     # no pseudo-commands


def _stand(emu) -> None:
    """The user puts the robot back in the standing pose (torque is off)."""
    with emu._lock:
        emu.physics.model.position[:] = Calibration.default().joint_to_servo_rad(
            _robot.STANDING_POSE_RAD)
        emu.physics.model.velocity[:] = 0.0


def test_every_documented_robot_command_runs(make_emulator, tmp_path, monkeypatch, lines,
                                            stall_ticks):
    from locoadapt.hardware.cli import CALIBRATION_SECOND_POSE_RAD

    emu = make_emulator()
    second = np.array([CALIBRATION_SECOND_POSE_RAD[t] for t in _robot.JOINT_TYPES])
    poses = []

    def user(prompt=""):          # the two poses of `servo calibrate`, played by the bus
        pose = np.zeros(18) if not poses else second
        poses.append(pose)
        with emu._lock:
            emu.physics.model.position[:] = Calibration.default().joint_to_servo_rad(pose)
            emu.physics.model.velocity[:] = 0.0
        return ""

    monkeypatch.setattr("builtins.input", user)
    ran = []
    for source, command in documented_commands():
        argv = shlex.split(command)[1:]
        argv = [tmp_path / "cal.json" if a in ("CAL.json", "morf_calibration.json") else
                tmp_path / "first.csv" if a == "first.csv" else
                emu.port if a == "/dev/ttyUSB0" else a for a in argv]
        argv = [str(a) for a in argv]
        if argv[0] == "emulate":
            # the docs name both modes: a command with --mode runs in each
            variants = ([argv[:argv.index("--mode") + 1] + [mode] + argv[argv.index("--mode")
                                                                          + 2:]
                         for mode in ("servo", "mujoco")] if "--mode" in argv else [argv])
            for args in variants:
                with subprocess.Popen([sys.executable, "-m", "locoadapt.cli", *args],
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True) as proc:
                    err = lines(proc.stderr)
                    out = lines(proc.stdout, err)
                    port = out.wait(lambda line: line.startswith("locoadapt emulator ("),
                                    300, f"{command}'s port line").rsplit(": ", 1)[1]
                    assert port.startswith("/dev/") or port.endswith(".sock"), port
                    proc.send_signal(signal.SIGINT)
                    out.rest(300, f"{command} to stop after Ctrl-C")
                    assert proc.wait(300) == 0, (command, err.lines)
            ran.append(command)
            continue
        if argv[0] == "run":
            _stand(emu)
            # a substitution: a busy machine can stall the loop (tests/conftest.py
            # BUS_STALL_S); the docs' commands are checked for what they do, not for the
            # loop's timing
            if "dynamixel" in argv:
                argv += ["--max-failed-ticks", str(stall_ticks(60)), "--watchdog-s", "1"]
        if argv[:2] == ["servo", "calibrate"]:
            poses.clear()
        code = main(argv)
        assert code == 0, (source, command)
        if argv[:2] == ["servo", "calibrate"]:
            assert len(poses) == 2 and (tmp_path / "cal.json").exists()
            _stand(emu)
        ran.append(command)
    assert len(ran) == len(documented_commands())
    assert (tmp_path / "first.csv").exists()


BUS_TEXTS = ("README.md", "docs/replay.md")


def bus_commands_of_the_texts() -> list[str]:
    """The bus commands of the shell blocks of README.md (its tour) and docs/replay.md (the
    replay of a bus run), as tests/test_readme_commands.py extracts them: the emulator,
    the servo tools, a run on the bus and the replay of its log."""
    from test_readme_commands import documented  # tests/ is on sys.path (its conftest)

    out = []
    for name in BUS_TEXTS:
        for cmd in documented((ROOT / name).read_text()):
            argv = shlex.split(cmd)[1:]
            if argv and (argv[0] in ("emulate", "servo") or "dynamixel" in argv
                         or argv == ["replay", "bus.csv"]):
                out.append(cmd)
    return out


def test_the_bus_commands_of_the_tour_and_the_replay_doc_run(make_emulator, tmp_path,
                                                            monkeypatch, lines,
                                                            stall_ticks):
    """The tour's ``emulate`` and ``servo scan``, then docs/replay.md's three: the emulator
    in MuJoCo mode writing a pose file, a run on its bus logging the body's pose, the
    replay of that log. Substitutions: the emulators on a socket (``--transport socket``,
    tests/hardware/conftest.py), the run 2 s instead of 10 with a busy machine's stall
    allowance (as above), the pose file in the test's folder."""
    monkeypatch.chdir(tmp_path)
    cmds = bus_commands_of_the_texts()
    assert len(cmds) == 5, cmds
    emu = make_emulator()
    pose = str(tmp_path / "pose.bin")
    bus = None
    try:
        for cmd in cmds:
            argv = [pose if a == "/tmp/pose.bin" else emu.port if a == "/dev/ttyUSB0"
                    else a for a in shlex.split(cmd)[1:]]
            if argv[0] == "emulate":
                proc = subprocess.Popen(
                    [sys.executable, "-m", "locoadapt.cli", *argv, "--transport", "socket"],
                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                err = lines(proc.stderr)
                out = lines(proc.stdout, err)
                port = out.wait(lambda line: line.startswith("locoadapt emulator ("), 300,
                                f"{cmd}'s port line").rsplit(": ", 1)[1]
                if "--pose-file" not in argv:
                    proc.send_signal(signal.SIGINT)
                    out.rest(300, f"{cmd} to stop after Ctrl-C")
                    assert proc.wait(300) == 0, (cmd, err.lines)
                else:
                    bus = (proc, out, err, port)
                continue
            if "dynamixel" in argv:
                assert bus is not None, "the run needs the emulator started before it"
                argv = [bus[3] if a == "/dev/pts/N" else a for a in argv]
                argv[argv.index("--seconds") + 1] = "2"
                argv += ["--max-failed-ticks", str(stall_ticks(60)), "--watchdog-s", "1"]
            assert main(argv) == 0, cmd
            if "dynamixel" in argv:
                proc, out, err, _ = bus
                proc.send_signal(signal.SIGINT)
                out.rest(300, "the MuJoCo emulator to stop after Ctrl-C")
                assert proc.wait(300) == 0, err.lines
                bus = None
                assert (tmp_path / "bus.csv").stat().st_size > 0
    finally:
        if bus is not None:
            bus[0].kill()
            bus[0].wait()
    assert (tmp_path / "bus.html").stat().st_size > 100_000
