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


#: The command line's exit statuses for an input file (sysexits.h): a file it was given
#: to read that is missing or cannot be read (a folder, a FIFO, no permission), and one
#: whose content is not what it should be (a malformed mesh, image, volume or manifest).
EX_DATAERR = 65
EX_NOINPUT = 66


class InputFileError(BadInputError):
    """A :class:`BadInputError` about an input file: ``kind`` is ``"missing"`` (absent or
    unreadable: exit status :data:`EX_NOINPUT`) or ``"invalid"`` (read, but its content
    cannot be used: :data:`EX_DATAERR`)."""

    KINDS = ("missing", "invalid")

    def __init__(self, message: str, path: str | os.PathLike, position: str | None = None,
                 kind: str = "invalid"):
        if kind not in self.KINDS:
            raise ValueError(f"kind must be one of {self.KINDS}, not {kind!r}")
        super().__init__(message, path, position)
        self.kind = kind

    @property
    def missing(self) -> bool:
        return self.kind == "missing"

    @property
    def exit_status(self) -> int:
        return EX_NOINPUT if self.missing else EX_DATAERR
