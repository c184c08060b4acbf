"""Shared fixtures: small, fast real MuJoCo scenes (no mocks)."""

from __future__ import annotations

import os
import re
from importlib import metadata
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

LOCK = Path(__file__).resolve().parents[1] / "requirements" / "lock.txt"
REPORTED = ("mujoco", "numpy", "scipy", "ray", "gymnasium", "dynamixel-sdk", "matplotlib")


def _locked() -> dict[str, str]:
    try:
        text = LOCK.read_text()
    except OSError:
        return {}
    return {m.group(1).lower(): m.group(2)
            for m in re.finditer(r"^([A-Za-z0-9_.-]+)==([^\s;]+)", text, re.M)}


def version_lines() -> list[str]:
    """The versions this run tests, and where they differ from requirements/lock.txt
    (`make test-latest` runs without the lock)."""
    locked = _locked()
    parts, off = [], []
    for name in REPORTED:
        try:
            v = metadata.version(name)
        except metadata.PackageNotFoundError:
            v = "not installed"
        parts.append(f"{name} {v}")
        if name in locked and locked[name] != v:
            off.append(f"{name} {v} (lock {locked[name]})")
    lines = ["locoadapt tested with: " + ", ".join(parts)]
    lines.append("versions off the lock: " + ", ".join(off) if off else
                 "versions: as in requirements/lock.txt" if locked else
                 "requirements/lock.txt not found")
    return lines


def pytest_sessionstart(session) -> None:
    """Print :func:`version_lines` first, also under ``-q`` (which hides pytest's header)."""
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        for line in version_lines():
            reporter.write_line(line)
