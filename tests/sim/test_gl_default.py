"""Rendering without set-up: on a machine with no display and no ``MUJOCO_GL``, importing
locoadapt picks EGL, else OSMesa (whichever loads), before MuJoCo is imported; a user's
``MUJOCO_GL`` or a display is left alone."""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
from pathlib import Path

import pytest

from locoadapt import GL_LIBRARIES

SRC = Path(__file__).resolve().parents[2] / "src"
CHOICE = "import os, locoadapt\nprint(os.environ.get('MUJOCO_GL'))\n"
RENDERS = CHOICE + ("from locoadapt.sim.render import rendering_available\n"
                    "print(rendering_available())\n")


def _loads(names) -> bool:
    for name in names:
        try:
            ctypes.CDLL(name)
            return True
        except OSError:
            pass
    return False


def _probe(code: str = CHOICE, **env: str | None) -> list[str]:
    full = {k: v for k, v in os.environ.items()
            if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")}
    full.update({k: v for k, v in env.items() if v is not None})
    full["PYTHONPATH"] = str(SRC)
    proc = subprocess.run([sys.executable, "-c", code], env=full, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.split()


def test_no_display_no_setting_picks_a_back_end_that_renders():
    expected = next((b for b, names in GL_LIBRARIES if _loads(names)), None)
    if expected is None:
        pytest.skip("neither EGL nor OSMesa is installed here")
    assert _probe(RENDERS) == [expected, "True"]


def test_a_users_setting_and_a_display_are_left_alone():
    assert _probe(MUJOCO_GL="osmesa")[0] == "osmesa"
    assert _probe(DISPLAY=":99")[0] == "None"


def test_a_failed_render_can_be_retried_without_aborting():
    """A Gymnasium env whose render() failed (GLFW without a display) refuses the next one
    too, with the same one-line error, instead of aborting the process."""
    code = ("from locoadapt.envs.walk_env import MorfWalkEnv\n"
            "from locoadapt.errors import UserError\n"
            "env = MorfWalkEnv(render_mode='rgb_array')\n"
            "env.reset(seed=0)\n"
            "for _ in range(2):\n"
            "    try:\n"
            "        env.render()\n"
            "    except UserError as err:\n"
            "        print('refused', 'cannot render' in str(err))\n")
    assert _probe(code, MUJOCO_GL="glfw") == ["refused", "True"] * 2
