"""One writer per results directory: an operating-system lock on ``<out>/.sfuq.lock``.

``sfuq run`` holds an exclusive lock on its results directory for the whole run; ``sfuq report``
and ``sfuq verify`` hold a shared lock while they read. Any number of readers can share a
directory, a writer excludes everyone else, and whoever cannot have the lock is refused at once
with a one-line message naming the directory and, for a writer, the holder (pid, host, start
time, study).

The locks are ``flock(2)`` locks on an open file description. The kernel releases them when the
descriptor is closed, which happens however the process ends (SIGKILL included), so a killed run
never leaves a stale lock behind and ``sfuq run --resume`` needs no clean-up. The descriptor is
not inherited by worker processes (Python opens files non-inheritable), so a worker that
outlives a killed run does not keep its lock. With the Dask backend the lock is held by the
process that writes the files, the client.

The lock file stays in the directory between runs (deleting it would let two processes lock two
different files of the same name). While a writer holds it, it contains one JSON line
describing the writer; it is emptied when the writer ends normally, and whatever a killed
writer left there is ignored because the lock itself is free.

Limitations: ``flock`` is POSIX (Linux, macOS); on a network file system it is only as good as
the file system's own locking (NFS: ``lockd``). Where locks are not supported a run is refused
rather than started unprotected.
"""

from __future__ import annotations

import errno
import json
import os
import platform
import time
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .errors import InputFileError, SfuqError
from .storage import LOCK_NAME

__all__ = ["LOCK_NAME", "DirectoryLockedError", "exclusive", "holder", "shared"]

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)

_UNSUPPORTED = (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL)


class DirectoryLockedError(SfuqError):
    """A results directory is locked by another process.

    Attributes
    ----------
    directory : str
        The results directory.
    holder : dict or None
        What the writer holding the lock recorded (``pid``, ``host``, ``started``, ``study``,
        ``command``), or None when the lock is held by readers or the writer has not recorded
        itself yet.
    """

    def __init__(self, directory, holder: dict[str, Any] | None, message: str):
        self.directory = str(directory)
        self.holder = holder
        super().__init__(message)


def _flock():
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return None
    return fcntl


def _read_holder(fd: int) -> dict[str, Any] | None:
    try:
        text = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip()
        info = json.loads(text) if text else None
    except (OSError, ValueError):
        return None
    return info if isinstance(info, dict) else None


def _describe(info: dict[str, Any] | None) -> str:
    if not info:
        return "holder not recorded yet: it is just starting"
    parts = [f"pid {info.get('pid', '?')} on {info.get('host', '?')}",
             f"since {info.get('started', '?')}"]
    if info.get("study"):
        parts.append(f"study {info['study']!r}")
    return ", ".join(parts)


def _writer_info(fd: int) -> dict[str, Any] | None:
    """The record of the writer holding the lock: it writes it right after locking, so wait a
    moment for it when the file is still empty."""
    deadline = time.monotonic() + 0.5
    while True:
        info = _read_holder(fd)
        if info is not None or time.monotonic() > deadline:
            return info
        time.sleep(0.02)


def holder(directory: str | Path) -> dict[str, Any] | None:
    """The writer holding a results directory's lock, if any.

    Parameters
    ----------
    directory : path-like
        A results directory (``reports/<study>``).

    Returns
    -------
    dict or None
        ``pid``, ``host``, ``started`` (UTC, ISO 8601), ``study`` and ``command`` of the writer
        holding the exclusive lock (an empty dict if it has not recorded itself yet); None when
        no writer holds it (readers may).
    """
    fcntl = _flock()
    path = Path(directory) / LOCK_NAME
    if fcntl is None:  # pragma: no cover - not POSIX
        return None
    try:
        fd = os.open(path, os.O_RDONLY | _NOFOLLOW)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _writer_info(fd) or {}
        except OSError:
            return None
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


@contextmanager
def exclusive(directory: str | Path, *, study: str = "",
              command: str = "sfuq run") -> Iterator[dict[str, Any]]:
    """Hold the exclusive (writer's) lock of a results directory.

    Parameters
    ----------
    directory : path-like
        The results directory; it must exist.
    study : str
        Study name, recorded for whoever is refused.
    command : str
        What holds the lock, recorded likewise.

    Yields
    ------
    dict
        What was recorded in the lock file: ``pid``, ``host``, ``started``, ``study``,
        ``command``.

    Raises
    ------
    DirectoryLockedError
        At once, if another process holds the lock (a writer, named, or readers).
    sfuq.errors.SfuqError
        If the lock file cannot be created or the file system does not support locks.
    """
    directory = Path(directory)
    path = directory / LOCK_NAME
    fcntl = _flock()
    if fcntl is None:  # pragma: no cover - not POSIX
        raise SfuqError(f"{directory}: directory locks need a POSIX system (fcntl.flock)")
    try:
        # never through a symbolic link (a dangling one included): nothing is created or
        # truncated outside the directory
        fd = os.open(path, os.O_RDWR | os.O_CREAT | _NOFOLLOW, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP or path.is_symlink():
            raise _linked(path) from None
        raise SfuqError(f"{path}: cannot create the lock file ({exc.strerror or exc})") from None
    try:
        _regular(fd, path)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise _refusal(directory, fd, fcntl) from None
        except OSError as exc:
            if exc.errno in _UNSUPPORTED:
                raise SfuqError(
                    f"{path}: the file system does not support locks ({exc.strerror}); "
                    "refusing to run unprotected, where a second run could clobber this one: "
                    "use --out on a local file system"
                ) from None
            raise
        info = {"pid": os.getpid(), "host": platform.node(),
                "started": datetime.now(UTC).isoformat(timespec="seconds"), "study": study,
                "command": command}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
        try:
            yield info
        finally:
            try:
                os.ftruncate(fd, 0)  # no writer any more
            except OSError:
                pass
    finally:
        os.close(fd)  # releases the lock


def _linked(path: Path) -> InputFileError:
    return InputFileError(path, None, "the lock file is a symbolic link: refusing to follow "
                          "it (sfuq never makes one; remove it)")


def _regular(fd: int, path: Path) -> None:
    import stat

    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise InputFileError(path, None, "the lock file is not a regular file: refusing to use "
                             "it (remove it)")


def _refusal(directory: Path, fd: int, fcntl) -> DirectoryLockedError:
    """Why the exclusive lock is taken: a writer (named) or readers only."""
    probe = os.open(directory / LOCK_NAME, os.O_RDONLY | _NOFOLLOW)
    try:
        try:
            fcntl.flock(probe, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            info = _writer_info(fd)
            return DirectoryLockedError(
                directory, info,
                f"{directory}: another sfuq run is writing here ({_describe(info)}); refusing "
                "to start a second writer: wait for it to end, or use --out for another "
                "directory",
            )
        fcntl.flock(probe, fcntl.LOCK_UN)
    finally:
        os.close(probe)
    return DirectoryLockedError(
        directory, None,
        f"{directory}: being read by sfuq report or sfuq verify; refusing to write while it "
        "reads: wait for it to end, or use --out for another directory",
    )


@contextmanager
def shared(directory: str | Path, *, purpose: str = "read it") -> Iterator[None]:
    """Hold a shared (reader's) lock of a results directory.

    Parameters
    ----------
    directory : path-like
        The results directory; it must exist.
    purpose : str
        What the reader is refused, for the message (e.g. ``"build a report"``).

    Raises
    ------
    DirectoryLockedError
        At once, if a writer (named in the message) holds the lock; at the end, if a writer
        started in a directory that had no lock file (see the notes).
    sfuq.errors.InputFileError
        If the lock file is a symbolic link or not a regular file.

    Notes
    -----
    A reader creates nothing. The lock file is opened read-only, never through a symbolic link
    (one is refused). A directory without a lock file (copied without it, or on read-only
    media) is read without a lock: every writer creates the lock file before it writes
    anything, and sfuq never deletes it, so if there is still none when the block ends no run
    has written there meanwhile; if one has appeared, the reader is refused then (what it read
    may mix two states). A lock file that cannot be opened (another user's results) is read
    without a lock, and so is a file system without locks, where :func:`exclusive` refuses to
    run.
    """
    directory = Path(directory)
    path = directory / LOCK_NAME
    fcntl = _flock()
    fd = None
    absent = False
    if fcntl is not None:
        try:
            fd = os.open(path, os.O_RDONLY | _NOFOLLOW)
        except FileNotFoundError:
            if path.is_symlink():  # dangling
                raise _linked(path) from None
            absent = True
        except OSError as exc:
            if exc.errno == errno.ELOOP or path.is_symlink():
                raise _linked(path) from None
            fd = None
        if fd is not None:
            _regular(fd, path)
    try:
        if fd is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                info = _writer_info(fd)
                raise DirectoryLockedError(
                    directory, info,
                    f"{directory}: a run is writing here ({_describe(info)}); refusing to "
                    f"{purpose} while it writes: wait for it to end",
                ) from None
            except OSError as exc:
                if exc.errno not in _UNSUPPORTED:
                    raise
                # no locks on this file system: no sfuq run can be writing here either
        yield
        if absent and (path.exists() or path.is_symlink()):
            raise DirectoryLockedError(
                directory, None,
                f"{directory}: a run started writing here while it was read (there was no lock "
                f"file, now there is); refusing what was read: {purpose} again once it ends")
    finally:
        if fd is not None:
            os.close(fd)
