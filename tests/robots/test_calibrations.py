"""Calibrations are named as such: the registry lists the DIL's error normalisation as
calibrated to the paper's 1.13 Hz, and the report helpers read it."""

from locoadapt.robots.calibration import calibration_lines, is_calibrated
from locoadapt.robots.morf import CALIBRATIONS, MORF


def test_the_robot_carries_its_calibrations():
    assert MORF.calibrations is CALIBRATIONS


def test_the_dils_error_normalisation_is_a_calibration_to_1p13_hz():
    dil = [c for c in CALIBRATIONS if c.name.startswith("MORF_DIL.error_reduction")]
    assert len(dil) == 1 and "1.13 Hz" in dil[0].calibrated_to
    assert dil[0].value == f'"{MORF.dil.error_reduction}", {MORF.dil.error_gain}'
    assert is_calibrated("dil_settled_frequency", CALIBRATIONS)
    assert not is_calibrated("tracking_error_delayed", CALIBRATIONS)


def test_report_lines_say_calibrated_to():
    lines = calibration_lines(CALIBRATIONS)
    assert len(lines) == len(CALIBRATIONS)
    assert all("calibrated to" in line for line in lines)
    assert any("not counted as a reproduced claim" in line for line in lines)
