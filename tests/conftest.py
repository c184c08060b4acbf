"""Shared fixtures: small, fast real MuJoCo scenes (no mocks)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
