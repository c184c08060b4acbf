"""Reading and writing the project's files: JSON objects and text, written atomically.

Every file locoadapt writes (weights, checkpoints, layouts, summaries, tables, reports)
goes through :func:`write_text_atomic`: the text is fully built first, written to a
temporary file in the same directory, flushed and fsync'ed, and moved over the
destination with :func:`os.replace` (atomic on POSIX and Windows). A crash, a
serialisation error or Ctrl-C therefore leaves either the old file or the new one, never
a truncated mix. A write that fails (a full disk: ENOSPC; a quota, an I/O error)
removes its temporary file and raises one :class:`~locoadapt.errors.OutputError`
naming the destination (the command line: one line, exit status 1).

Input files are read through :func:`read_input`: only regular files (a FIFO given as a
file would block forever, ``/dev/zero`` never ends), at most a documented size per format
(:data:`MAX_INPUT_BYTES`). :func:`load_json` turns every way a JSON file can be
unreadable into one :class:`~locoadapt.errors.UserError` line naming the file, and refuses
keys given twice and numbers outside float range, naming the field.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import stat
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any, TextIO

from locoadapt.errors import UserError, output_error

PathLike = str | os.PathLike[str]

MAX_JSON_BYTES = 1 << 30
"""The largest JSON file :func:`load_json` reads (1 GiB)."""


def _reject_constant(name: str) -> Any:
    raise ValueError(f"non-standard JSON constant {name}")


@contextlib.contextmanager
def atomic_writer(path: PathLike, newline: str | None = None) -> Iterator[TextIO]:
    """A text file object whose content replaces ``path`` only when the ``with`` block ends
    without an exception (parent folders are created)."""
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline=newline) as f:
        yield f
        f.flush()
        os.fsync(f.fileno())


@contextlib.contextmanager
def atomic_path(path: PathLike) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix, so that writers that pick a format
    by extension still do) for code that writes a file by name (matplotlib's
    ``savefig``, an image writer); moved over ``path`` only when the block ends without
    an exception, removed otherwise."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.tmp.",
                                   suffix=path.suffix)
        os.close(fd)
    except OSError as exc:
        raise output_error(path, exc) from exc
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise output_error(path, exc) from exc
        raise
    _fsync_dir(path.parent)


@contextlib.contextmanager
def atomic_files(directory: PathLike) -> Iterator[Path]:
    """A temporary folder inside ``directory`` for code that writes several files into a
    folder it is given: when the block ends without an exception, each file written there
    is moved (atomically, one by one) into ``directory``; the folder is removed in any
    case."""
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=directory, prefix=".tmp-"))
    except OSError as exc:
        raise output_error(directory, exc) from exc
    try:
        yield tmp
        for f in sorted(tmp.iterdir()):
            if f.is_file():
                os.chmod(f, 0o644)
                os.replace(f, directory / f.name)
        _fsync_dir(directory)
    except OSError as exc:
        raise output_error(directory, exc) from exc
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def deferred_interrupts() -> contextlib.AbstractContextManager[None]:
    """Hold Ctrl-C, SIGTERM and SIGHUP back while the block runs (e.g. while a command
    writes its set of output files), then raise the KeyboardInterrupt they would have
    raised: the outputs are then complete, not cut between two files
    (:func:`locoadapt.signals.deferred`). A no-op outside the main thread."""
    from locoadapt.signals import deferred

    return deferred()


def write_text_atomic(path: PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (parent folders are created); returns the path."""
    with atomic_writer(path) as f:
        f.write(text)
    return Path(path)


def json_text(obj: Any) -> str:
    """``obj`` as indented JSON text; ValueError for NaN/inf or unserialisable values."""
    return json.dumps(obj, indent=1, allow_nan=False) + "\n"


def save_json_atomic(path: PathLike, obj: Any) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically; returns the path.

    NaN and infinities are rejected (they are not JSON): a value that cannot be serialised
    raises ValueError (a programming error: callers write None for a missing number), and
    the existing file, if any, is left untouched.
    """
    return write_text_atomic(path, json_text(obj))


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


MAX_INPUT_BYTES: dict[str, int] = {
    "course layout": 4 << 20,
    "weights": 16 << 20,
    "run config": 1 << 20,
    "sweep": 4 << 20,
    "checkpoint": 256 << 20,
    "physics-study results": 64 << 20,
    "calibration": 1 << 20,
}
"""The largest file :func:`load_json` / :func:`read_input` reads, per format (the ``what``
of the call): layouts 4 MiB, weights 16 MiB, run configs 1 MiB, sweep files 4 MiB,
checkpoints 256 MiB, physics-study results 64 MiB, servo calibrations 1 MiB; any other
format
:data:`MAX_JSON_BYTES`. The project's own files are far smaller (a layout is 3 kB, the
shipped weights 60 kB, a 100-iteration checkpoint 0.3 MB): a larger file is not one of
them (``/dev/zero`` given as a file is refused as not a regular file, before reading)."""

_KINDS = {stat.S_IFIFO: "a FIFO (named pipe)", stat.S_IFCHR: "a character device",
          stat.S_IFBLK: "a block device", stat.S_IFSOCK: "a socket"}


def file_kind(mode: int) -> str:
    """What a file of ``st_mode`` ``mode`` is, for messages: ``a FIFO (named pipe)``..."""
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISREG(mode):
        return "a regular file"
    return _KINDS.get(stat.S_IFMT(mode), "not a regular file")


def read_input(path: PathLike, what: str, max_bytes: int | None = None) -> bytes:
    """The bytes of the input file ``path`` (a ``what`` file: ``"weights"``...).

    Only a regular file is read (a FIFO, a device or a socket is refused before reading:
    reading one would block forever or never end), and at most ``max_bytes`` of it
    (default :data:`MAX_INPUT_BYTES` of ``what``). Every problem is one UserError line
    naming ``what`` and the path.
    """
    path = Path(path)
    cap = max_bytes if max_bytes is not None else MAX_INPUT_BYTES.get(what, MAX_JSON_BYTES)
    label = f"{what} file {path}"
    if str(path) in ("", "."):
        raise UserError(f"{what} file: expected a file name, got an empty path")
    try:                    # a socket cannot be opened at all: say what it is
        mode = os.stat(path).st_mode
    except OSError:
        mode = stat.S_IFREG
    if not stat.S_ISREG(mode) and not stat.S_ISDIR(mode):
        raise UserError(f"{label} is {file_kind(mode)}, expected a regular file")
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0) | getattr(
        os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise UserError(f"{label} not found") from None
    except OSError as exc:
        raise UserError(f"{label} cannot be read ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise UserError(f"{label} is a folder, expected a file")
        if not stat.S_ISREG(st.st_mode):
            raise UserError(f"{label} is {file_kind(st.st_mode)}, expected a regular file")
        if st.st_size > cap:
            raise UserError(f"{label} is {_size_text(st.st_size)}, more than the "
                            f"{_size_text(cap)} a {what} file may have")
        os.set_blocking(fd, True)
        chunks, n = [], 0
        while n <= cap:
            chunk = os.read(fd, min(1 << 20, cap + 1 - n))
            if not chunk:
                break
            chunks.append(chunk)
            n += len(chunk)
    except OSError as exc:
        raise UserError(f"{label} cannot be read ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if n > cap:
        raise UserError(f"{label} is more than the {_size_text(cap)} a {what} file may have")
    return b"".join(chunks)


def _size_text(n: int) -> str:
    if n >= 1 << 20:
        return f"{n / 2**20:.0f} MiB"
    return f"{n / 2**10:.0f} kB" if n >= 1 << 10 else f"{n} bytes"


class _Repeated(dict):
    """A JSON object in which a key appeared more than once (``repeated``: the first)."""

    repeated: str = ""


def _object_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    d = dict(pairs)
    if len(d) == len(pairs):
        return d
    seen: set[str] = set()
    out = _Repeated(d)
    for k, _ in pairs:
        if k in seen:
            out.repeated = k
            break
        seen.add(k)
    return out


_FLOAT_MAX = sys.float_info.max


def _field(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


def check_json_values(obj: Any, source: str) -> None:
    """Refuse what JSON (or TOML) parsers accept but no locoadapt file may hold: a key given
    twice in one object (a parser keeps the last one silently), and a number outside the
    range of a float (``1e999`` reads as infinity, a 400-digit integer as a Python int no
    float holds). One UserError line naming ``source`` and the field."""
    stack: list[tuple[str, Any]] = [("", obj)]
    while stack:
        path, value = stack.pop()
        if isinstance(value, dict):
            if isinstance(value, _Repeated):
                raise UserError(f"{source}: field {_field(path, value.repeated)!r}: given "
                                "twice in one object (each field may appear once)")
            stack.extend((_field(path, k), v) for k, v in reversed(list(value.items())))
        elif isinstance(value, list):
            stack.extend((_field(path, i), v) for i, v in reversed(list(enumerate(value))))
        elif isinstance(value, float) and not math.isfinite(value) or (
                isinstance(value, int) and not isinstance(value, bool)
                and abs(value) > _FLOAT_MAX):
            where = f"field {path!r}" if path else "top level"
            text = repr(value) if isinstance(value, float) else f"an integer of " \
                f"{len(str(abs(value)))} digits"
            raise UserError(f"{source}: {where}: expected a number within the range of a "
                            f"float (+-1.8e308), got {text}")


def load_json(path: PathLike, what: str, max_bytes: int | None = None) -> dict[str, Any]:
    """Read a JSON object from ``path`` (through :func:`read_input`: a regular file, at
    most ``max_bytes``, default the format's cap in :data:`MAX_INPUT_BYTES`).

    Raises UserError with one line naming ``what`` and the file when it is missing, not
    a regular file, too large, not readable, not valid JSON (NaN/Infinity constants count
    as invalid), not a JSON object, or holds a key twice or a number outside float range
    (:func:`check_json_values`).
    """
    path = Path(path)
    data = read_input(path, what, max_bytes)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise UserError(f"{what} file {path} is not valid JSON (not UTF-8 text)") from None
    try:
        obj = json.loads(text, parse_constant=_reject_constant,
                         object_pairs_hook=_object_pairs)
    except json.JSONDecodeError as exc:
        raise UserError(
            f"{what} file {path} is not valid JSON (line {exc.lineno} column {exc.colno}: "
            f"{exc.msg})"
        ) from None
    except RecursionError:
        raise UserError(f"{what} file {path} is not a valid {what} file (nested too deeply "
                        "to read)") from None
    except ValueError as exc:
        raise UserError(f"{what} file {path} is not valid JSON ({exc})") from None
    if not isinstance(obj, dict):
        raise UserError(f"{what} file {path} must contain a JSON object, got {type(obj).__name__}")
    check_json_values(obj, f"{what} file {path}")
    return dict(obj) if isinstance(obj, _Repeated) else obj


def save_figure(fig: Any, path: PathLike, dpi: int = 120, **savefig: Any) -> Path:
    """Save a matplotlib figure to ``path`` atomically (the format from the suffix; other
    keywords go to ``savefig``)."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=Path(path).suffix.lstrip(".") or None, **savefig)
    return Path(path)
