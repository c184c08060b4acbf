"""The unmodified dynamixel_sdk against the bus emulator: ping, read, write, sync
write / (fast) sync read, stuffing, access rules, faults, scan, the emulator's CLI."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

sdk = pytest.importorskip("dynamixel_sdk")

from locoadapt.hardware import control_table as ct  # noqa: E402
from locoadapt.hardware.cli import servo_scan  # noqa: E402
from locoadapt.hardware.emulator import DEFAULT_FIRMWARE_VERSION  # noqa: E402
from locoadapt.hardware.scan import scan  # noqa: E402

OK = sdk.COMM_SUCCESS


@pytest.fixture
def bus(emulator, raw_sdk_timeouts):
    """(emulator, PortHandler, PacketHandler): the plain SDK classes, unmodified."""
    port = sdk.PortHandler(emulator.port)
    assert port.openPort() and port.setBaudRate(1_000_000)
    ph = sdk.PacketHandler(2.0)
    deadline = time.monotonic() + 60.0      # failsafe: the emulator answers in ms idle
    while ph.ping(port, 1)[1] != sdk.COMM_SUCCESS:     # the bus is up
        assert time.monotonic() < deadline, "the emulator never answered a ping"
    _drop_late_replies(port)
    yield emulator, port, ph
    port.closePort()


LATE_REPLY_WAIT_S = 0.05
"""How long to let a late reply arrive before the input is dropped."""


def _drop_late_replies(port) -> None:
    """Drop what a timed-out transaction's late reply left in the input. Read as the next
    transaction's reply, it gave a position of 489554940 (0x1D2E03FC: a ping's status
    packet, model 1020 and firmware 46) in one fresh run (I16 of the issue-15 runs)."""
    time.sleep(LATE_REPLY_WAIT_S)
    port.clearPort()


def _txrx(call, *args):
    """An SDK transaction, repeated (up to 5 times) while it fails to communicate, as the
    plant's reads are: this test checks the values, not that no reply is ever late. The
    first argument is the port; a failed try's late reply is dropped before the next."""
    for _ in range(5):
        out = call(*args)
        if out[-2] == sdk.COMM_SUCCESS:
            break
        _drop_late_replies(args[0])
    return out


def test_ping_read_write(bus):
    emu, port, ph = bus
    assert _txrx(ph.ping, port, 1) == (1020, OK, 0)
    assert _txrx(ph.ping, port, 30)[1] == sdk.COMM_RX_TIMEOUT  # nobody there
    assert _txrx(ph.read2ByteTxRx, port, 18, ct.MODEL_NUMBER.address) == (1020, OK, 0)
    assert _txrx(ph.read1ByteTxRx, port, 3, ct.FIRMWARE_VERSION.address) == (
        DEFAULT_FIRMWARE_VERSION, OK, 0)
    assert _txrx(ph.read1ByteTxRx, port, 3, ct.ID.address)[0] == 3
    assert _txrx(ph.read1ByteTxRx, port, 3, ct.OPERATING_MODE.address)[0] == 3
    assert _txrx(ph.write1ByteTxRx, port, 3, ct.LED.address, 1) == (OK, 0)
    assert _txrx(ph.read1ByteTxRx, port, 3, ct.LED.address)[0] == 1
    # access rules: read-only, EEPROM while torque is on, partial multi-byte write
    assert _txrx(ph.write2ByteTxRx, port, 3, ct.MODEL_NUMBER.address, 7) == (OK, 0x07)
    assert _txrx(ph.write1ByteTxRx, port, 3, ct.TORQUE_ENABLE.address, 1) == (OK, 0)
    assert _txrx(ph.write1ByteTxRx, port, 3, ct.OPERATING_MODE.address, 1) == (OK, 0x07)
    assert _txrx(ph.write2ByteTxRx, port, 3, ct.GOAL_POSITION.address, 5) == (OK, 0x05)
    assert _txrx(ph.write4ByteTxRx, port, 3, ct.GOAL_POSITION.address, 5000) == (OK, 0x06)
    assert _txrx(ph.write1ByteTxRx, port, 3, ct.TORQUE_ENABLE.address, 2) == (OK, 0x04)
    assert _txrx(ph.factoryReset, port, 3, 0x01) == (OK, 0x02)  # not emulated: instruction error
    assert emu.torque_enabled()[3] and not emu.torque_enabled()[4]


def test_stuffed_values_survive_both_directions(bus):
    emu, port, ph = bus
    value = 0x00FDFFFF  # little-endian FF FF FD 00: the header pattern, stuffed on the wire
    assert _txrx(ph.write4ByteTxRx, port, 2, ct.PROFILE_VELOCITY.address, value) == (OK, 0)
    assert emu.read_entry(2, ct.PROFILE_VELOCITY) == value
    assert _txrx(ph.read4ByteTxRx, port, 2, ct.PROFILE_VELOCITY.address) == (value, OK, 0)


def test_sync_write_then_sync_read_round_trip(bus):
    emu, port, ph = bus
    ids = list(range(1, 19))
    goals = {i: 2048 + 40 * (i - 9) for i in ids}
    gsw = sdk.GroupSyncWrite(port, ph, ct.GOAL_POSITION.address, 4)
    for i in ids:
        assert gsw.addParam(i, list(goals[i].to_bytes(4, "little")))
    assert gsw.txPacket() == OK
    assert ph.ping(port, 1)[1] == OK  # sync write has no reply: sync on the next packet
    assert emu.goal_counts() == goals
    torque = sdk.GroupSyncWrite(port, ph, ct.TORQUE_ENABLE.address, 1)
    for i in ids:
        torque.addParam(i, [1])
    assert torque.txPacket() == OK
    time.sleep(1.2)  # the servo model moves (and settles) in real time
    gsr = sdk.GroupSyncRead(port, ph, ct.FEEDBACK_ADDRESS, ct.FEEDBACK_LENGTH)
    for i in ids:
        gsr.addParam(i)
    assert gsr.txRxPacket() == OK
    pos = {i: gsr.getData(i, ct.PRESENT_POSITION.address, 4) for i in ids}
    assert all(abs(pos[i] - goals[i]) <= 3 for i in ids), pos
    assert gsr.fastSyncRead() == OK  # one status packet for all 18
    fast = {i: gsr.getData(i, ct.PRESENT_POSITION.address, 4) for i in ids}
    assert all(abs(fast[i] - goals[i]) <= 3 for i in ids), fast
    assert emu.stats.by_instruction[0x8A] == 1


def test_emulated_faults_seen_by_the_sdk(bus):
    emu, port, ph = bus
    emu.drop_next(1, ids=[4])
    assert ph.ping(port, 4)[1] == sdk.COMM_RX_TIMEOUT
    assert ph.ping(port, 4)[1] == OK
    emu.corrupt_next(1)
    assert ph.ping(port, 5)[1] == sdk.COMM_RX_CORRUPT
    emu.set_delay(5.0, ids=[6])
    t0 = time.perf_counter()
    assert ph.ping(port, 6)[1] == OK
    assert time.perf_counter() - t0 >= 0.005
    emu.set_silent(7)
    assert ph.ping(port, 7)[1] == sdk.COMM_RX_TIMEOUT
    emu.set_silent(7, False)
    assert ph.write1ByteTxRx(port, 8, ct.TORQUE_ENABLE.address, 1) == (OK, 0)
    emu.inject_hardware_error(8, ct.HardwareError.OVERLOAD)
    model, result, error = ph.ping(port, 8)
    assert result == OK and error & 0x80  # alert bit in every status packet
    assert ph.read1ByteTxRx(port, 8, ct.HARDWARE_ERROR_STATUS.address)[0] == 0x20
    assert not emu.torque_enabled()[8]  # overload is in Shutdown(63): torque off
    assert ph.write1ByteTxRx(port, 8, ct.TORQUE_ENABLE.address, 1)[1] & 0x7F == 0x01
    assert ph.reboot(port, 8) == (OK, 0x80)
    assert ph.read1ByteTxRx(port, 8, ct.HARDWARE_ERROR_STATUS.address) == (0, OK, 0)
    emu.inject_hardware_error(9, ct.HardwareError.INPUT_VOLTAGE)  # not in Shutdown
    assert ph.read2ByteTxRx(port, 9, ct.PRESENT_INPUT_VOLTAGE.address)[0] < 95
    assert ph.write1ByteTxRx(port, 9, ct.TORQUE_ENABLE.address, 1) == (OK, 0x80)
    assert emu.stats.dropped == 1 and emu.stats.corrupted == 1


def test_status_return_level(bus):
    emu, port, ph = bus
    assert ph.write1ByteTxRx(port, 2, ct.STATUS_RETURN_LEVEL.address, 1) == (OK, 0)
    assert ph.write1ByteTxRx(port, 2, ct.LED.address, 1)[0] == sdk.COMM_RX_TIMEOUT
    assert ph.read1ByteTxRx(port, 2, ct.LED.address) == (1, OK, 0)  # reads still answer


def test_scan_finds_the_18_servos(emulator, capsys):
    found = scan(emulator.port, 1_000_000)
    assert [s.id for s in found] == list(range(1, 19))
    assert {(s.model_number, s.model_name, s.firmware, s.hardware_error) for s in found} == {
        (1020, "XM430-W350", DEFAULT_FIRMWARE_VERSION, 0)}
    emulator.inject_hardware_error(12, ct.HardwareError.OVERHEATING)
    by_id = {s.id: s for s in scan(emulator.port, 1_000_000, ids=range(0, 25),
                                   latency_timer_ms=1)}
    assert sorted(by_id) == list(range(1, 19))
    assert by_id[12].hardware_error_text == "overheating"
    assert servo_scan(emulator.port, 1_000_000) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("18 servo(s) on") and len(out) == 2 + 18
    assert "XM430-W350" in out[2] and out[2 + 11].split()[-1] == "overheating"


def test_scan_of_an_empty_bus(make_emulator, capsys):
    emu = make_emulator(ids=(200,))
    emu.set_silent(200)
    assert servo_scan(emu.port, 1_000_000) == 1
    assert capsys.readouterr().out.startswith("0 servo(s)")


def _answered(reply):
    """An SDK reply tuple if its result is COMM_SUCCESS, else None."""
    return reply if reply[-2] == OK else None


def test_emulator_command_line_serves_until_ctrl_c(lines, until, raw_sdk_timeouts):
    """Event-driven: waits for the port line and, after Ctrl-C, for the "stopped" line and
    the exit; the timeouts are failsafes (idle: about 2 s to start, 0.5 s to stop)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "locoadapt.cli", "emulate", "--mode", "servo",
         "--ids", "1-18", "--hw-error", "5:overload"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    err = lines(proc.stderr)
    out = lines(proc.stdout, err)
    try:
        first = out.wait(lambda line: True, 300, "the emulator's port line")
        assert "servo mode, 18 x XM430-W350" in first, first
        path = first.rsplit(": ", 1)[1].strip()
        port = sdk.PortHandler(path)
        assert port.openPort()
        ph = sdk.PacketHandler(2.0)
        # a reply can miss the SDK's timeout on a loaded machine: ask until one comes
        # (each try is a packet exchange; 60 s is a failsafe, idle takes one try)
        assert until(lambda: _answered(ph.ping(port, 18)), 60, "a ping reply") == (1020, OK, 0)
        reply = until(lambda: _answered(ph.read1ByteTxRx(port, 5,
                                                         ct.HARDWARE_ERROR_STATUS.address)),
                      60, "a read reply")
        assert reply[0] == 0x20
        port.closePort()
        proc.send_signal(signal.SIGINT)
        rest = out.rest(300, "the emulator to stop after Ctrl-C")
        proc.wait(timeout=300)
        errors = err.rest(300, "the emulator's stderr to close")
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, errors
    assert rest == ["locoadapt emulator: stopped"]
    assert errors == []


def test_emulator_presents_the_servo_model(bus):
    emu, port, ph = bus
    # start: standing pose (default calibration), read through the SDK
    counts = [_txrx(ph.read4ByteTxRx, port, i, ct.PRESENT_POSITION.address)[0]
              for i in (1, 2, 3)]
    assert counts[0] == 2048, counts
    assert ct.counts_to_rad(counts[2]) == pytest.approx(-1.75, abs=ct.RAD_PER_COUNT)
    # full-PWM step: velocity at the no-load speed, current near the stall current (u = 1)
    assert _txrx(ph.write4ByteTxRx, port, 1, ct.GOAL_POSITION.address, 2048 + 2000) == (OK, 0)
    assert _txrx(ph.write1ByteTxRx, port, 1, ct.TORQUE_ENABLE.address, 1) == (OK, 0)
    time.sleep(0.05)
    cur = ct.to_signed(_txrx(ph.read2ByteTxRx, port, 1, ct.PRESENT_CURRENT.address)[0], 2)
    time.sleep(0.25)
    vel = ct.to_signed(_txrx(ph.read4ByteTxRx, port, 1, ct.PRESENT_VELOCITY.address)[0], 4)
    assert ct.velocity_to_radps(vel) == pytest.approx(4.8, rel=0.05)
    assert 0 < ct.current_to_amps(cur) < 2.3
    assert np.isfinite(emu.servo_positions_rad()).all()


def test_emulate_function_serves_until_stopped(raw_sdk_timeouts):
    import io
    import threading

    from locoadapt.hardware.cli import emulate

    out = io.StringIO()
    stop = threading.Event()
    result = []
    # on the socket (as tests/hardware/conftest.py TEST_TRANSPORT): one ping, no retry, so no
    # pty stall may sit between it and its reply; the command line's pty is tested above
    thread = threading.Thread(target=lambda: result.append(emulate(
        "servo", [1, 2, 3], hw_errors=[(2, "overload+voltage", 0.0)], out=out, stop=stop,
        transport="socket")))
    thread.start()
    try:
        deadline = time.monotonic() + 10
        while ".sock\n" not in out.getvalue() and time.monotonic() < deadline:
            time.sleep(0.01)
        line = out.getvalue().splitlines()[0]
        assert line.startswith("locoadapt emulator (servo mode, 3 x XM430-W350, IDs 1..3): ")
        port = sdk.PortHandler(line.rsplit(": ", 1)[1])
        assert port.openPort()
        ph = sdk.PacketHandler(2.0)
        assert ph.ping(port, 3) == (1020, OK, 0)
        time.sleep(0.01)
        assert ph.read1ByteTxRx(port, 2, ct.HARDWARE_ERROR_STATUS.address)[0] == 0x21
        port.closePort()
    finally:
        stop.set()
        thread.join(10)
    assert result == [0]
    assert out.getvalue().splitlines()[-1] == "locoadapt emulator: stopped"


def test_cli_functions_reject_bad_input():
    from locoadapt.errors import UserError
    from locoadapt.hardware.cli import emulate

    with pytest.raises(UserError, match="hardware error 'melted'"):
        emulate("servo", hw_errors=[(1, "melted", 0.0)])
    with pytest.raises(UserError, match="emulate: mode must be one of"):
        emulate("gazebo")
    with pytest.raises(UserError, match="emulate: drop_probability"):
        emulate("servo", drop=1.5)
    with pytest.raises(UserError, match="cannot open serial port /dev/nope"):
        servo_scan("/dev/nope", 1_000_000)
    with pytest.raises(UserError, match="not an XM430-W350 baud rate"):
        servo_scan("/dev/nope", 250_000)
