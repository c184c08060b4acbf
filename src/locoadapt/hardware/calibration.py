"""Robot calibration file: which servo drives which joint, in which direction, from where.

A calibration maps each of the 18 joints (by name, ``lf_tc`` ... ``rh_ft``) to a servo ID,
a direction (+1 or -1) and a zero offset (rad)::

    servo_angle_rad = offset_rad + direction * joint_angle_rad
    servo_counts    = 2048 + servo_angle_rad / (2 pi / 4096)

so ``offset_rad`` is the servo's angle from its centre (2048) when the joint is at its zero,
and ``direction`` is -1 where the servo turns the opposite way to the joint's positive
sense (the project's sign conventions are in ``robots/morf/constants.py``).

The file is JSON, versioned::

    {
      "format": "locoadapt-calibration",
      "version": 1,
      "robot": "morf",                       (optional, free text)
      "notes": "...",                        (optional, free text)
      "joints": {
        "lf_tc": {"id": 1, "direction": 1, "offset_rad": 0.0},
        ...                                  (all 18 joints, nothing else)
      }
    }

Validation is strict: unknown or missing joints or fields, duplicate IDs, IDs outside
0..252, a direction other than +1/-1, a non-finite or out-of-range offset, and joint limits
that would map outside the servo's 0..4095 position range all raise
:class:`~locoadapt.errors.UserError` with one line naming the file and the field.

Joint limits (:class:`JointLimits`, from the robot description) are enforced *before*
anything is sent: :class:`CommandLimiter` clips each command into the limits and counts the
clipped joint-ticks; an out-of-range value never reaches the bus.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from locoadapt.errors import UserError
from locoadapt.hardware import _robot
from locoadapt.hardware import control_table as ct
from locoadapt.io import write_text_atomic

FORMAT = "locoadapt-calibration"
VERSION = 1
MAX_OFFSET_RAD = math.pi
"""|offset_rad| must not exceed half a turn."""

_TOP_KEYS = {"format", "version", "robot", "notes", "joints"}
_JOINT_KEYS = {"id", "direction", "offset_rad"}


@dataclass(frozen=True)
class JointCalibration:
    """One joint's servo: ``id`` (0..252), ``direction`` (+1/-1), ``offset_rad``."""

    joint: str
    id: int
    direction: int = 1
    offset_rad: float = 0.0


@dataclass(frozen=True)
class JointLimits:
    """(18,) lower and upper joint limits (rad), leg-major."""

    lower_rad: np.ndarray
    upper_rad: np.ndarray

    @classmethod
    def default(cls) -> JointLimits:
        """The robot description's joint limits (``JOINT_LOWER_RAD/JOINT_UPPER_RAD``)."""
        return cls(_robot.JOINT_LOWER_RAD.copy(), _robot.JOINT_UPPER_RAD.copy())

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.lower_rad, float), np.asarray(self.upper_rad, float)
        if lo.shape != hi.shape or lo.ndim != 1 or not np.all(lo < hi):
            raise ValueError("joint limits need lower < upper, same 1-D shape")
        object.__setattr__(self, "lower_rad", lo)
        object.__setattr__(self, "upper_rad", hi)


class CommandLimiter:
    """Clips joint commands into :class:`JointLimits` and counts what it clipped.

    Attributes:
        total_clipped: joint-ticks clipped since construction / :meth:`reset_counts`.
        clipped_per_joint: (18,) int, the same per joint.
    """

    def __init__(self, limits: JointLimits | None = None) -> None:
        self.limits = limits or JointLimits.default()
        n = len(self.limits.lower_rad)
        self.total_clipped = 0
        self.clipped_per_joint = np.zeros(n, dtype=np.int64)

    def reset_counts(self) -> None:
        self.total_clipped = 0
        self.clipped_per_joint[:] = 0

    def clip(self, commands_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(clipped copy, bool mask of the joints that were outside the limits)."""
        c = np.asarray(commands_rad, dtype=float)
        out = np.clip(c, self.limits.lower_rad, self.limits.upper_rad)
        mask = out != c
        n = int(mask.sum())
        if n:
            self.total_clipped += n
            self.clipped_per_joint += mask
        return out, mask


@dataclass(frozen=True)
class Calibration:
    """The 18 joints' servos, in joint order (``_robot.JOINT_NAMES``)."""

    joints: tuple[JointCalibration, ...]
    robot: str = "morf"
    notes: str = ""
    source: str = field(default="<memory>", compare=False)

    def __post_init__(self) -> None:
        names = tuple(j.joint for j in self.joints)
        if names != _robot.JOINT_NAMES:
            raise ValueError(f"calibration joints must be {_robot.JOINT_NAMES}, got {names}")

    # --- arrays ------------------------------------------------------------------------
    @property
    def ids(self) -> tuple[int, ...]:
        return tuple(j.id for j in self.joints)

    @property
    def directions(self) -> np.ndarray:
        return np.array([j.direction for j in self.joints], dtype=float)

    @property
    def offsets_rad(self) -> np.ndarray:
        return np.array([j.offset_rad for j in self.joints], dtype=float)

    def joint_of(self, dxl_id: int) -> str:
        """Joint name driven by servo ``dxl_id`` ('?' if none)."""
        for j in self.joints:
            if j.id == dxl_id:
                return j.joint
        return "?"

    def label(self, dxl_id: int) -> str:
        """'servo 7 (lf_ft)' for messages."""
        return f"servo {dxl_id} ({self.joint_of(dxl_id)})"

    # --- conversions (arrays in joint order) -------------------------------------------
    def joint_to_servo_rad(self, joint_rad: np.ndarray) -> np.ndarray:
        return self.offsets_rad + self.directions * np.asarray(joint_rad, dtype=float)

    def servo_to_joint_rad(self, servo_rad: np.ndarray) -> np.ndarray:
        return self.directions * (np.asarray(servo_rad, dtype=float) - self.offsets_rad)

    def joint_to_counts(self, joint_rad: np.ndarray) -> np.ndarray:
        """Goal Position counts (int64) of joint angles."""
        return ct.rad_to_counts(self.joint_to_servo_rad(joint_rad))

    def counts_to_joint(self, counts: np.ndarray) -> np.ndarray:
        """Joint angles (rad) of Present Position counts."""
        return self.servo_to_joint_rad(ct.counts_to_rad(counts))

    def servo_to_joint_rate(self, servo_value: np.ndarray) -> np.ndarray:
        """Joint velocity / torque of a servo velocity / torque (direction only)."""
        return self.directions * np.asarray(servo_value, dtype=float)

    # --- files -------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "format": FORMAT,
            "version": VERSION,
            "robot": self.robot,
            "notes": self.notes,
            "joints": {j.joint: {"id": j.id, "direction": j.direction,
                                 "offset_rad": j.offset_rad} for j in self.joints},
        }

    def save(self, path: str | Path) -> Path:
        return write_text_atomic(Path(path), json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def default(cls, ids: Sequence[int] | None = None) -> Calibration:
        """The emulator's calibration: IDs 1..18 in joint order, direction +1, offset 0."""
        ids = list(range(1, _robot.N_JOINTS + 1)) if ids is None else list(ids)
        if len(ids) != _robot.N_JOINTS:
            raise ValueError(f"need {_robot.N_JOINTS} IDs, got {len(ids)}")
        return cls(tuple(JointCalibration(n, int(i)) for n, i in zip(
            _robot.JOINT_NAMES, ids, strict=True)),
            notes="default: IDs 1..18 in joint order, direction +1, offset 0 (emulator)")

    @classmethod
    def load(cls, path: str | Path, limits: JointLimits | None = None) -> Calibration:
        """Read and validate a calibration file (:class:`UserError` on any problem)."""
        from locoadapt.io import read_input

        path = Path(path)
        raw = read_input(path, "calibration")   # a regular file, at most 1 MiB, or one line
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise UserError(f"{path}: not valid JSON (not UTF-8 text)") from None

        def unique(pairs):
            seen = set()
            for key, _ in pairs:
                if key in seen:
                    raise UserError(f"{path}: key {key!r} given twice (each field may "
                                    "appear once)")
                seen.add(key)
            return dict(pairs)

        try:
            data = json.loads(text, object_pairs_hook=unique)
        except json.JSONDecodeError as err:
            raise UserError(f"{path}: not valid JSON (line {err.lineno}: {err.msg})") from None
        except RecursionError:
            raise UserError(f"{path}: not valid JSON for a calibration (nested too deeply)"
                            ) from None
        except ValueError as err:       # e.g. an integer of more than 4300 digits
            raise UserError(f"{path}: not valid JSON ({err})") from None
        return cls.from_dict(data, source=str(path), limits=limits)

    @classmethod
    def from_dict(cls, data, source: str = "<memory>",
                  limits: JointLimits | None = None) -> Calibration:
        """Validate a parsed calibration (see the module docstring for the rules)."""
        def fail(where: str, what: str) -> UserError:
            return UserError(f"{source}: {where}: {what}")

        if not isinstance(data, dict):
            raise fail("top level", f"expected a JSON object, got {type(data).__name__}")
        unknown = sorted(set(data) - _TOP_KEYS)
        if unknown:
            raise fail(unknown[0], f"unknown field (allowed: {', '.join(sorted(_TOP_KEYS))})")
        if data.get("format") != FORMAT:
            raise fail("format", f"expected {FORMAT!r}, got {data.get('format')!r}")
        version = data.get("version")
        if not _is_int(version) or version != VERSION:
            raise fail("version", f"expected {VERSION}, got {version!r}")
        for key in ("robot", "notes"):
            if key in data and not isinstance(data[key], str):
                raise fail(key, f"expected a string, got {type(data[key]).__name__}")
        joints = data.get("joints")
        if not isinstance(joints, dict):
            raise fail("joints", "expected an object mapping joint names to servos")
        unknown = [k for k in joints if k not in _robot.JOINT_NAMES]
        if unknown:
            raise fail(f"joints.{unknown[0]}",
                       f"unknown joint (expected {_robot.JOINT_NAMES[0]} ... "
                       f"{_robot.JOINT_NAMES[-1]})")
        missing = [n for n in _robot.JOINT_NAMES if n not in joints]
        if missing:
            raise fail(f"joints.{missing[0]}", "missing joint"
                       + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""))
        seen: dict[int, str] = {}
        out = []
        for name in _robot.JOINT_NAMES:
            entry = joints[name]
            where = f"joints.{name}"
            if not isinstance(entry, dict):
                raise fail(where, f"expected an object, got {type(entry).__name__}")
            extra = sorted(set(entry) - _JOINT_KEYS)
            if extra:
                raise fail(f"{where}.{extra[0]}",
                           f"unknown field (allowed: {', '.join(sorted(_JOINT_KEYS))})")
            lacking = sorted(_JOINT_KEYS - set(entry))
            if lacking:
                raise fail(f"{where}.{lacking[0]}", "missing field")
            dxl_id = entry["id"]
            if not _is_int(dxl_id) or not 0 <= dxl_id <= 252:
                raise fail(f"{where}.id", f"expected an integer 0..252, got {dxl_id!r}")
            if dxl_id in seen:
                raise fail(f"{where}.id", f"ID {dxl_id} is already used by {seen[dxl_id]}")
            seen[dxl_id] = name
            direction = entry["direction"]
            if not _is_int(direction) or direction not in (1, -1):
                raise fail(f"{where}.direction", f"expected 1 or -1, got {direction!r}")
            offset = entry["offset_rad"]
            if (isinstance(offset, bool) or not isinstance(offset, int | float)
                    or not math.isfinite(offset)):
                raise fail(f"{where}.offset_rad", f"expected a finite number, got {offset!r}")
            if abs(offset) > MAX_OFFSET_RAD:
                raise fail(f"{where}.offset_rad",
                           f"{offset} is more than half a turn (|offset| <= pi)")
            out.append(JointCalibration(name, int(dxl_id), int(direction), float(offset)))
        cal = cls(tuple(out), robot=data.get("robot", "morf"), notes=data.get("notes", ""),
                  source=source)
        cal.check_limits(limits or JointLimits.default(), fail)
        return cal

    def check_limits(self, limits: JointLimits, fail=None) -> None:
        """Every joint's limits must map into the servo's 0..4095 position range."""
        lo = self.joint_to_counts(limits.lower_rad)
        hi = self.joint_to_counts(limits.upper_rad)
        for i, j in enumerate(self.joints):
            a, b = sorted((int(lo[i]), int(hi[i])))
            if a < 0 or b > ct.POSITION_COUNTS_PER_REV - 1:
                msg = (f"the joint limits map to servo positions {a}..{b}, outside 0..4095 "
                       f"(position mode); check offset_rad")
                if fail is None:
                    raise UserError(f"{self.source}: joints.{j.joint}.offset_rad: {msg}")
                raise fail(f"joints.{j.joint}.offset_rad", msg)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def write_default_calibration(path: str | Path) -> Path:
    """Write the emulator's default calibration (IDs 1..18, +1, 0 rad) to ``path``."""
    return Calibration.default().save(path)
