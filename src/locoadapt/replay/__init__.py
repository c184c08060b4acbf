"""Browser replay of course trials and robot runs (``locoadapt replay``).

- :mod:`~locoadapt.replay.recording`: the recording format (``recording.npz``, 30 Hz body
  pose, joint angles and the plotted channels), written by course runs, and the reader of
  ``locoadapt run`` CSV logs;
- :mod:`~locoadapt.replay.scene`: the 3D scene and the robot's kinematic tree from the MJCF;
- :mod:`~locoadapt.replay.page`: one self-contained offline HTML page (three.js inline).

:func:`write_course_replay` is what a course output writes, :func:`write_episode_replay`
what an evaluate output writes; :func:`replay` is the command.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from locoadapt.errors import UserError
from locoadapt.replay.recording import (
    MODULE_OUTPUT_CHANNEL,
    RECORDING_FILE,
    PoseRecorder,
    Recording,
    TrialTrack,
    course_recording,
    from_run_log,
    load_recording,
    tracks_from_episode,
)

REPLAY_FILE = "replay.html"

__all__ = ["MODULE_OUTPUT_CHANNEL", "RECORDING_FILE", "REPLAY_FILE", "PoseRecorder",
           "Recording", "TrialTrack", "find_source", "replay", "select_trials",
           "write_course_replay", "write_episode_replay", "write_replay_page"]


def select_trials(recording: Recording, trials: Sequence[int] | None) -> list[TrialTrack]:
    """Trials ``trials`` (indices within each controller; default: each controller's first
    recorded trial) of every controller of ``recording``, in recording order."""
    if not trials:
        firsts: dict[str, TrialTrack] = {}
        for t in recording.trials:
            firsts.setdefault(t.controller, t)
        if firsts:
            return list(firsts.values())
    wanted = [0] if not trials else list(trials)
    out = [t for t in recording.trials if t.trial in wanted]
    if not out:
        have = sorted({t.trial for t in recording.trials})
        span = f"{have[0]}-{have[-1]}" if have else "none"
        raise UserError(f"--trial {' '.join(map(str, wanted))}: the recording has trials {span}")
    return out


def _sections(recording: Recording) -> list[dict[str, Any]]:
    layout = recording.scene.get("layout") if recording.scene.get("kind") == "course" else None
    return [{"name": s["name"], "start_m": s["start_m"], "end_m": s["end_m"]}
            for s in (layout or {}).get("sections", [])]


def write_replay_page(path: Path, recording: Recording, tracks: Sequence[TrialTrack],
                      robot: Any, title: str) -> Path:
    """The offline HTML page of ``tracks`` (in the scene of ``recording``)."""
    from locoadapt.replay.page import write_page
    from locoadapt.replay.scene import export_scene, scene_model

    scene = export_scene(scene_model(recording, robot), robot)
    return write_page(path, recording, tracks, scene, title, _sections(recording))


def write_course_replay(out: Path, runs: Mapping[str, Any], layout: Any) -> list[Path]:
    """A course output's ``recording.npz`` (every trial) and ``replay.html`` (the first
    recorded trial of each controller; ``replay.html#c=DIL`` shows one controller). Nothing is
    written when the runs recorded no poses."""
    first = next(iter(runs.values()), None)
    poses = getattr(first, "poses", None)
    if poses is None or poses.robot is None:
        return []
    robot = poses.robot
    rec = course_recording(runs, layout, robot, [m.name for m in layout.course_modules()])
    if not rec.trials:
        return []
    written = [rec.save(out / RECORDING_FILE)]
    written.append(write_replay_page(out / REPLAY_FILE, rec, select_trials(rec, None), robot,
                                     f"locoadapt replay: {out.name}"))
    return written


def write_episode_replay(out: Path, task: str,
                         runs: Mapping[str, tuple[PoseRecorder, Any, Sequence[str]]],
                         robot: Any, title: str) -> list[Path]:
    """``recording.npz`` (every simulation of every run) and ``replay.html`` (the first
    simulation of each run) of episodes of the task ``task`` in ``out``: ``runs`` maps a
    label (e.g. evaluate's "with", "without_steer") to its poses, its
    :class:`~locoadapt.episode.EpisodeResult` and the names of its enabled modules (the
    others' outputs are 0: their pathways run, their weights are zero). A simulation that
    did not go unstable ran its whole episode ("completed"). Nothing is written when no
    poses were recorded."""
    from locoadapt.tasks import registered_modules

    names = [m.name for m in registered_modules()]
    tracks = []
    for label, (poses, result, enabled) in runs.items():
        off = [k for k, n in enumerate(names) if n not in enabled]
        for t in tracks_from_episode(label, poses, result):
            if t.status == "unfinished":        # no finish line: it ran its whole episode
                t.status = "completed"
            if "module_output" in t.channels:
                t.channels["module_output"][:, off] = 0.0
            tracks.append(t)
    if not tracks:
        return []
    rec = Recording(robot=robot.name, joint_names=tuple(robot.joint_names),
                    scene={"kind": "task", "task": task}, trials=tracks,
                    modules=tuple(names))
    written = [rec.save(out / RECORDING_FILE)]
    written.append(write_replay_page(out / REPLAY_FILE, rec, select_trials(rec, None), robot,
                                     title))
    return written


def find_source(path: Path) -> Path:
    """The recording or run log that ``locoadapt replay PATH`` reads: ``PATH`` itself (a
    ``.npz`` recording or a ``.csv`` run log), else ``PATH/recording.npz``, else
    ``PATH/course/recording.npz`` (a ``reproduce`` output), else the one ``.csv`` run log in
    ``PATH``."""
    path = Path(path)
    if path.is_file():
        if path.suffix not in (".npz", ".csv"):
            raise UserError(f"RUN_DIR {path}: expected a run folder, a {RECORDING_FILE} or a "
                            "run log (.csv)")
        return path
    if not path.is_dir():
        raise UserError(f"RUN_DIR {path}: no such file or folder")
    for cand in (path / RECORDING_FILE, path / "course" / RECORDING_FILE):
        if cand.is_file():
            return cand
    logs = sorted(p for p in path.glob("*.csv") if _is_run_log(p))
    if len(logs) == 1:
        return logs[0]
    if logs:
        raise UserError(f"RUN_DIR {path}: {len(logs)} run logs ({', '.join(p.name for p in logs)}"
                        "): name one")
    raise UserError(f"RUN_DIR {path}: no {RECORDING_FILE} (a course or reproduce output "
                    "made by this version) and no run log (.csv from locoadapt run --log)")


def _is_run_log(path: Path) -> bool:
    try:
        with path.open() as f:
            head = f.readline()
    except (OSError, UnicodeDecodeError):
        return False
    return head.startswith("tick,time_s")


def replay(source: Path, out: Path | None, trials: Sequence[int] | None,
           robot: Any = None) -> Path:
    """``locoadapt replay``: the page of ``source`` (see :func:`find_source`), written to
    ``out`` (default: ``replay.html`` beside the recording, ``LOG.html`` beside a log).
    ``robot``: a spec or registered name; None: the robot the recording names (a run log
    names none: the default robot)."""
    from locoadapt.replay.scene import root_qpos0, scene_model
    from locoadapt.robots import get_robot, resolve_robot, robot_names

    src = find_source(source)
    if src.suffix == ".csv":
        robot = resolve_robot(robot)
        walk = Recording(robot=robot.name, joint_names=tuple(robot.joint_names),
                         scene={"kind": "task", "task": "walk"}, trials=[])
        rec = from_run_log(src, robot, root_qpos0(scene_model(walk, robot), robot))
        default_out = src.with_suffix(".html")
    else:
        rec = load_recording(src)
        if robot is None:
            if rec.robot not in robot_names():
                raise UserError(f"recording {src}: field 'robot': expected a registered robot "
                                f"({', '.join(robot_names())}), got {rec.robot!r}")
            robot = get_robot(rec.robot)
        robot = resolve_robot(robot)
        if tuple(rec.joint_names) != tuple(robot.joint_names):
            raise UserError(f"recording {src}: field 'joint_names': expected the "
                            f"{robot.name}'s {len(robot.joint_names)} joints")
        default_out = src.parent / REPLAY_FILE
    tracks = select_trials(rec, trials)
    target = Path(out) if out is not None else default_out
    if out is None:
        from locoadapt.paths import check_output_file

        check_output_file(target, "--out (default)", (".html",))
    return write_replay_page(target, rec, tracks, robot, f"locoadapt replay: {src.parent.name}"
                             f"/{src.name}")
