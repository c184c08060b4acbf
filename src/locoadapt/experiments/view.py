"""Watching a task: the interactive viewer, MP4 videos and PNG snapshots.

All three run the task through the episode runner (:func:`locoadapt.episode.run_episode`),
so a task looks exactly as it is run everywhere else (the course with its slow zones and
sensor noise, for instance). Without weights MORF walks the hand-made tripod pattern; with
weights the combined controller runs, with the task's modules fed.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import numpy as np

from locoadapt.assembly import assemble
from locoadapt.control.controller import ControllerConfig
from locoadapt.errors import UserError
from locoadapt.learn.weights import WeightSet
from locoadapt.robots import DEFAULT_ROBOT
from locoadapt.sim.render import VideoWriter, save_frame_png, tracking_camera
from locoadapt.sim.simulation import BatchSimulation
from locoadapt.tasks import get_task
from locoadapt.tasks.patterns import TripodController

NO_DISPLAY = (
    "no display available for the interactive viewer; use --video PATH to render an MP4 "
    "headless instead"
)


@dataclass(frozen=True)
class ViewConfig:
    """What to watch: ``task`` for ``seconds`` (None: the task's duration) at
    ``frequency_hz`` (the tripod's, or the controller's start frequency), seeded, on
    ``robot`` (a registered robot's name; weights given must be that robot's)."""

    task: str
    seconds: float | None = None
    frequency_hz: float = 0.30
    seed: int = 0
    robot: str = DEFAULT_ROBOT


def watch(cfg: ViewConfig, weights: WeightSet | None, callbacks=()) -> BatchSimulation:
    """Run one episode of ``cfg.task`` (one simulation) with ``callbacks``: the weights'
    controller with the task's modules, or without weights the hand-made tripod; returns
    the simulation in its final state."""
    task = get_task(cfg.task, cfg.robot)
    if weights is None:
        experiment = assemble(task, 1, WeightSet.zeros(robot=task.robot),
                              lambda robot, n, base, modules: TripodController(
                                  robot, n, cfg.frequency_hz))
    else:
        experiment = assemble(task, 1, weights,
                              ControllerConfig(frequency_hz=cfg.frequency_hz,
                                               n_kernels=weights.n_kernels),
                              enabled=task.uses_modules)
    n_ticks = None if cfg.seconds is None else int(round(cfg.seconds * task.control_rate_hz))
    experiment.run(np.random.default_rng(cfg.seed), n_ticks=n_ticks, channels=(),
                   callbacks=callbacks)
    return experiment.plant


class VideoCapture:
    """An episode-runner callback that films simulation 0 into an MP4 (context manager):
    renders every ``every``-th tick, plays at ``fps`` (default: real time)."""

    def __init__(self, path: Path, every: int = 2, fps: float | None = None,
                 progress: bool = False, total_frames: int | None = None):
        self.path, self.every, self.fps = Path(path), every, fps
        self.progress, self.total_frames = progress, total_frames
        self.writer: VideoWriter | None = None

    def __call__(self, sim: BatchSimulation, obs) -> None:
        if self.writer is None:
            self.writer = VideoWriter(sim, self.path, every=self.every, fps=self.fps,
                                      progress=self.progress,
                                      total_frames=self.total_frames).open()
        self.writer.capture()

    def __enter__(self) -> VideoCapture:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self.writer is not None:     # complete, or removed if the episode failed
            self.writer.__exit__(exc_type, exc, tb)


def record_video(cfg: ViewConfig, out_path: Path, weights: WeightSet | None = None,
                 progress: bool = False) -> Path:
    """Film one episode of ``cfg.task`` to ``out_path`` (MP4, real time)."""
    task = get_task(cfg.task, cfg.robot)
    seconds = task.duration_s if cfg.seconds is None else cfg.seconds
    total = int(round(seconds * task.control_rate_hz)) // 2 + 1
    with VideoCapture(out_path, progress=progress, total_frames=total) as video:
        watch(cfg, weights, callbacks=(video,))
    return Path(out_path)


def snapshot(cfg: ViewConfig, out_path: Path, weights: WeightSet | None = None) -> Path:
    """Run ``cfg.seconds`` of ``cfg.task`` and write one PNG of the last frame."""
    sim = watch(cfg, weights)
    return save_frame_png(sim, out_path)


def has_display() -> bool:
    """True if an X11 or Wayland display is configured."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def view(cfg: ViewConfig, weights: WeightSet | None = None) -> None:
    """Open the passive MuJoCo viewer and run the episode live at real time, until the
    window is closed or the episode ends. :class:`UserError` if there is no display."""
    if not has_display():
        raise UserError(NO_DISPLAY)
    import mujoco
    import mujoco.viewer

    state: dict = {}

    def show(sim: BatchSimulation, obs) -> bool:
        if "handle" not in state:
            state["data"] = data = sim.get_data(0)
            try:
                handle = mujoco.viewer.launch_passive(sim.model, data)
            except Exception as err:  # no GL / display connection refused
                raise UserError(f"{NO_DISPLAY} ({err})") from None
            cam = tracking_camera(sim.model, sim.robot.sensors.base_body)
            handle.cam.type, handle.cam.trackbodyid = cam.type, cam.trackbodyid
            handle.cam.distance, handle.cam.elevation = cam.distance, cam.elevation
            handle.cam.azimuth = cam.azimuth
            state["handle"], state["start"] = handle, time.perf_counter()
        handle, data = state["handle"], state["data"]
        if not handle.is_running():
            return True
        src = sim.get_data(0)   # copy the batch simulation's state into the viewer's MjData
        with handle.lock():
            data.qpos[:], data.qvel[:], data.ctrl[:] = src.qpos, src.qvel, src.ctrl
            data.eq_active[:] = src.eq_active
            data.time = src.time
            mujoco.mj_forward(sim.model, data)
        handle.sync()
        lag = state["start"] + sim.time_s - time.perf_counter()
        if lag > 0:
            time.sleep(lag)
        return False

    try:
        watch(cfg, weights, callbacks=(show,))
    finally:
        if "handle" in state:
            state["handle"].close()
