"""Interactive MuJoCo viewer of a task, driven live by the controller at real time.

Needs a display (X11 or Wayland); headless machines should render an MP4 instead
(:func:`locoadapt.sim.render.record_video`, CLI ``--video PATH``).
"""

from __future__ import annotations

import os
import time
from typing import TYPE_CHECKING

from locoadapt.errors import UserError

if TYPE_CHECKING:
    from locoadapt.learn.weights import WeightSet

NO_DISPLAY = (
    "no display available for the interactive viewer; use --video PATH to render an MP4 "
    "headless instead"
)


def has_display() -> bool:
    """True if an X11 or Wayland display is configured."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def view(task_name: str, frequency_hz: float = 0.3, weights: WeightSet | None = None,
         duration_s: float | None = None) -> None:
    """Open the passive MuJoCo viewer on task ``task_name``'s scene and run MORF live.

    The hand-made tripod pattern drives the robot by default, or the
    LocomotionController with ``weights``. Runs at real time (60 Hz control ticks) until the
    window is closed, or for ``duration_s`` if given. :class:`UserError` if there is no
    display.
    """
    if not has_display():
        raise UserError(NO_DISPLAY)
    from locoadapt.sim.render import make_policy, tracking_camera
    from locoadapt.sim.simulation import BatchSimulation
    from locoadapt.tasks import get_task

    task = get_task(task_name)
    sim = BatchSimulation(task.build_model(), 1)
    policy = make_policy(task, sim, frequency_hz, weights)
    obs = sim.reset()
    data = sim.get_data(0)
    try:
        import mujoco
        import mujoco.viewer

        handle = mujoco.viewer.launch_passive(sim.model, data)
    except Exception as err:  # no GL / display connection refused
        raise UserError(f"{NO_DISPLAY} ({err})") from None
    cam = tracking_camera(sim.model)
    with handle:
        handle.cam.type = cam.type
        handle.cam.trackbodyid = cam.trackbodyid
        handle.cam.distance, handle.cam.elevation = cam.distance, cam.elevation
        handle.cam.azimuth = cam.azimuth
        start = time.perf_counter()
        while handle.is_running():
            if duration_s is not None and sim.time_s >= duration_s:
                break
            obs = sim.step(policy(obs))
            # copy the batch simulation's state into the viewer's MjData
            src = sim.get_data(0)
            with handle.lock():
                data.qpos[:], data.qvel[:], data.ctrl[:] = src.qpos, src.qvel, src.ctrl
                data.eq_active[:] = src.eq_active
                data.time = src.time
                mujoco.mj_forward(sim.model, data)
            handle.sync()
            lag = start + sim.time_s - time.perf_counter()
            if lag > 0:
                time.sleep(lag)
