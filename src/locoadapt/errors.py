"""User-facing errors: one clear line, exit status 2, no traceback."""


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
