"""locoadapt: adaptive CPG-based legged locomotion (Thor, Strohmer & Manoonpong 2021).

Layers (each readable alone; ``tests/test_layers.py`` checks the imports):

- :mod:`locoadapt.control` -- SO(2) CPG, RBF layer, CPG-RBF network, filters and the
  Dual Integral Learner. Pure numpy, no robot, vectorised over ``(n_sims, ...)``.
- :mod:`locoadapt.robots` -- :class:`~locoadapt.robots.spec.RobotSpec`, the robot as one
  object, and MORF.
- :mod:`locoadapt.sim` -- the batched MuJoCo simulation, scenes, sensors, rendering.
- :mod:`locoadapt.tasks` -- tasks (scene hooks, reward terms) and sub-behaviour modules.
- :mod:`locoadapt.episode` -- the one 60 Hz tick loop.
- :mod:`locoadapt.learn` -- PI^BB (ask/tell), batched rollouts, checkpoints, weights.
- :mod:`locoadapt.experiments` -- learn, evaluate, course, reproduce, view (typed configs).
- :mod:`locoadapt.cli` -- the command line.
"""

__version__ = "0.1.0"

import os as _os
import sys as _sys

GL_LIBRARIES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("egl", ("libEGL.so.1", "libEGL.so")),
    ("osmesa", ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")))
"""Offscreen GL back ends chosen when ``MUJOCO_GL`` is unset, in order of preference, with
the libraries each can load: EGL (GPU or Mesa), else OSMesa (software)."""


def _default_gl_backend() -> str | None:
    """MuJoCo fixes its offscreen GL back end from ``MUJOCO_GL`` when it is first imported;
    unset, it takes GLFW, which cannot render without a display. So on Linux with no
    display, no ``MUJOCO_GL`` and MuJoCo not yet imported, set ``MUJOCO_GL`` to the first
    of :data:`GL_LIBRARIES` whose library is installed (the user's own setting always
    wins). Returns the back end set, or None. Where none is installed, rendering fails
    with one line naming the packages (:func:`locoadapt.sim.render.require_rendering`)."""
    env = _os.environ
    if (env.get("MUJOCO_GL") or env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")
            or "mujoco" in _sys.modules or not _sys.platform.startswith("linux")):
        return None
    import ctypes

    for backend, names in GL_LIBRARIES:
        if env.get("PYOPENGL_PLATFORM", backend) != backend:
            continue
        for name in names:
            try:
                ctypes.CDLL(name)        # dlopen: milliseconds (find_library runs ldconfig)
            except OSError:
                continue
            env["MUJOCO_GL"] = backend
            return backend
    return None


_default_gl_backend()

