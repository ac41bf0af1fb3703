"""Every file the project writes goes through here: an output path is checked before any
work (``check_output_path``), and written atomically (``atomic_path``, ``write_bytes``,
``write_text``): a temporary file in the same folder, flushed and fsynced, then renamed
over the target. A failed write removes the temporary and leaves an existing file
byte-identical; a reader never sees a half-written file."""
from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import platform
import re
import secrets
import stat
from pathlib import Path

from wgpu_tex.errors import BadInputError


def _final_mode(path: Path) -> int:
    """The permission bits the output gets: an existing file's, else 0o666 minus umask."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def _fsync_dir(folder: Path) -> None:
    """Make the rename durable where the platform allows opening a folder (POSIX)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# The names of the files this module creates next to an output (a temporary being written,
# a probe of the folder): what a process killed mid-write can leave behind. Each carries
# a marker this program owns, so a cleaner can tell them from anyone else's files:
#   .wgpu_tex-HHHHHH-PID-TTTTTTTTTTTTTTTT.tmp.SUFFIX   (a temporary; SUFFIX the output's)
#   .wgpu_tex-HHHHHH-PID-TTTTTTTTTTTTTTTT.probe        (a probe of the folder)
# HHHHHH: 6 hex digits of the host name's hash, PID: the writing process, T: 16 random hex
# digits. Only a name matching TEMP_NAME exactly is ours (``temp_owner``).
TEMP_PREFIX = ".wgpu_tex-"
TEMP_GLOBS = (TEMP_PREFIX + "*",)     # a prefilter for glob; TEMP_NAME decides
TEMP_NAME = re.compile(r"\.wgpu_tex-(?P<host>[0-9a-f]{6})-(?P<pid>[1-9][0-9]{0,9})-"
                       r"[0-9a-f]{16}(?:\.tmp(?:\.[^./\\]{1,32})?|\.probe)\Z")


def host_tag() -> str:
    """This machine's 6 hex digits in a temporary's name."""
    return hashlib.sha1(platform.node().encode("utf-8", "replace")).hexdigest()[:6]


def temp_owner(name: str):
    """(host tag, pid) of a temporary or probe this module made, from its file name;
    None for any other name."""
    m = TEMP_NAME.match(name)
    return (m["host"], int(m["pid"])) if m else None


def _create_temp(folder: Path, ending: str) -> Path:
    """Create (O_EXCL, mode 0o600) and close an empty file named with this program's
    marker in ``folder``; ``ending`` is ".tmp.png" or ".probe"."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        name = f"{TEMP_PREFIX}{host_tag()}-{os.getpid()}-{secrets.token_hex(8)}{ending}"
        try:
            fd = os.open(os.path.join(folder, name), flags, 0o600)
        except FileExistsError:
            continue
        os.close(fd)
        return Path(folder) / name
    raise FileExistsError(errno.EEXIST, "no unused temporary file name", os.fspath(folder))


def _temp_ending(path: Path) -> str:
    """".tmp" + the output's suffix (so format-guessing writers pick the right encoder),
    when the suffix fits the marker's pattern."""
    suffix = path.suffix
    return ".tmp" + (suffix if TEMP_NAME.match(f"{TEMP_PREFIX}000000-1-{'0' * 16}.tmp{suffix}")
                     else "")


@contextlib.contextmanager
def atomic_path(path, mkdir: bool = True):
    """Yield a temporary path next to ``path`` (same suffix, so format-guessing writers
    such as imageio or trimesh pick the right encoder). When the block ends normally the
    temporary is fsynced and renamed onto ``path``; when it raises, the temporary is
    removed and ``path`` is untouched. OSErrors become BadInputError naming ``path``."""
    path = Path(path)
    tmp = None
    try:
        if mkdir:
            path.parent.mkdir(parents=True, exist_ok=True)
        tmp = _create_temp(path.parent, _temp_ending(path))
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, _final_mode(path))
        os.replace(tmp, path)
        tmp = None
        _fsync_dir(path.parent)
    except OSError as exc:
        reason = os.strerror(exc.errno) if exc.errno else str(exc)
        if exc.errno == errno.ENOSPC:
            reason = "no space left on the device"
        raise BadInputError(f"cannot write: {reason} (nothing was changed)", path) from exc
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                tmp.unlink()


def write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()


def write_text(path, text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically."""
    write_bytes(path, text.encode(encoding))


def _suffix_ok(path: Path, suffixes) -> bool:
    return suffixes is None or path.suffix.lower() in suffixes


def check_output_path(path, suffixes=None, what: str = "output") -> Path:
    """Refuse, before any rendering, an output we could not write: a suffix not in
    ``suffixes`` (lower case, with the dot), an existing directory or non-regular file
    (a FIFO, a device), a folder that is missing, is a file, or where a file cannot be
    created (read-only, /proc, no permission: probed by creating and removing a
    temporary file). Returns the path."""
    path = Path(path)
    if not path.name or path.name in (".", ".."):
        raise BadInputError(f"{what} needs a file name", path)
    if not _suffix_ok(path, suffixes):
        raise BadInputError(f"{what} must end in one of {', '.join(suffixes)}", path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        st = None
    except OSError as exc:  # under a file (ENOTDIR), a symlink loop, no permission
        raise BadInputError(f"cannot write {what} here: {os.strerror(exc.errno)}", path) from None
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise BadInputError(f"{what} is a directory", path)
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise BadInputError(f"{what} exists and is not a regular file", path)
    folder = path.parent
    if not folder.exists():
        raise BadInputError(f"folder {os.fspath(folder)!r} does not exist", path)
    if not folder.is_dir():
        raise BadInputError(f"{os.fspath(folder)!r} is not a folder", path)
    try:
        probe = _create_temp(folder, ".probe")
    except OSError as exc:
        reason = os.strerror(exc.errno) if exc.errno else str(exc)
        raise BadInputError(f"cannot create files in folder {os.fspath(folder)!r}: {reason}",
                            path) from None
    os.unlink(probe)
    return path
