"""The files a user names (prior files, study files, planet catalogs): found and read safely.

Every path a user gives, on the command line or inside another file (a study's ``priors`` and
``[planets] catalog``, a prior file's ``extends``), goes through :func:`resolve_input` before
it is opened: a missing file or directory, a dangling symlink, a symlink loop, a permission
error, a path through a file, a directory or a device where a file belongs, each becomes an
:class:`sfuq.errors.InputFileError` on one line naming the file (and, for a path written in
another file, that file and its key), exit status 2 on the command line. :func:`read_input`
then reads at most a stated number of bytes (:data:`MAX_TEXT_BYTES`,
:data:`MAX_CATALOG_BYTES`), so that a file that is not what it claims to be is refused before
it is held in memory.

This module imports nothing heavy, so that the study and prior readers can use it without
loading numpy.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from .conventions import human_bytes as _human
from .errors import InputFileError

__all__ = ["MAX_TEXT_BYTES", "MAX_CATALOG_BYTES", "resolve_input", "read_input", "read_toml"]

MAX_TEXT_BYTES = 16 << 20
"""Largest prior or study file read [bytes] (16 MiB; the shipped ones are a few KiB)."""

MAX_CATALOG_BYTES = 256 << 20
"""Largest planet catalog read [bytes] (256 MiB; the archive's whole Planetary Systems
Composite Parameters table, every column, is a few tens of MiB)."""


def _problem(path: Path, exc: OSError, what: str) -> str:
    """Why ``path`` cannot be opened, in words, from the error the system gave."""
    code = exc.errno
    if code == errno.ENOENT:
        if os.path.islink(path):
            return (f"{what} not found: {path} is a symlink to {os.readlink(path)}, which does "
                    "not exist")
        parent = path.parent
        if str(parent) not in ("", ".") and not os.path.isdir(parent):
            return f"{what} not found: the directory {parent} does not exist"
        return f"{what} not found"
    if code == errno.ELOOP:
        return "a symlink loop: the path cannot be resolved to a file"
    if code in (errno.EACCES, errno.EPERM):
        return ("permission denied: the file, or a directory on its path, may not be read by "
                "this user")
    if code == errno.ENOTDIR:
        return "a component of the path is a file, not a directory"
    if code == errno.ENAMETOOLONG:
        return "the path is too long"
    return f"cannot be opened ({exc.strerror or type(exc).__name__})"


def _refuse(path: Path, problem: str, named_by) -> InputFileError:
    """The error for ``path``, naming the file and key that name it when there is one."""
    if named_by is None:
        return InputFileError(path, None, problem)
    file, key, given = named_by
    return InputFileError(file, key, f"{given}: {problem} (looked for {os.path.abspath(path)})")


def resolve_input(path, what: str, named_by: tuple | None = None) -> Path:
    """The absolute path of a regular file a user named, symlinks resolved.

    Parameters
    ----------
    path : str or Path
        The file (relative to the working directory, or already joined to the directory of the
        file that names it).
    what : str
        What the file is ("prior file", "study file", "catalog"), for the message.
    named_by : (file, key, given), optional
        The file and key that name ``path``, and the value as written there: the message then
        names them (``study.toml: priors: ../p.toml: a symlink loop ...``).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    sfuq.errors.InputFileError
        If the path cannot be resolved to a regular file this user may read: missing (or a
        missing directory on its way, or a dangling symlink), a symlink loop, permission
        denied, a directory, a device, a pipe or a socket.
    """
    path = Path(path)
    try:
        info = os.stat(path)  # follows symlinks; a loop is ELOOP, a dangling one ENOENT
    except OSError as exc:
        raise _refuse(path, _problem(path, exc, what), named_by) from None
    except ValueError as exc:  # a NUL byte in the path
        raise _refuse(path, f"not a usable path ({exc})", named_by) from None
    if stat.S_ISDIR(info.st_mode):
        raise _refuse(path, f"is a directory, not a {what}", named_by)
    if not stat.S_ISREG(info.st_mode):
        raise _refuse(path, f"not a regular file (a device, a pipe or a socket), not a {what}",
                      named_by)
    return path.resolve()


def read_input(path, what: str, limit: int = MAX_TEXT_BYTES) -> bytes:
    """The bytes of a file a user named (checked by :func:`resolve_input`), at most ``limit``.

    Raises
    ------
    sfuq.errors.InputFileError
        As :func:`resolve_input`, or if the file holds more than ``limit`` bytes.
    """
    path = Path(path)
    resolve_input(path, what)
    try:
        with open(path, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):  # replaced since it was checked
                raise InputFileError(path, None, f"not a regular file, not a {what}")
            data = fh.read(limit + 1)
    except OSError as exc:
        raise InputFileError(path, None, _problem(path, exc, what)) from None
    if len(data) > limit:
        raise InputFileError(path, None, f"larger than {_human(limit)}, the most a {what} may "
                             "hold: not a file sfuq reads")
    return data


def read_toml(path, what: str) -> dict:
    """Parse a TOML file, turning every way it can fail into an :class:`InputFileError`.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file is ("prior file", "study file"), for the message.
    """
    import tomllib

    path = Path(path)
    data = read_input(path, what)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputFileError(path, None, f"not a UTF-8 text file ({exc.reason} at byte "
                                         f"{exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(path, None, f"not valid TOML: {exc}") from None
    except RecursionError:
        raise InputFileError(path, None, "not valid TOML: nested too deeply") from None
