"""The manifest of an output folder (``OUT/manifest.json``): what made it.

Every command that writes a folder leaves one when it ends well (``cli``): the command
line, every option's value (defaults included, so the seed is there), the versions of
locoadapt and its main dependencies, Python, the platform and the time (UTC). One per
folder: a later command into the same folder replaces it with its own.
"""

from __future__ import annotations

import datetime
import os
import platform
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from locoadapt.io import save_json_atomic

MANIFEST_NAME = "manifest.json"
FORMAT = "locoadapt-manifest-1"
PACKAGES = ("locoadapt", "mujoco", "numpy", "scipy", "matplotlib", "gymnasium", "ray",
            "dynamixel-sdk")
"""The packages whose versions a manifest records (None: not installed)."""


def _jsonable(value: Any) -> Any:
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, str | int | float | bool):
        return value
    return repr(value)


def versions() -> dict[str, str | None]:
    found: dict[str, str | None] = {}
    for name in PACKAGES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = None
    return found


def write_manifest(out: Path, argv: Sequence[str], options: Mapping[str, Any]) -> Path:
    """Write ``out/manifest.json`` for the command ``locoadapt ARGV`` with its parsed
    ``options``; returns its path."""
    return save_json_atomic(out / MANIFEST_NAME, {
        "format": FORMAT,
        "command": ["locoadapt", *argv],
        "options": {k: _jsonable(v) for k, v in sorted(options.items())},
        "cwd": os.getcwd(),
        "finished_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "versions": versions(),
        "python": platform.python_version(),
        "platform": platform.platform(),
    })
