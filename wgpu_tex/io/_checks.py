"""Checks and message helpers shared by the loaders."""
from __future__ import annotations

from pathlib import Path

from wgpu_tex.errors import BadInputError


def show_token(tok: bytes) -> str:
    """A token for an error message: at most 40 characters, undecodable bytes escaped."""
    return tok[:40].decode("ascii", "backslashreplace")


def require_file(path: Path) -> None:
    """Raise BadInputError unless ``path`` is an existing regular file."""
    if not path.exists():
        raise BadInputError("no such file", path)
    if not path.is_file():
        raise BadInputError("not a regular file", path)
