"""Offscreen rendering of a :class:`~locoadapt.sim.simulation.BatchSimulation`: MP4 videos
and PNG stills, with a tracking camera that follows the robot's base.

Rendering needs an OpenGL context without a display: set ``MUJOCO_GL=egl`` (GPU or Mesa
EGL) or ``MUJOCO_GL=osmesa`` (software) *before* ``mujoco`` is imported; the Makefile and
the tests do. MP4 writing needs the optional extra ``locoadapt[video]`` (imageio +
imageio-ffmpeg). Both problems are reported as one-line :class:`~locoadapt.errors.UserError`.

Typical use::

    sim = BatchSimulation(model, 1)
    with VideoWriter(sim, "walk.mp4") as video:     # 640x480, 30 fps (every 2nd 60 Hz tick)
        for _ in range(n_ticks):
            sim.step(commands)
            video.capture()                       # renders on every ``every``-th call
"""

from __future__ import annotations

import contextlib
import copy
import gc
import os
import shutil
import sys
import tempfile
import warnings
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from locoadapt import signals
from locoadapt.errors import OutputError, UserError, install_hint, output_error
from locoadapt.io import atomic_path

if TYPE_CHECKING:
    from locoadapt.sim.simulation import BatchSimulation

DEFAULT_WIDTH = 640
DEFAULT_HEIGHT = 480
DEFAULT_EVERY = 2
"""Render every 2nd control tick: 30 fps at the 60 Hz control rate."""

CAMERA_DISTANCE_M = 1.1
CAMERA_ELEVATION_DEG = -25.0
CAMERA_AZIMUTH_DEG = 135.0
"""Tracking camera: behind-left of the robot, which walks along +x."""

_GL_HINT = (
    "install EGL or OSMesa (apt-get install libegl1 libgl1-mesa-dri, or libosmesa6): with "
    "MUJOCO_GL unset and no display locoadapt picks EGL, else OSMesa; or set MUJOCO_GL=egl "
    "/ osmesa before starting Python"
)


def tracking_camera(
    model: mujoco.MjModel,
    body: str = "base",
    distance_m: float = CAMERA_DISTANCE_M,
    elevation_deg: float = CAMERA_ELEVATION_DEG,
    azimuth_deg: float = CAMERA_AZIMUTH_DEG,
) -> mujoco.MjvCamera:
    """A free camera of type TRACKING that follows ``body`` at a fixed distance."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = model.body(body).id
    cam.distance = distance_m
    cam.elevation = elevation_deg
    cam.azimuth = azimuth_deg
    cam.lookat[:] = 0.0
    return cam


def make_renderer(
    model: mujoco.MjModel, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT
) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` of ``width`` x ``height``; :class:`UserError` with the fix if no
    OpenGL context can be created. Enlarges the model's offscreen buffer when needed."""
    if width < 1 or height < 1:
        raise ValueError(f"render size must be positive, got {width}x{height}")
    vis = model.vis.global_
    if width > vis.offwidth or height > vis.offheight:
        model = copy.copy(model)
        model.vis.global_.offwidth = max(width, vis.offwidth)
        model.vis.global_.offheight = max(height, vis.offheight)
    backend = os.environ.get("MUJOCO_GL") or "unset"
    # a GL back end that failed once is not tried again: a second attempt after a failed
    # GLFW initialisation aborts the process ("recursive initialization", exit 134)
    if not rendering_available():
        raise UserError(f"cannot render (no OpenGL context, MUJOCO_GL={backend}); {_GL_HINT}")
    try:
        with warnings.catch_warnings():     # glfw warns (stderr) before failing
            warnings.simplefilter("ignore")
            return mujoco.Renderer(model, height=height, width=width)
    except Exception as err:  # the GL back ends raise various types
        _RENDERING[:] = [False]
        raise UserError(
            f"cannot render (no OpenGL context, MUJOCO_GL={backend}: {err}); {_GL_HINT}"
        ) from None


_RENDERING: list[bool] = []


def rendering_available() -> bool:
    """True if this process can render offscreen (probed once, with an 8 x 8 renderer of
    an empty model, closed at once)."""
    if not _RENDERING:
        # a context that fails half-way complains again from its __del__: keep it quiet;
        # Ctrl-C is held back meanwhile (and raised after the probe), since a
        # KeyboardInterrupt raised inside such a __del__ would vanish into the silent hook
        with signals.deferred():
            hook, sys.unraisablehook = sys.unraisablehook, lambda unraisable: None
            try:
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        model = mujoco.MjModel.from_xml_string("<mujoco/>")
                        mujoco.Renderer(model, height=8, width=8).close()
                    ok = True
                except Exception:  # the GL back ends raise various types
                    ok = False
                gc.collect()
            finally:
                sys.unraisablehook = hook
            _RENDERING.append(ok)
    return _RENDERING[0]


def require_rendering(option: str) -> None:
    """:class:`UserError` naming ``option`` (e.g. ``--video``) if this process cannot
    render: checked before a command simulates anything, not after."""
    if not rendering_available():
        backend = os.environ.get("MUJOCO_GL") or "unset"
        raise UserError(f"{option}: cannot render (no OpenGL context, MUJOCO_GL={backend}); "
                        f"{_GL_HINT}")


def _imageio() -> Any:
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (the ffmpeg binary for MP4)
    except ImportError:
        raise UserError(
            "writing MP4 video needs imageio and imageio-ffmpeg: install the extra "
            f"with {install_hint('video')}"
        ) from None
    return imageio


class VideoWriter:
    """Renders one simulation of a batch to an MP4 file (context manager).

    Args:
        sim: the batch simulation.
        path: output ``.mp4`` path (parent folders are created). Frames go to a
            temporary file beside it, renamed to ``path`` by :meth:`close`; :meth:`abort`
            (or leaving the ``with`` block by an exception) removes it instead, so a video
            is either complete or absent.
        sim_index: which simulation of the batch to film.
        every: render on every ``every``-th :meth:`capture` call (control tick).
        width, height: frame size in pixels (even numbers, for H.264).
        fps: frame rate of the file; default ``control_rate_hz / every`` (real time).
        camera: a ``mujoco.MjvCamera``; default :func:`tracking_camera` on ``base``.
        progress: show a ``rich`` progress bar (if ``rich`` is installed).
        total_frames: expected frame count, for the progress bar.
    """

    def __init__(
        self,
        sim: BatchSimulation,
        path: Path | str,
        *,
        sim_index: int = 0,
        every: int = DEFAULT_EVERY,
        width: int = DEFAULT_WIDTH,
        height: int = DEFAULT_HEIGHT,
        fps: float | None = None,
        camera: mujoco.MjvCamera | None = None,
        progress: bool = False,
        total_frames: int | None = None,
    ):
        if not 0 <= sim_index < sim.n_sims:
            raise ValueError(f"sim_index {sim_index} out of range for {sim.n_sims} simulations")
        if every < 1:
            raise ValueError(f"every must be >= 1, got {every}")
        if width % 2 or height % 2:
            raise ValueError(f"video size must be even for H.264, got {width}x{height}")
        self.sim = sim
        self.path = Path(path)
        self.sim_index = sim_index
        self.every = every
        self.width, self.height = width, height
        self.fps = fps if fps is not None else sim.timing.control_rate_hz / every
        self.camera = camera or tracking_camera(sim.model, sim.robot.sensors.base_body)
        self.progress = progress
        self.total_frames = total_frames
        self.frames = 0
        self._calls = 0
        self._renderer: mujoco.Renderer | None = None
        self._writer: Any = None
        self._partial: Path | None = None
        self._bar: Any = None
        self._task: Any = None

    # ------------------------------------------------------------------ lifecycle
    def open(self) -> VideoWriter:
        imageio = _imageio()
        self._renderer = make_renderer(self.sim.model, self.width, self.height)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.stem}.",
                                   suffix=self.path.suffix or ".mp4")
        os.close(fd)
        self._partial = Path(tmp)
        try:
            self._writer = imageio.get_writer(
                str(self._partial), format="FFMPEG", mode="I", fps=self.fps, codec="libx264",
                pixelformat="yuv420p", macro_block_size=1, quality=7,
                ffmpeg_log_level="quiet",   # its failures become one OutputError line
            )
        except BaseException:
            self.abort()
            raise
        if self.progress:
            self._start_progress()
        return self

    def close(self) -> None:
        """Finish the file and move it to :attr:`path`."""
        self._finish(keep=True)

    def abort(self) -> None:
        """Stop writing and remove the unfinished file."""
        self._finish(keep=False)

    def _finish(self, keep: bool) -> None:
        if self._writer is not None:
            writer, self._writer = self._writer, None
            try:
                writer.close()
                if keep and self._partial is not None:
                    _check_video_file(self._partial, self.path)
            except BaseException as exc:
                keep = False            # an unfinished file is removed below
                if isinstance(exc, OSError):
                    raise output_error(self.path, exc) from exc
                raise
            finally:
                self._finish_files(keep)
        else:
            self._finish_files(keep)

    def _finish_files(self, keep: bool) -> None:
        if self._partial is not None:
            tmp, self._partial = self._partial, None
            if keep:
                os.chmod(tmp, 0o644)
                os.replace(tmp, self.path)
            else:
                with contextlib.suppress(OSError):
                    tmp.unlink()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._bar is not None:
            self._bar.stop()
            self._bar = None

    def __enter__(self) -> VideoWriter:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    # ------------------------------------------------------------------ frames
    def capture(self) -> bool:
        """Call once per control tick; renders and writes a frame on every ``every``-th
        call (the first call included). Returns True if a frame was written."""
        write = self._calls % self.every == 0
        self._calls += 1
        if write:
            self.write_frame()
        return write

    def render(self) -> np.ndarray:
        """The current view of the filmed simulation, (height, width, 3) uint8."""
        if self._renderer is None:
            raise RuntimeError("VideoWriter is not open (use it as a context manager)")
        return render_frame(self._renderer, self.sim.get_data(self.sim_index), self.camera)

    def write_frame(self) -> None:
        """Render now and append the frame to the file."""
        if self._writer is None:
            raise RuntimeError("VideoWriter is not open (use it as a context manager)")
        try:
            self._writer.append_data(self.render())
        except OSError as exc:          # the encoder's pipe: ffmpeg died (a full disk)
            raise OutputError(f"cannot write {self.path} (the video encoder stopped"
                              f"{_disk_hint(self.path)})") from exc
        self.frames += 1
        if self._bar is not None:
            self._bar.update(self._task, advance=1)

    def _start_progress(self) -> None:
        try:
            from rich.progress import Progress
        except ImportError:
            return
        self._bar = Progress(transient=True)
        self._task = self._bar.add_task(f"rendering {self.path.name}", total=self.total_frames)
        self._bar.start()


def _check_video_file(tmp: Path, path: Path) -> None:
    """The encoder's file must be a complete MP4: its top-level boxes tile the file and
    include the ``moov`` index (written last: ffmpeg that fails to write its trailer, on
    a full disk, leaves a file without one and exits without an error imageio reports),
    and it must reach the disk (fsync). OutputError otherwise."""
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
        size = os.fstat(fd).st_size
        pos, boxes = 0, set()
        while pos + 8 <= size:
            head = os.pread(fd, 16, pos)
            n, kind = int.from_bytes(head[:4], "big"), head[4:8]
            if n == 1 and len(head) == 16:
                n = int.from_bytes(head[8:16], "big")
            elif n == 0:
                n = size - pos
            if n < 8:
                break
            boxes.add(kind)
            pos += n
    finally:
        os.close(fd)
    if pos != size or b"moov" not in boxes or b"ftyp" not in boxes:
        raise OutputError(f"cannot write {path} (the video encoder did not finish the file: "
                          f"{size} bytes, {'no' if b'moov' not in boxes else 'a cut'} MP4 "
                          f"index{_disk_hint(path)})")


def _disk_hint(path: Path) -> str:
    """``: No space left on device`` where the file's disk is (nearly) full."""
    try:
        free = shutil.disk_usage(Path(path).parent).free
    except OSError:
        return ""
    return ": No space left on device" if free < (1 << 20) else ""


def render_frame(
    renderer: mujoco.Renderer, data: mujoco.MjData, camera: mujoco.MjvCamera
) -> np.ndarray:
    """Render ``data`` from ``camera``: a (height, width, 3) uint8 copy."""
    renderer.update_scene(data, camera=camera)
    return np.array(renderer.render(), dtype=np.uint8, copy=True)


def save_frame_png(
    sim: BatchSimulation,
    path: Path | str,
    sim_index: int = 0,
    *,
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
    camera: mujoco.MjvCamera | None = None,
) -> Path:
    """Write the current view of simulation ``sim_index`` to a PNG; returns the path."""
    from matplotlib.image import imsave

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    renderer = make_renderer(sim.model, width, height)
    try:
        frame = render_frame(renderer, sim.get_data(sim_index),
                             camera or tracking_camera(sim.model, sim.robot.sensors.base_body))
    finally:
        renderer.close()
    with atomic_path(path) as tmp:
        imsave(tmp, frame, format="png")
    return path
