"""Calibration file: round trip, strict validation (one-line UserError naming file and
field), joint-limit clipping before anything is sent."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from locoadapt.errors import UserError
from locoadapt.hardware import _robot
from locoadapt.hardware.calibration import (
    Calibration,
    CommandLimiter,
    JointLimits,
    write_default_calibration,
)


def test_default_round_trip(tmp_path):
    path = write_default_calibration(tmp_path / "cal.json")
    cal = Calibration.load(path)
    assert cal == Calibration.default()
    assert cal.ids == tuple(range(1, 19))
    assert cal.source == str(path)
    data = json.loads(path.read_text())
    assert (data["format"], data["version"]) == ("locoadapt-calibration", 1)
    assert list(data["joints"]) == list(_robot.JOINT_NAMES)


def test_conversions_with_direction_and_offset():
    d = Calibration.default().to_dict()
    d["joints"]["lf_cf"] = {"id": 2, "direction": -1, "offset_rad": 0.5}
    cal = Calibration.from_dict(d)
    q = np.array(_robot.STANDING_POSE_RAD)
    servo = cal.joint_to_servo_rad(q)
    assert servo[1] == pytest.approx(0.5 - q[1])
    assert np.allclose(cal.servo_to_joint_rad(servo), q)
    counts = cal.joint_to_counts(q)
    assert np.all(np.abs(cal.counts_to_joint(counts) - q) <= math.pi / 4096 + 1e-12)
    assert cal.servo_to_joint_rate(np.ones(18))[1] == -1.0
    assert cal.label(2) == "servo 2 (lf_cf)"


def _mutated(change):
    d = Calibration.default().to_dict()
    change(d)
    return d


@pytest.mark.parametrize("change, field", [
    (lambda d: d.update(format="something"), "format"),
    (lambda d: d.update(version=2), "version"),
    (lambda d: d.update(extra=1), "extra"),
    (lambda d: d.update(robot=3), "robot"),
    (lambda d: d["joints"].pop("rh_ft"), "joints.rh_ft"),
    (lambda d: d["joints"].update(xx_tc={"id": 40, "direction": 1, "offset_rad": 0}),
     "joints.xx_tc"),
    (lambda d: d["joints"]["lm_cf"].update(id=1), "joints.lm_cf.id"),
    (lambda d: d["joints"]["lm_cf"].update(id="5"), "joints.lm_cf.id"),
    (lambda d: d["joints"]["lm_cf"].update(id=253), "joints.lm_cf.id"),
    (lambda d: d["joints"]["lm_cf"].update(id=True), "joints.lm_cf.id"),
    (lambda d: d["joints"]["lm_cf"].update(direction=0), "joints.lm_cf.direction"),
    (lambda d: d["joints"]["lm_cf"].update(direction=1.0), "joints.lm_cf.direction"),
    (lambda d: d["joints"]["lm_cf"].update(offset_rad="0"), "joints.lm_cf.offset_rad"),
    (lambda d: d["joints"]["lm_cf"].update(offset_rad=float("nan")), "joints.lm_cf.offset_rad"),
    (lambda d: d["joints"]["lm_cf"].update(offset_rad=4.0), "joints.lm_cf.offset_rad"),
    (lambda d: d["joints"]["lh_ft"].update(offset_rad=-2.0), "joints.lh_ft.offset_rad"),
    (lambda d: d["joints"]["lm_cf"].pop("direction"), "joints.lm_cf.direction"),
    (lambda d: d["joints"]["lm_cf"].update(gain=2), "joints.lm_cf.gain"),
    (lambda d: d["joints"].update(lm_cf=[1, 1, 0]), "joints.lm_cf"),
    (lambda d: d.update(joints=[]), "joints"),
])
def test_validation_names_file_and_field(tmp_path, change, field):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(_mutated(change)))
    with pytest.raises(UserError) as info:
        Calibration.load(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: {field}:"), msg


def test_unreadable_and_invalid_json(tmp_path):
    with pytest.raises(UserError, match="calibration file .*missing.json not found"):
        Calibration.load(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(UserError, match="not valid JSON"):
        Calibration.load(bad)
    bad.write_text("[]")
    with pytest.raises(UserError, match="top level"):
        Calibration.load(bad)
    bad.write_text('{"version": 1, "version": 1}')
    with pytest.raises(UserError, match="key 'version' given twice"):
        Calibration.load(bad)
    big = tmp_path / "big.json"
    big.write_text(" " * (1 << 20) + "{}")          # over the documented 1 MiB cap
    with pytest.raises(UserError, match="big.json"):
        Calibration.load(big)


def test_limiter_clips_and_counts():
    limits = JointLimits.default()
    lim = CommandLimiter(limits)
    cmd = np.array(_robot.STANDING_POSE_RAD)
    out, mask = lim.clip(cmd)
    assert not mask.any() and np.array_equal(out, cmd)
    cmd[0] = limits.upper_rad[0] + 1.0
    cmd[5] = limits.lower_rad[5] - 0.1
    out, mask = lim.clip(cmd)
    assert mask.sum() == 2 and mask[0] and mask[5]
    assert out[0] == limits.upper_rad[0] and out[5] == limits.lower_rad[5]
    assert lim.total_clipped == 2 and lim.clipped_per_joint[0] == 1
    with pytest.raises(ValueError):
        JointLimits(np.zeros(3), np.zeros(3))
