"""Atomic, crash-safe JSON run state (checkpoints).

A checkpoint is one JSON object in ``<directory>/checkpoint.json`` with a ``"format_version"``
key (currently 1). Files are written atomically: the JSON text is fully serialised first, then
written to a temporary file in the same directory, flushed and fsync'ed, and moved over the
destination with :func:`os.replace` (atomic on POSIX and Windows); the directory is fsync'ed
where the platform allows. A crash or a serialisation error therefore leaves either the old
file or the new one, never a truncated mix.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from locoadapt.errors import UserError

CHECKPOINT_NAME = "checkpoint.json"
FORMAT_VERSION = 1

PathLike = str | os.PathLike[str]


def _reject_constant(name: str) -> Any:
    raise ValueError(f"non-standard JSON constant {name}")


def save_json_atomic(path: PathLike, obj: Any) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically; returns the path.

    The parent directory is created if missing. NaN and infinities are rejected (they are not
    JSON); a value that cannot be serialised raises UserError naming the file, and the
    existing file (if any) is left untouched.
    """
    path = Path(path)
    try:
        text = json.dumps(obj, indent=1, allow_nan=False, sort_keys=False) + "\n"
    except (TypeError, ValueError) as exc:
        raise UserError(f"{path}: cannot write JSON ({exc})") from None
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)
    return path


def _fsync_dir(directory: Path) -> None:
    """Make the rename durable (POSIX); a no-op where directories cannot be opened."""
    try:
        dfd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(dfd)
    finally:
        os.close(dfd)


def load_json(path: PathLike, what: str = "checkpoint") -> dict[str, Any]:
    """Read a JSON object from ``path``.

    Raises UserError with one line naming ``what`` and the file when it is missing, not
    readable, not valid JSON (NaN/Infinity constants count as invalid) or not a JSON object.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"{what} file {path} not found") from None
    except UnicodeDecodeError:
        raise UserError(f"{what} file {path} is not valid JSON (not UTF-8 text)") from None
    except OSError as exc:
        raise UserError(f"{what} file {path} cannot be read ({exc.strerror})") from None
    try:
        obj = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise UserError(
            f"{what} file {path} is not valid JSON (line {exc.lineno} column {exc.colno}: "
            f"{exc.msg})"
        ) from None
    except ValueError as exc:
        raise UserError(f"{what} file {path} is not valid JSON ({exc})") from None
    if not isinstance(obj, dict):
        raise UserError(f"{what} file {path} must contain a JSON object, got {type(obj).__name__}")
    return obj


def checkpoint_path(directory: PathLike) -> Path:
    """``<directory>/checkpoint.json``."""
    return Path(directory) / CHECKPOINT_NAME


def save_checkpoint(directory: PathLike, state: dict[str, Any]) -> Path:
    """Atomically write ``state`` (a JSON-serialisable dict) to ``directory/checkpoint.json``.

    ``"format_version": 1`` is added to the stored object (``state`` itself is not modified;
    a ``format_version`` key in it must be 1). The directory is created if missing. Returns
    the file path.
    """
    path = checkpoint_path(directory)
    if not isinstance(state, dict):
        raise UserError(f"{path}: checkpoint state must be a dict, got {type(state).__name__}")
    if state.get("format_version", FORMAT_VERSION) != FORMAT_VERSION:
        raise UserError(
            f"{path}: checkpoint state has format_version {state['format_version']!r}, "
            f"expected {FORMAT_VERSION}"
        )
    return save_json_atomic(path, {**state, "format_version": FORMAT_VERSION})


def load_checkpoint(directory: PathLike) -> dict[str, Any] | None:
    """Load ``directory/checkpoint.json``; None if it does not exist.

    Returns the saved state without the ``format_version`` key (so that
    ``load_checkpoint(d) == state`` after ``save_checkpoint(d, state)``). A malformed file or
    a format_version other than 1 raises UserError naming the file.
    """
    path = checkpoint_path(directory)
    if not path.exists():
        return None
    obj = load_json(path, what="checkpoint")
    version = obj.pop("format_version", None)
    if type(version) is not int or version != FORMAT_VERSION:
        raise UserError(
            f"checkpoint file {path} has format_version {version!r}, expected {FORMAT_VERSION}"
        )
    return obj
