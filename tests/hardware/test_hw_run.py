"""``locoadapt servo scan`` / ``run`` / ``emulate`` end to end: the combined controller with
the shipped weights through the episode runner, the real dynamixel_sdk and the emulator."""

from __future__ import annotations

import csv

import numpy as np
import pytest

pytest.importorskip("dynamixel_sdk")

from locoadapt.cli import main  # noqa: E402
from locoadapt.experiments.course import ControllerSpec  # noqa: E402
from locoadapt.experiments.run_robot import RunConfig, run_robot  # noqa: E402
from locoadapt.learn.weights import load_shipped  # noqa: E402

SCALE = 4.0
"""The emulator and the pacing run 4x faster than real time (a 10 s walk takes 2.5 s)."""


def _positions(path, phase="walk"):
    with open(path) as f:
        rows = [r for r in csv.DictReader(f) if phase is None or r["phase"] == phase]
    names = [k for k in rows[0] if k.startswith("pos_")]
    return np.array([[float(r[k]) for k in names] for r in rows]), rows


def test_scan_finds_the_18_servos(emulator, capsys):
    assert main(["servo", "scan", "--port", emulator.port]) == 0
    out = capsys.readouterr().out
    assert "18 servo" in out and out.count("XM430-W350") >= 18


def test_bus_run_tracks_the_servo_model_driven_directly(make_emulator, tmp_path, stall_ticks):
    """10 s of the shipped weights at a fixed 0.30 Hz through SDK + servo-model emulator and
    through the servo model directly: the same joint trajectories (measured here: max
    0.03 rad, mean 0.001 rad, from position quantisation and bus timing)."""
    weights = load_shipped()
    fixed = ControllerSpec(adaptive=False, frequency_hz=0.30)
    # real time (scale 1), not the other tests' 4x: the emulated servos move with the wall
    # clock, so this fidelity check needs each 16.7 ms tick on time; at 4x (4.2 ms ticks)
    # a loaded machine's late ticks alone broke the 0.005 rad mean
    emu = make_emulator(time_scale=1.0)
    bus = run_robot(RunConfig(backend="dynamixel", controller=fixed, port=emu.port,
                              seconds=10, time_scale=1.0, latency_timer_ms=2,
                              log=tmp_path / "bus.csv", max_failed_ticks=stall_ticks(60),
                              watchdog_s=1.0),
                    weights)
    assert set(emu.torque_enabled().values()) == {False}            # torque ends off
    direct = run_robot(RunConfig(backend="servo-model", controller=fixed, seconds=10,
                                 time_scale=1.0, log=tmp_path / "direct.csv"), weights)
    a, rows = _positions(tmp_path / "bus.csv")
    b, _ = _positions(tmp_path / "direct.csv")
    assert bus["safe_state"] == direct["safe_state"] == "ok" and len(a) == len(b) == 600
    diff = np.abs(a - b)
    assert diff.mean() < 0.005 and diff.max() < 0.15, (diff.mean(), diff.max())
    assert np.ptp(b, axis=0).max() > 0.2                              # the robot really moves
    assert {"cmd_lf_tc", "torque_rh_ft", "frequency_hz", "lateness_ms"} <= set(rows[0])


def test_dil_adapts_through_the_bus(make_emulator, stall_ticks):
    emu = make_emulator(time_scale=SCALE)
    out = run_robot(RunConfig(backend="dynamixel", port=emu.port, seconds=10,
                              time_scale=SCALE, latency_timer_ms=2,
                              max_failed_ticks=stall_ticks(60 * SCALE)), load_shipped())
    assert out["frequency_end_hz"] > out["frequency_start_hz"] + 0.1


def test_a_servo_that_stops_answering_ends_the_run_with_torque_off(make_emulator, capsys):
    emu = make_emulator(time_scale=SCALE)
    emu.set_silent(7)
    code = main(["run", "--backend", "dynamixel", "--port", emu.port, "--seconds", "2"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "7" in err[0]
    assert not any(emu.torque_enabled().values())


@pytest.mark.parametrize("argv", [
    ["run", "--backend", "dynamixel"],                                  # no port
    ["run", "--backend", "dynamixel", "--port", "/dev/nonexistent-bus"],
    ["servo", "scan", "--port", "/dev/nonexistent-bus"],
    ["run", "--backend", "dynamixel", "--port", "/dev/null", "--baud", "12345"],
])
def test_bad_hardware_invocations(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("locoadapt: error:")
