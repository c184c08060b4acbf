"""The one-shot servo commands' bus (``servo read / calibrate / check / reboot``) tries a
transaction for a time floor, not only a count: a servo whose replies come late for a
while (a stalled pseudo-terminal, a busy computer) still answers."""

from __future__ import annotations

import threading

import pytest

pytest.importorskip("dynamixel_sdk")

from locoadapt.hardware import control_table as ct  # noqa: E402
from locoadapt.hardware.cli import Bus  # noqa: E402

LATE_S = 0.5
"""How long servo 1's replies come too late (200 ms each, beyond the SDK's 34 ms timeout):
longer than 5 tries (about 0.2 s), shorter than the 3 s floor."""


def _late_for_a_while(emu):
    emu.set_delay(200.0, ids=[1])
    timer = threading.Timer(LATE_S, emu.set_delay, args=(0.0,), kwargs={"ids": [1]})
    timer.start()
    return timer


def test_a_servo_late_for_half_a_second_still_answers(emulator):
    with Bus(emulator.port, 1_000_000) as bus:
        timer = _late_for_a_while(emulator)
        try:
            assert bus.ping(1) == ct.MODEL_NUMBER_XM430_W350
        finally:
            timer.join()


def test_without_the_time_floor_the_tries_alone_miss_it(emulator):
    """The same delay defeats the 5 tries alone (so the test above tests the floor)."""
    with Bus(emulator.port, 1_000_000) as bus:
        timer = _late_for_a_while(emulator)
        try:
            assert bus.ping(1, floor=False) is None
        finally:
            timer.join()
