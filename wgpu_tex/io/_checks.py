"""Checks and message helpers shared by the loaders: a file is opened for reading only
when it is a regular file (never a FIFO or a device, which could block forever)."""
from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from wgpu_tex.errors import BadInputError


def show_token(tok: bytes) -> str:
    """A token for an error message: at most 40 characters, undecodable bytes escaped."""
    return tok[:40].decode("ascii", "backslashreplace")


def _stat(path: Path) -> os.stat_result:
    try:
        return os.stat(path)
    except FileNotFoundError:
        if os.path.islink(path):
            raise BadInputError("broken symbolic link (its target does not exist)", path) from None
        raise BadInputError("no such file", path) from None
    except OSError as exc:  # ELOOP, ENOTDIR, EACCES, ENAMETOOLONG
        raise BadInputError(os_reason(exc), path) from None


def require_file(path: Path) -> None:
    """Raise BadInputError unless ``path`` is an existing regular file (a symbolic link
    loop is named as one, not as a missing file)."""
    if not stat.S_ISREG(_stat(Path(path)).st_mode):
        raise BadInputError("not a regular file", path)


def os_reason(exc: OSError) -> str:
    """An OSError in words (a symbolic link loop named as one)."""
    reason = {errno.ELOOP: "a loop of symbolic links", errno.ENOENT: "no such file"}
    return reason.get(exc.errno, exc.strerror or type(exc).__name__)


def open_regular(path, max_bytes: int | None = None):
    """Open ``path`` for binary reading, refusing anything but a regular file without
    blocking: the open is non-blocking (a FIFO with no writer returns at once) and the
    opened descriptor is checked with fstat, so a file swapped after a check is caught.
    ``max_bytes``: refuse a larger file before reading any of it."""
    path = Path(path)
    require_file(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise BadInputError(f"cannot open: {os.strerror(exc.errno)}", path) from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise BadInputError("not a regular file", path)
    if max_bytes is not None and st.st_size > max_bytes:
        os.close(fd)
        raise BadInputError(f"file is {st.st_size} bytes, more than the limit of {max_bytes}",
                            path)
    if hasattr(os, "set_blocking"):
        os.set_blocking(fd, True)
    return os.fdopen(fd, "rb")
