"""The pose file (:mod:`locoadapt.hardware.pose_file`): what one process writes, another
reads whole, and a file that is not one is one clear error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from locoadapt.errors import UserError
from locoadapt.hardware.pose_file import RECORD_BYTES, PoseFileReader, PoseFileWriter


def test_the_latest_pose_is_read_back(tmp_path):
    path = tmp_path / "pose.bin"
    writer = PoseFileWriter(path)
    reader = PoseFileReader(path)
    try:
        assert path.stat().st_size == RECORD_BYTES and reader.read() is None  # nothing yet
        for k in range(3):
            writer.write(0.5 * k, (1.0 + k, -2.0, 0.11), (0.01, -0.02, math.pi + k))
        t, pos, rpy = reader.read()
        assert t == 1.0 and np.array_equal(pos, [3.0, -2.0, 0.11])
        assert np.array_equal(rpy, [0.01, -0.02, math.pi + 2])
    finally:
        reader.close()
        writer.close()


def test_a_file_that_is_not_a_pose_file_is_refused(tmp_path):
    wrong = tmp_path / "wrong.bin"
    wrong.write_bytes(b"x" * RECORD_BYTES)
    with pytest.raises(UserError, match=r"not a pose file \(no LOCOPOSE header\)"):
        PoseFileReader(wrong)
    wrong.write_bytes(b"x" * 10)
    with pytest.raises(UserError, match=f"expected a pose file of {RECORD_BYTES} bytes"):
        PoseFileReader(wrong)
