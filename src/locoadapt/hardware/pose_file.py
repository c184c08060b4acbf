"""The body pose, shared between processes through a small memory-mapped file.

A servo bus does not measure where the robot's body is. Where something else knows it
(the bus emulator's ``mujoco`` mode: the simulated body; on the real robot, a motion
capture bridge or an estimator) it writes the latest pose to a *pose file*, and
``locoadapt run --body-pose-file PATH`` logs it with every tick (the ``body_x body_y body_z
roll pitch yaw`` columns of the run log, which ``locoadapt replay`` shows).

The file is :data:`RECORD_BYTES` (80) bytes, little-endian: the magic ``LOCOPOSE``, a
``uint64`` sequence number, then eight ``float64``: the writer's time (s), the body
position x, y, z (m, world frame of the robot's scene) and roll, pitch, yaw (rad, ZYX
Tait-Bryan), and a spare slot (NaN). The
writer makes the sequence number odd before it writes and even after (a sequence lock),
so a reader never takes half of one pose and half of the next.
"""

from __future__ import annotations

import math
import mmap
import os
import struct
from pathlib import Path

import numpy as np

from locoadapt.errors import UserError

MAGIC = b"LOCOPOSE"
_HEAD = struct.Struct("<8sQ")
_BODY = struct.Struct("<8d")
RECORD_BYTES = _HEAD.size + _BODY.size
"""Size of a pose file: magic (8 bytes), sequence number, 8 float64."""
READ_TRIES = 100
"""A reader retries this often while the writer is mid-write (then reports no pose)."""


class PoseFileWriter:
    """Writes poses to ``path`` (created or overwritten, :data:`RECORD_BYTES` bytes)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
        except OSError as err:
            raise UserError(f"--pose-file {path}: cannot write it ({err.strerror})") from None
        try:
            os.ftruncate(fd, RECORD_BYTES)
            self._map = mmap.mmap(fd, RECORD_BYTES)
        finally:
            os.close(fd)
        self._seq = 0
        _HEAD.pack_into(self._map, 0, MAGIC, 0)
        _BODY.pack_into(self._map, _HEAD.size, *([math.nan] * 8))

    def write(self, time_s: float, body_pos, rpy) -> None:
        """Publish one pose (position m, roll pitch yaw rad)."""
        self._seq += 1
        _HEAD.pack_into(self._map, 0, MAGIC, self._seq)           # odd: writing
        _BODY.pack_into(self._map, _HEAD.size, float(time_s), *map(float, body_pos),
                        *map(float, rpy), math.nan)
        self._seq += 1
        _HEAD.pack_into(self._map, 0, MAGIC, self._seq)           # even: done

    def close(self) -> None:
        self._map.close()


class PoseFileReader:
    """Reads the latest pose from a pose file (one :class:`UserError` naming the file when
    it is missing or is not a pose file)."""

    def __init__(self, path: Path, what: str = "--body-pose-file") -> None:
        self.path = Path(path)
        try:
            with self.path.open("rb") as f:
                size = os.fstat(f.fileno()).st_size
                if size != RECORD_BYTES:
                    raise UserError(f"{what} {path}: expected a pose file of {RECORD_BYTES} "
                                    f"bytes (written by `locoadapt emulate --pose-file`), "
                                    f"got {size}")
                self._map = mmap.mmap(f.fileno(), RECORD_BYTES, access=mmap.ACCESS_READ)
        except FileNotFoundError:
            raise UserError(f"{what} {path}: no such file (start the emulator with "
                            f"--pose-file {path} first)") from None
        except (IsADirectoryError, PermissionError) as err:
            raise UserError(f"{what} {path}: cannot read it ({err.strerror})") from None
        if _HEAD.unpack_from(self._map, 0)[0] != MAGIC:
            self._map.close()
            raise UserError(f"{what} {path}: not a pose file (no {MAGIC.decode()} header)")

    def read(self) -> tuple[float, np.ndarray, np.ndarray] | None:
        """(time s, position (3,) m, roll pitch yaw (3,) rad) of the latest pose, or None
        (nothing written yet, or the writer kept writing through every try)."""
        for _ in range(READ_TRIES):
            seq = _HEAD.unpack_from(self._map, 0)[1]
            if seq % 2:
                continue
            values = _BODY.unpack_from(self._map, _HEAD.size)
            if _HEAD.unpack_from(self._map, 0)[1] != seq:
                continue
            if seq == 0:
                return None
            return values[0], np.array(values[1:4]), np.array(values[4:7])
        return None

    def close(self) -> None:
        self._map.close()
