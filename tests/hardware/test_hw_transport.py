"""The emulated bus's transports (locoadapt.hardware.transport): the socket's port object
keeps pyserial's read contract, the plant and the one-shot commands run on both
transports, a socket carries no baud rate, a new master replaces the old one, and a bad
transport name is refused."""

from __future__ import annotations

import os
import socket
import threading
import time

import numpy as np
import pytest

pytest.importorskip("dynamixel_sdk")

from locoadapt.cli import main  # noqa: E402
from locoadapt.hardware import _robot  # noqa: E402
from locoadapt.hardware.dynamixel import DynamixelConfig, DynamixelPlant, open_port  # noqa: E402
from locoadapt.hardware.emulator import BusEmulator, EmulatorConfig  # noqa: E402
from locoadapt.hardware.transport import TRANSPORTS, SocketSerial, is_socket  # noqa: E402


@pytest.fixture
def listener(tmp_path):
    """(path, accepted connections) of a plain Unix socket standing in for the bus."""
    path = str(tmp_path / "s.sock")
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    srv.bind(path)
    srv.listen(1)
    conns = []

    def accept():
        conns.append(srv.accept()[0])

    t = threading.Thread(target=accept, daemon=True)
    t.start()
    yield path, conns, t
    for c in conns:
        c.close()
    srv.close()


def test_socket_serial_follows_pyserials_read_contract(listener):
    path, conns, t = listener
    ser = SocketSerial(path, 1_000_000, timeout=0)
    t.join(timeout=60)
    peer = conns[0]
    assert is_socket(path) and not is_socket(os.devnull)
    assert ser.read(4) == b""                    # timeout 0: what is there now
    peer.sendall(b"abcdef")
    deadline = time.monotonic() + 60             # failsafe; the bytes are there in us
    while ser.in_waiting < 6:
        assert time.monotonic() < deadline, "the bytes never arrived"
    assert ser.in_waiting == 6
    assert ser.read(4) == b"abcd"                # at most n
    ser.reset_input_buffer()
    assert ser.in_waiting == 0 and ser.read(10) == b""
    ser.timeout = 0.2                            # blocks until n bytes or the timeout
    t0 = time.monotonic()
    assert ser.read(3) == b""
    assert time.monotonic() - t0 >= 0.2
    threading.Timer(0.05, lambda: peer.sendall(b"xyz")).start()
    assert ser.read(3) == b"xyz"                 # returns as soon as all 3 came
    assert ser.write(b"\x01\x02") == 2
    assert peer.recv(16) == b"\x01\x02"
    peer.close()
    assert ser.read(3) == b""                    # the far end went away: no hang
    ser.close()
    assert not ser.is_open


@pytest.mark.parametrize("transport", sorted(TRANSPORTS))
def test_the_plant_runs_on_either_transport(make_emulator, transport, stall_ticks):
    emu = make_emulator(transport=transport)
    assert is_socket(emu.port) == (transport == "socket")
    # a pty may stall (tests/conftest.py BUS_STALL_S): this checks what the plant does
    plant = DynamixelPlant(DynamixelConfig(emu.port, control_rate_hz=20.0, watchdog_s=1.0,
                                           max_failed_ticks=stall_ticks(20),
                                           latency_timer_ms=2.0), log=lambda line: None)
    with plant:
        plant.reset()
        assert all(emu.torque_enabled().values())
        target = _robot.STANDING_POSE_RAD + 0.05
        for _ in range(20):
            obs = plant.step(target[None])
        assert np.abs(obs.joint_pos[0] - target).max() < 0.05    # it moved there
    assert not any(emu.torque_enabled().values())


def test_servo_commands_open_the_socket(emulator):
    assert is_socket(emulator.port)
    assert main(["servo", "scan", "--port", emulator.port]) == 0


def test_a_socket_has_no_baud_rate_and_a_new_master_replaces_the_old(make_emulator):
    emu = make_emulator(transport="socket", baud=57_600)
    first = open_port(emu.port, 1_000_000)       # another rate: still heard on a socket
    try:
        import dynamixel_sdk as sdk

        ph = sdk.PacketHandler(2.0)
        assert ph.ping(first, 1)[1] == sdk.COMM_SUCCESS
    finally:
        first.closePort()
    second = open_port(emu.port, 57_600)
    try:
        assert ph.ping(second, 2)[1] == sdk.COMM_SUCCESS
    finally:
        second.closePort()
    assert emu.stats.baud_mismatch == 0 and emu.error is None


def test_socket_folder_is_removed_on_stop():
    emu = BusEmulator(EmulatorConfig(transport="socket", ids=(1,))).start()
    folder = os.path.dirname(emu.port)
    assert os.path.isdir(folder)
    emu.stop()
    assert not os.path.exists(folder)


def test_an_unknown_transport_is_refused(capsys):
    with pytest.raises(ValueError, match=r"transport must be one of \('pty', 'socket'\)"):
        EmulatorConfig(transport="usb")
    with pytest.raises(SystemExit) as info:     # argparse's own one-line error
        main(["emulate", "--transport", "usb"])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--transport" in err[0] and "'usb'" in err[0]
