"""Replay recordings: what a trial looked like, at 30 Hz, for :mod:`locoadapt.replay.page`.

One format for the simulation and the real robot (``docs/replay.md`` documents it):
``recording.npz``, a zip-deflated NumPy archive with

- ``meta``: a JSON string: ``format`` ("locoadapt-recording"), ``version`` (1), ``robot``,
  ``joint_names``, ``rate_hz``, ``scene`` (``{"kind": "course", "layout": {...}}`` or
  ``{"kind": "task", "task": "walk"}``), ``modules`` (module names, in the order of the
  ``module_output`` columns) and ``trials``: one entry per trial (``key``, ``controller``,
  ``trial``, ``status``, ``reason``, ``finished_at_s``, ``source`` "simulation" or "run log",
  ``body_pose`` "recorded" or "fixed" (a log without the body's pose));
- per trial ``KEY`` (``t0``, ``t1``, ...), arrays over its F frames:
  ``KEY.time_s`` (F,), ``KEY.body_pos`` (F, 3) the base position (m, the root free joint),
  ``KEY.rpy`` (F, 3) roll, pitch, yaw (rad, ZYX Tait-Bryan, yaw continuous),
  ``KEY.joint_pos`` (F, J) the joint angles (rad, in ``joint_names`` order), and the plotted
  channels (NaN where unknown): ``frequency_hz``, ``tracking_error`` (rad, the DIL's delayed
  comparison where recorded, else raw), ``heading_error`` (rad), ``module_output`` (F, M),
  ``motor_performance``, ``progress_m`` (m along the course path), ``section`` (int,
  index into the layout's sections; -1 none).

The body pose and the joint angles fix every body's pose (the page runs MuJoCo's forward
kinematics of the MJCF tree). A course run records them with :class:`PoseRecorder`, an
episode callback; a ``locoadapt run`` CSV log is read by :func:`from_run_log`.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt.angles import wrap_angle
from locoadapt.errors import UserError
from locoadapt.io import atomic_path

FORMAT = "locoadapt-recording"
VERSION = 1
RECORDING_FILE = "recording.npz"
REPLAY_RATE_HZ = 30.0
"""Frames per second of a recording (every second 60 Hz control tick)."""
CHANNELS = ("frequency_hz", "tracking_error", "heading_error", "module_output",
            "motor_performance", "progress_m", "section")
"""The plotted channels of a trial, besides its pose."""


@dataclass
class TrialTrack:
    """One trial's frames (see the module docstring for the fields and units)."""

    controller: str
    trial: int
    time_s: np.ndarray
    body_pos: np.ndarray
    rpy: np.ndarray
    joint_pos: np.ndarray
    channels: dict[str, np.ndarray] = field(default_factory=dict)
    status: str = "completed"
    reason: str | None = None
    finished_at_s: float | None = None
    source: str = "simulation"
    body_pose: str = "recorded"

    @property
    def n_frames(self) -> int:
        return int(self.time_s.shape[0])

    @property
    def label(self) -> str:
        return f"{self.controller} #{self.trial}"


@dataclass
class Recording:
    """Trials of one scene, with the robot's joint names and the scene description."""

    robot: str
    joint_names: tuple[str, ...]
    scene: dict[str, Any]
    trials: list[TrialTrack]
    modules: tuple[str, ...] = ()
    rate_hz: float = REPLAY_RATE_HZ

    def meta(self) -> dict[str, Any]:
        return {"format": FORMAT, "version": VERSION, "robot": self.robot,
                "joint_names": list(self.joint_names), "rate_hz": self.rate_hz,
                "scene": self.scene, "modules": list(self.modules),
                "trials": [{"key": f"t{k}", "controller": t.controller, "trial": t.trial,
                            "status": t.status, "reason": t.reason,
                            "finished_at_s": t.finished_at_s, "source": t.source,
                            "body_pose": t.body_pose} for k, t in enumerate(self.trials)]}

    def save(self, path: Path) -> Path:
        """Write ``path`` atomically (float32 arrays, zip-deflated)."""
        arrays: dict[str, np.ndarray] = {"meta": np.array(json.dumps(self.meta()))}
        for k, t in enumerate(self.trials):
            arrays[f"t{k}.time_s"] = np.asarray(t.time_s, np.float64)
            for name in ("body_pos", "rpy", "joint_pos"):
                arrays[f"t{k}.{name}"] = np.asarray(getattr(t, name), np.float32)
            for name, v in t.channels.items():
                arrays[f"t{k}.{name}"] = np.asarray(
                    v, np.int16 if name == "section" else np.float32)
        with atomic_path(path) as tmp, tmp.open("wb") as f:
            np.savez_compressed(f, **arrays)
        return path


def rpy_to_quat(rpy: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) of ZYX Tait-Bryan (roll, pitch, yaw), the
    inverse of :func:`locoadapt.sim.sensors.quat_to_rpy`."""
    r, p, y = (np.asarray(rpy)[..., i] / 2 for i in range(3))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], axis=-1)


class PoseRecorder:
    """Episode callback (``(sim, obs)``, see :func:`locoadapt.episode.run_episode`) that keeps
    every ``every``-th tick's true base position, attitude and joint angles of every
    simulation (float32; 60 Hz control / 2 = 30 frames per second), and the plant's robot."""

    def __init__(self, every: int = 2):
        self.every = int(every)
        self.robot: Any = None
        self.ticks: list[int] = []
        self.time_s: list[float] = []
        self._frames: list[np.ndarray] = []

    def __call__(self, sim: Any, obs: Any) -> None:
        tick = int(sim.tick)
        if self.robot is None:
            self.robot = getattr(sim, "robot", None)
        if tick % self.every:
            return
        self.ticks.append(tick)
        self.time_s.append(float(sim.time_s))
        self._frames.append(np.concatenate(
            [obs.body_pos, np.stack([obs.roll, obs.pitch, obs.yaw], axis=1), obs.joint_pos],
            axis=1).astype(np.float32))

    def frames(self) -> np.ndarray:
        """(n_sims, F, 6 + J): body position, roll pitch yaw, joint angles."""
        if not self._frames:
            return np.zeros((0, 0, 0), np.float32)
        return np.stack(self._frames, axis=1)


def _module_leg_output(signals: np.ndarray) -> np.ndarray:
    """(n, M) one value per module from the (n, M, L) module signals: the leg entry of
    largest magnitude, with its sign (the pathway's signal times that leg's gain)."""
    s = np.asarray(signals, dtype=float)
    idx = np.argmax(np.abs(s), axis=2)[..., None]
    return np.take_along_axis(s, idx, axis=2)[..., 0]


MODULE_OUTPUT_CHANNEL = {"module_output": lambda s: _module_leg_output(s["signals"])}
"""A recorder channel (name -> function of the tick sample) of the modules' outputs, one
value per module; the course records it for the replay's module plot."""


def tracks_from_course(run: Any) -> list[TrialTrack]:
    """The trials of a course run (:class:`~locoadapt.experiments.course.CourseRun` with
    its ``poses``) as tracks, each up to its finish (or its instability; a trial with
    fewer than 2 finite frames is left out)."""
    poses: PoseRecorder | None = getattr(run, "poses", None)
    if poses is None:
        return []
    return tracks_from_episode(run.label, poses, run.result, run.end_tick)


def tracks_from_episode(label: str, poses: PoseRecorder, res: Any,
                        end_tick: Sequence[int] | np.ndarray | None = None
                        ) -> list[TrialTrack]:
    """The simulations of one episode (an :class:`~locoadapt.episode.EpisodeResult`
    ``res``, its poses recorded by ``poses``) as tracks of the controller ``label``, each
    up to ``end_tick`` (default ``res.end_tick``) or its instability; a simulation with
    fewer than 2 finite frames is left out. The module outputs come from the recorder's
    ``module_output`` channel, else from its module ``signals``."""
    if not poses.ticks:
        return []
    rec = res.recording
    end_tick = res.end_tick if end_tick is None else end_tick
    frames = poses.frames()
    ticks = np.asarray(poses.ticks)
    t_all = np.asarray(poses.time_s)
    sample = np.clip(ticks - 1, 0, rec.n_recorded - 1)      # sample k: after tick k + 1
    tracks = []
    for i in range(frames.shape[0]):
        end = int(end_tick[i])
        keep = ticks <= end
        if res.unstable[i] and np.isfinite(res.unstable_at_s[i]):
            keep &= t_all <= res.unstable_at_s[i]
        keep &= np.isfinite(frames[i]).all(axis=1)
        if keep.sum() < 2:          # nothing to replay (unstable from the start)
            continue
        s = sample[keep]

        def ch(name: str, s=s, i=i) -> np.ndarray | None:
            return rec[name][i, s] if name in rec else None

        track_err = ch("tracking_error_delayed")
        if track_err is None:
            track_err = ch("tracking_error")
        desired, yaw = ch("desired_heading"), ch("yaw")
        module_out = ch("module_output")
        if module_out is None and "signals" in rec and rec["signals"].ndim == 4:
            module_out = _module_leg_output(rec["signals"][i, s])
        chans = {"frequency_hz": ch("frequency_hz"), "tracking_error": track_err,
                 "heading_error": None if desired is None or yaw is None
                 else wrap_angle(desired - yaw),
                 "module_output": module_out,
                 "motor_performance": ch("motor_performance"),
                 "progress_m": ch("progress_m"), "section": ch("section")}
        f = frames[i, keep]
        fin = float(res.finished_at_s[i])
        status = ("unstable" if res.unstable[i] else "completed" if math.isfinite(fin)
                  else "unfinished")
        tracks.append(TrialTrack(
            controller=label, trial=i, time_s=t_all[keep], body_pos=f[:, :3],
            rpy=f[:, 3:6], joint_pos=f[:, 6:],
            channels={k: v for k, v in chans.items() if v is not None}, status=status,
            reason=res.instability(i), finished_at_s=fin if math.isfinite(fin) else None))
    return tracks


def course_recording(runs: Mapping[str, Any], layout: Any, robot: Any,
                     modules: Sequence[str]) -> Recording:
    """The recording of a course output: every trial of every controller; ``modules``: the
    course's modules (the ``module_output`` columns kept, of the registered modules')."""
    from locoadapt.tasks import module_names

    tracks = [t for run in runs.values() for t in tracks_from_course(run)]
    registered = module_names()
    keep = [registered.index(m) for m in modules]
    for t in tracks:
        out = t.channels.get("module_output")
        if out is not None and out.shape[1] == len(registered):
            t.channels["module_output"] = np.ascontiguousarray(out[:, keep])
    return Recording(robot=robot.name, joint_names=tuple(robot.joint_names),
                     scene={"kind": "course", "layout": json.loads(json.dumps(layout.to_json()))},
                     trials=tracks,
                     modules=tuple(modules))


# ---------------------------------------------------------------------- reading
def load_recording(path: Path) -> Recording:
    """Read a ``recording.npz`` (one :class:`UserError` naming the file and what is wrong)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise UserError(f"recording {path}: no such file") from None
    except (OSError, ValueError, EOFError) as err:
        raise UserError(f"recording {path}: not a readable NumPy archive ({err})") from None
    try:
        meta = json.loads(str(data["meta"]))
    except (KeyError, ValueError):
        raise UserError(f"recording {path}: field 'meta': expected a JSON string") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise UserError(f"recording {path}: field 'format': expected {FORMAT!r}")
    if meta.get("version") != VERSION:
        raise UserError(f"recording {path}: field 'version': expected {VERSION}, got "
                        f"{meta.get('version')!r}")
    joints = tuple(meta.get("joint_names") or ())
    tracks = []
    for k, t in enumerate(meta.get("trials") or []):
        key = t.get("key", f"t{k}")
        try:
            time_s = np.asarray(data[f"{key}.time_s"], float)
            body, rpy, jp = (np.asarray(data[f"{key}.{n}"], float)
                             for n in ("body_pos", "rpy", "joint_pos"))
        except KeyError as err:
            raise UserError(f"recording {path}: trial {key}: missing array {err}") from None
        f = time_s.shape[0]
        if body.shape != (f, 3) or rpy.shape != (f, 3) or jp.shape != (f, len(joints)):
            raise UserError(f"recording {path}: trial {key}: expected body_pos (F, 3), rpy "
                            f"(F, 3), joint_pos (F, {len(joints)}) for F = {f} frames")
        chans = {n: np.asarray(data[f"{key}.{n}"]) for n in CHANNELS if f"{key}.{n}" in data}
        tracks.append(TrialTrack(
            controller=str(t.get("controller", "?")), trial=int(t.get("trial", k)),
            time_s=time_s, body_pos=body, rpy=rpy, joint_pos=jp, channels=chans,
            status=str(t.get("status", "completed")), reason=t.get("reason"),
            finished_at_s=t.get("finished_at_s"), source=str(t.get("source", "simulation")),
            body_pose=str(t.get("body_pose", "recorded"))))
    return Recording(robot=str(meta.get("robot", "MORF")), joint_names=joints,
                     scene=meta.get("scene") or {"kind": "task", "task": "walk"},
                     trials=tracks, modules=tuple(meta.get("modules") or ()),
                     rate_hz=float(meta.get("rate_hz", REPLAY_RATE_HZ)))


BODY_POSE_COLUMNS = (("body_x", "body_y", "body_z"), ("roll", "pitch", "yaw"))
"""Run-log columns with the body's pose (m; rad, ZYX). Without them, or with NaN in every
row (a servo bus alone does not measure the pose), the body stays level at the scene's
start position and the legs move (``body_pose`` "fixed"); NaN in some rows only (a pose
source that started late or dropped out) is filled from the nearest rows with a pose
(linear in time between two, held before the first and after the last)."""


def _fill_pose(time_s: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``pose`` (F, C) with its non-finite rows interpolated in time from the finite ones."""
    ok = np.isfinite(pose).all(axis=1)
    if ok.all():
        return pose
    return np.stack([np.interp(time_s, time_s[ok], pose[ok, c])
                     for c in range(pose.shape[1])], axis=1)


def from_run_log(path: Path, robot: Any, base_pos_m: Sequence[float]) -> Recording:
    """A ``locoadapt run --log`` CSV as a recording of one trial (every second row, by
    ``tick``): joint angles from the ``pos_<joint>`` columns, the body pose from
    :data:`BODY_POSE_COLUMNS` where the log has them (else level at ``base_pos_m``), the
    CPG frequency and the tracking error (mean |cmd - pos| over the joints, raw)."""
    try:
        with Path(path).open(newline="") as f:
            rows = list(csv.DictReader(f))
    except FileNotFoundError:
        raise UserError(f"run log {path}: no such file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise UserError(f"run log {path}: not a readable CSV file ({err})") from None
    if not rows:
        raise UserError(f"run log {path}: expected a header and at least one row")
    names = robot.joint_names
    need = ["tick", "time_s", *(f"pos_{n}" for n in names)]
    missing = [c for c in need if c not in rows[0]]
    if missing:
        raise UserError(f"run log {path}: missing column(s) {', '.join(missing[:4])}"
                        f"{' ...' if len(missing) > 4 else ''} (expected a locoadapt run log)")

    def col(name: str, rows=rows) -> np.ndarray:
        try:
            return np.array([float(r[name]) for r in rows])
        except (TypeError, ValueError):
            raise UserError(f"run log {path}: column {name!r}: expected numbers") from None

    tick = col("tick").astype(int)
    keep = tick % 2 == 0
    rows = [r for r, k in zip(rows, keep, strict=True) if k]
    time_s = col("time_s", rows)
    jp = np.stack([col(f"pos_{n}", rows) for n in names], axis=1)
    have_pose = all(c in rows[0] for group in BODY_POSE_COLUMNS for c in group)
    if have_pose:
        pose = np.stack([col(c, rows) for group in BODY_POSE_COLUMNS for c in group], axis=1)
        have_pose = bool(np.isfinite(pose).all(axis=1).any())
    if have_pose:
        pose = _fill_pose(time_s, pose)
        body, rpy = pose[:, :3], pose[:, 3:]
    else:
        body = np.tile(np.asarray(base_pos_m, float), (len(rows), 1))
        rpy = np.zeros((len(rows), 3))
    chans: dict[str, np.ndarray] = {}
    if "frequency_hz" in rows[0]:
        chans["frequency_hz"] = col("frequency_hz", rows)
    if all(f"cmd_{n}" in rows[0] for n in names):
        cmd = np.stack([col(f"cmd_{n}", rows) for n in names], axis=1)
        chans["tracking_error"] = np.mean(np.abs(cmd - jp), axis=1)
    status = "completed"
    reason = None
    if "safe_state" in rows[0] and rows[-1]["safe_state"] != "ok":
        status, reason = "unfinished", f"the plant ended in safe state {rows[-1]['safe_state']}"
    track = TrialTrack(controller=Path(path).stem, trial=0, time_s=time_s, body_pos=body,
                       rpy=rpy, joint_pos=jp, channels=chans, status=status, reason=reason,
                       source="run log", body_pose="recorded" if have_pose else "fixed")
    return Recording(robot=robot.name, joint_names=tuple(names),
                     scene={"kind": "task", "task": "walk"}, trials=[track])
