"""User-facing errors: one clear line, exit status 2, no traceback."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path


class UserError(Exception):
    """Bad input from the user (a file, a field, an option); the CLI prints it on one line
    and exits with status 2."""


class Interrupted(Exception):
    """A run stopped by Ctrl-C; the message says what was kept (and how to resume). The
    CLI prints it on one line and exits with status 130."""


class OutputError(Exception):
    """An output file could not be written (the disk is full, a quota, an I/O error). The
    message names the file and the reason; the CLI prints it on one line and exits with
    status 1. The file itself is absent (or its previous version is kept): every writer
    writes to a temporary name and renames only a finished file."""


def output_error(path: object, exc: OSError) -> OutputError:
    """The :class:`OutputError` of ``exc`` (an OSError while writing ``path``)."""
    why = exc.strerror or str(exc) or type(exc).__name__
    return OutputError(f"cannot write {path} ({why})")


def install_hint(extra: str) -> str:
    """The command that installs the optional ``extra`` (``ray``, ``video``, ``hardware``)
    from where this locoadapt was installed: in a source checkout (what ``make`` sets up),
    an editable install of that checkout by this interpreter's pip; else the package from
    the index."""
    root = Path(__file__).resolve().parents[2]
    if (root / "pyproject.toml").is_file() and (root / "src" / "locoadapt").is_dir():
        return (f"{shlex.quote(sys.executable)} -m pip install -e "
                f"{shlex.quote(f'{root}[{extra}]')}")
    return f"pip install 'locoadapt[{extra}]'"
