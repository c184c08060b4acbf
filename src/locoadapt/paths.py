"""Output paths, checked before any work starts, and the lock on an output folder.

The command line calls :func:`check_output_dir` / :func:`check_output_file` for every
path a command will write (``--out``, ``--write-layout``, ``--video``, ``--snapshot``,
``--log``) before it loads a model or simulates anything: an existing file where a
folder is expected, a folder where a file is expected, a path below a file, a folder
that cannot be written, give one :class:`~locoadapt.errors.UserError` line naming the
option. Nothing is created by the checks (a refused command leaves no trace).

:class:`OutputLock` makes an output folder one run's at a time: an ``flock``-ed
``.locoadapt.lock`` file inside it (holding the owner's PID), released when the run ends
however it ends. The kernel drops the lock of a process that dies (even by SIGKILL), so a
lock file left behind by a dead run is stale by construction and simply taken over.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from pathlib import Path
from types import TracebackType

from locoadapt.errors import UserError

LOCK_NAME = ".locoadapt.lock"


NAME_MAX_BYTES = 255
"""The longest name of one path component (bytes; Linux's NAME_MAX on every common file
system)."""
PATH_MAX_BYTES = 4096
"""The longest path the kernel accepts (bytes, Linux's PATH_MAX)."""


def check_name_lengths(path: str | os.PathLike[str], option: str) -> None:
    """One UserError line if a component of ``path`` is longer than
    :data:`NAME_MAX_BYTES` or the whole path (made absolute) longer than
    :data:`PATH_MAX_BYTES`: the kernel would refuse it (ENAMETOOLONG) only once the run
    writes its first file."""
    text = os.fspath(path)
    for part in Path(text).parts:
        n = len(os.fsencode(part))
        if n > NAME_MAX_BYTES:
            raise UserError(f"{option}: the name {part[:24]!r}... is {n} bytes long, more "
                            f"than the {NAME_MAX_BYTES} a file or folder name may have")
    n = len(os.fsencode(os.path.abspath(text)))
    if n >= PATH_MAX_BYTES:
        raise UserError(f"{option}: the path is {n} bytes long (made absolute), more than "
                        f"the {PATH_MAX_BYTES - 1} a path may have")


def _kind(path: Path) -> str:
    """What the existing ``path`` is: ``a file``, ``a FIFO (named pipe)``..."""
    from locoadapt.io import file_kind

    try:
        mode = path.stat().st_mode
    except OSError:
        return "not a folder"
    kind = file_kind(mode)
    return "a file" if kind == "a regular file" else kind


def _existing_ancestor(path: Path) -> Path:
    """The nearest ancestor of ``path`` (itself included) that exists."""
    p = path
    while not os.path.lexists(p):
        if p.parent == p:
            break
        p = p.parent
    return p


def _writable_dir(directory: Path) -> str | None:
    """None if files can be created in ``directory``, else why not. Tried for real (a
    temporary file, removed at once): permission bits say nothing to root, or on a
    read-only mount."""
    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=".locoadapt-probe-")
    except OSError as exc:
        return exc.strerror or str(exc)
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp)
    return None


def _check_creatable(path: Path, option: str, kind: str) -> None:
    """``path`` does not exist: the nearest existing ancestor must be a writable folder."""
    base = _existing_ancestor(path)
    if not base.is_dir():
        what = "a file" if base.exists() else "not a folder"
        raise UserError(f"{option} {path}: {base} is {what}, so no {kind} can be made below it")
    why = _writable_dir(base)
    if why is not None:
        raise UserError(f"{option} {path}: cannot create it in {base} ({why})")


def check_output_dir(path: str | os.PathLike[str], option: str = "--out") -> Path:
    """``path`` is, or can become, a folder this process can write files into."""
    if os.fspath(path) == "":
        raise UserError(f"{option}: expected a folder, got an empty path")
    check_name_lengths(path, option)
    path = Path(path)
    if path.is_symlink() and not path.exists():
        raise UserError(f"{option} {path}: is a broken symbolic link, expected a folder")
    if path.exists():
        if not path.is_dir():
            raise UserError(f"{option} {path}: is {_kind(path)}, expected a folder")
        why = _writable_dir(path)
        if why is not None:
            raise UserError(f"{option} {path}: cannot write into this folder ({why})")
        return path
    _check_creatable(path, option, "folder")
    return path


def check_output_file(path: str | os.PathLike[str], option: str,
                      suffixes: tuple[str, ...] = ()) -> Path:
    """``path`` names a file this process can create or replace (atomically: a new file
    in its folder, renamed over it) in an existing folder (a mistyped folder is not made).
    ``suffixes``: the allowed file name endings."""
    text = os.fspath(path)
    path = Path(path)
    if text == "" or text.endswith(("/", os.sep)):
        raise UserError(f"{option} {text!r}: expected a file name, got a folder path")
    check_name_lengths(text, option)
    if path.is_dir():
        raise UserError(f"{option} {path}: is a folder, expected a file")
    if path.is_symlink() and not path.exists():
        raise UserError(f"{option} {path}: is a broken symbolic link, expected a file")
    if path.exists() and not path.is_file():
        raise UserError(f"{option} {path}: is {_kind(path)}, expected a regular file (it "
                        "would be replaced by one)")
    if suffixes and path.suffix.lower() not in suffixes:
        raise UserError(f"{option} {path}: expected a file name ending in "
                        f"{' or '.join(suffixes)}")
    parent = path.parent
    if parent.exists():
        if not parent.is_dir():
            raise UserError(f"{option} {path}: {parent} is a file, expected a folder")
        why = _writable_dir(parent)
        if why is not None:
            raise UserError(f"{option} {path}: cannot write into {parent} ({why})")
    else:
        base = _existing_ancestor(parent)
        if base.exists() and not base.is_dir():
            raise UserError(f"{option} {path}: {base} is a file, so no file can be made below it")
        raise UserError(f"{option} {path}: the folder {parent} does not exist (create it first)")
    return path


class OutputLock:
    """An exclusive lock on an output folder for the length of a ``with`` block.

    Entering creates the folder (if missing) and takes a non-blocking ``flock`` on its
    ``.locoadapt.lock`` file; a folder locked by another live process gives one
    :class:`UserError` line naming the folder and that process. Leaving releases the
    lock, removes the lock file, and removes the folder again if this lock created it and
    nothing else was written there (a run stopped before its first output leaves no empty
    folder behind).
    """

    def __init__(self, directory: str | os.PathLike[str], option: str = "--out"):
        self.directory = Path(directory)
        self.option = option
        self._fd: int | None = None
        self._dir_fd: int | None = None
        self._created: list[Path] = []

    @property
    def path(self) -> Path:
        return self.directory / LOCK_NAME

    def acquire(self) -> OutputLock:
        import fcntl

        check_name_lengths(self.directory, self.option)
        missing = []
        p = self.directory
        while not p.exists():
            missing.append(p)
            if p.parent == p:
                break
            p = p.parent
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"{self.option} {self.directory}: cannot create the folder "
                            f"({exc.strerror})") from None
        self._created = missing
        try:
            self._dir_fd = os.open(self.directory, os.O_RDONLY | os.O_DIRECTORY
                                   | getattr(os, "O_CLOEXEC", 0))
        except OSError as exc:
            self._remove_created()
            raise UserError(f"{self.option} {self.directory}: cannot open the folder "
                            f"({exc.strerror})") from None
        try:
            fd = self._lock_file(fcntl)
        except BaseException:
            os.close(self._dir_fd)
            self._dir_fd = None
            self._remove_created()
            raise
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
        except OSError:
            pass                     # the PID is only a courtesy to the next run's message
        self._fd = fd
        return self

    def _lock_file(self, fcntl) -> int:
        """Open (create) the lock file inside the folder without following a symbolic
        link (``O_NOFOLLOW``, relative to the folder's descriptor, so a link planted as
        the lock file or as the folder's replacement is never written through) and take
        the flock."""
        flags = (os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK
                 | getattr(os, "O_CLOEXEC", 0))
        where = f"{self.option} {self.directory}"
        while True:
            try:
                fd = os.open(LOCK_NAME, flags, 0o644, dir_fd=self._dir_fd)
            except OSError as exc:
                if exc.errno == errno.ELOOP:
                    raise UserError(f"{where}: {LOCK_NAME} there is a symbolic link, not a "
                                    "lock file; remove it") from None
                raise UserError(f"{where}: cannot create the lock file ({exc.strerror})"
                                ) from None
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                os.close(fd)
                raise UserError(f"{where}: {LOCK_NAME} there is not a regular file; remove "
                                "it")
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                owner = _read_pid(fd)
                os.close(fd)
                if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    who = f" (pid {owner})" if owner else ""
                    raise UserError(
                        f"{where}: another locoadapt run{who} is writing into this folder; "
                        f"wait for it or choose another {self.option}") from None
                raise UserError(f"{where}: cannot lock the folder ({exc.strerror})") from None
            # the file may have been removed by its previous owner between our open and
            # our lock: then we hold a lock on a file nobody else will ever open, retry
            try:
                same = os.stat(LOCK_NAME, dir_fd=self._dir_fd, follow_symlinks=False
                               ).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                return fd
            os.close(fd)

    def release(self) -> None:
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            if os.stat(LOCK_NAME, dir_fd=self._dir_fd, follow_symlinks=False
                       ).st_ino == os.fstat(self._fd).st_ino:
                os.unlink(LOCK_NAME, dir_fd=self._dir_fd)
        os.close(self._fd)          # closing drops the flock
        self._fd = None
        if self._dir_fd is not None:
            os.close(self._dir_fd)
            self._dir_fd = None
        self._remove_created()

    def _remove_created(self) -> None:
        for p in self._created:     # deepest first; only if still empty
            try:
                p.rmdir()
            except OSError:
                break
        self._created = []

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode(errors="replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None
