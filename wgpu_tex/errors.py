"""The project's exception types: bad input (files, parameters) and GPU trouble."""
from __future__ import annotations

import os


class BadInputError(ValueError):
    """Input that cannot be used: names the file (if any), where in it, and what was wrong."""

    def __init__(self, message: str, path: str | os.PathLike | None = None,
                 position: str | None = None):
        self.path = None if path is None else os.fspath(path)
        self.position = position
        self.detail = message
        where = ""
        if self.path is not None:
            where = self.path + (f" ({position})" if position else "") + ": "
        elif position:
            where = f"{position}: "
        super().__init__(where + message)


class GPUError(RuntimeError):
    """No usable adapter, a shader that does not compile, a lost device."""
