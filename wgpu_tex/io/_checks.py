"""Checks and message helpers shared by the loaders."""
from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from wgpu_tex.errors import BadInputError


def show_token(tok: bytes) -> str:
    """A token for an error message: at most 40 characters, undecodable bytes escaped."""
    return tok[:40].decode("ascii", "backslashreplace")


def require_file(path: Path) -> None:
    """Raise BadInputError unless ``path`` is an existing regular file (a symbolic link
    loop is named as one, not as a missing file)."""
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        raise BadInputError(os_reason(exc), path) from None
    if not stat.S_ISREG(mode):
        raise BadInputError("not a regular file", path)


def os_reason(exc: OSError) -> str:
    """An OSError in words (a symbolic link loop named as one)."""
    reason = {errno.ELOOP: "a loop of symbolic links", errno.ENOENT: "no such file"}
    return reason.get(exc.errno, exc.strerror or type(exc).__name__)
