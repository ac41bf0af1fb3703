"""The on-disk caches' one file format and the rules for trusting a cache file.

A cache file is::

    WGPU_TEX_CACHE/1\\n                       magic and the container's format version
    {"bytes": N, "key": K, "sha256": H[, "hmac": M]}\\n   one JSON line (<= 4 kB)
    payload                                  N bytes

``K`` is what the entry was written for (JSON: the parameters of a marble, the hash of
what cffi parsed); ``H`` the SHA-256 of the payload; ``M``, in a keyed entry, an
HMAC-SHA256 of the canonical JSON of ``bytes``/``key``/``sha256`` under a per-user secret
(:data:`SECRET_NAME` in the entry's folder: 32 random bytes, mode 0600). :func:`read`
returns the payload only when every field matches exactly (no other field either); any
mismatch, truncation, garbage, or a file that is not safe to read is a miss (None), never
an exception: the caller rebuilds the entry and :func:`write` replaces it.

What is safe to read. A cache file is opened non-blocking, without following a symbolic
link (``O_NONBLOCK | O_NOFOLLOW``) and checked with ``fstat`` on the opened descriptor, so
a FIFO, a device or a link (to anything) is a miss and cannot block; a file larger than
the caller's bound is not read. A file owned by another user or writable by its group or
others is ignored, and so is every folder from the cache root down to the entry's that
is owned by another user or is group/other-writable without the sticky bit: such a cache
is treated as absent (not read, not written; an unsafe file in a safe folder is replaced
by a safe one) and one informational line goes to the ``wgpu_tex.cache`` logger (shown
with ``-v``), the first time in a process. Folders this
module creates are 0700 and files 0600 (whatever the umask), so that what it writes
passes its own checks. Writes are atomic: a 0600 temporary file next to the entry (made
and named by ``io.atomic``), fsynced, renamed over it (``io.atomic``'s writer is not used
as is because it gives the file the umask's mode, which may be group-writable).

Why keyed entries. The marble cache holds plain bytes: a SHA-256 suffices to catch
corruption, and a file that only the user could have written is the user's. The cffi
parse cache (``gpu/warmup.py``) holds cffi's model types and pycparser's syntax trees;
they must be pickled, because cffi's declarations are a graph of objects compared by
identity (a struct type is the same object wherever it is named) that only pickle
rebuilds in the ~2 ms the warm start-up allows (a plain-data encoding would have to
rebuild that graph object by object in Python, as slowly as parsing again). A pickle can
run code when it is loaded, so a keyed entry is unpickled only after its HMAC, under a
secret no other user can read, proves that this user's own process wrote it for this
key: a planted file, a copy from another machine or a stale entry cannot match. As a
second wall, :func:`restricted_loads` resolves only classes of the modules the caller
names (``cffi.model``, ``pycparser.c_ast``...), never ``os.system`` or any other callable.
"""
from __future__ import annotations

import hashlib
import hmac
import io
import json
import logging
import os
import pickle
import stat
import tempfile
import threading
from pathlib import Path

from wgpu_tex.io import atomic as _atomic

FORMAT = 1
MAGIC = b"WGPU_TEX_CACHE/%d\n" % FORMAT
HEADER_MAX = 4096            # bytes of the JSON line
SECRET_NAME = "secret.key"
SECRET_BYTES = 32
FOLDER_MODE, FILE_MODE = 0o700, 0o600

log = logging.getLogger("wgpu_tex.cache")
_said: set = set()
_secrets: dict = {}          # folder -> the secret read or made by this process
_secret_lock = threading.Lock()

_READ_FLAGS = (os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOFOLLOW", 0)
               | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0))


def _note(message: str, kind: str | None = None) -> None:
    """One informational line per process and ``kind`` (default: the message itself),
    to the logger, not stderr."""
    kind = message if kind is None else kind
    if kind not in _said:
        _said.add(kind)
        log.info(message)


def _uid():
    return os.geteuid() if hasattr(os, "geteuid") else None


def _owned_safely(st: os.stat_result, path, what: str, folder: bool) -> bool:
    """Whether ``st`` (of ``path``) is this user's and writable by no one else (a folder
    writable by others is fine with the sticky bit); when not, say so once."""
    uid = _uid()
    if uid is None:          # Windows: the user's LOCALAPPDATA; no POSIX owners to check
        return True
    if st.st_uid != uid:
        _note(f"ignoring the cache {what} {os.fspath(path)}: owned by another user "
              f"(uid {st.st_uid})", "ignored")
        return False
    if st.st_mode & 0o022 and not (folder and st.st_mode & stat.S_ISVTX):
        _note(f"ignoring the cache {what} {os.fspath(path)}: writable by other users "
              f"(mode {stat.S_IMODE(st.st_mode):o}; chmod go-w to use it)", "ignored")
        return False
    return True


def _folders(folder: Path, root) -> list:
    """``folder`` and its parents up to ``root`` (just ``folder`` when ``root`` is None
    or not above it)."""
    folder = Path(folder)
    if root is None:
        return [folder]
    root = Path(root)
    out = [folder]
    while out[-1] != root and out[-1].parent != out[-1]:
        out.append(out[-1].parent)
    return out if out[-1] == root else [folder]


def trusted_folder(folder, root=None) -> bool:
    """Whether ``folder`` and each folder up to ``root`` exist, are folders, are this
    user's and are not writable by others (sticky bit excepted). A missing one is False
    without a note (simply no cache yet)."""
    for f in _folders(folder, root):
        try:
            st = os.stat(f)
        except OSError:
            return False
        if not stat.S_ISDIR(st.st_mode):
            _note(f"ignoring the cache folder {os.fspath(f)}: not a folder", "ignored")
            return False
        if not _owned_safely(st, f, "folder", folder=True):
            return False
    return True


def make_folder(folder, root=None) -> None:
    """Create ``folder`` (and missing parents) as 0700 whatever the umask. Raises OSError."""
    folder = Path(folder)
    missing = []
    probe = folder
    while not probe.exists() and probe.parent != probe:
        missing.append(probe)
        probe = probe.parent
    for f in reversed(missing):
        try:
            os.mkdir(f, FOLDER_MODE)
        except FileExistsError:
            continue
        os.chmod(f, FOLDER_MODE)     # mkdir's mode is masked by the umask


def _read_private(path: Path, max_bytes: int) -> bytes | None:
    """The whole of ``path`` when it is a regular file (not a link, FIFO or device) of
    this user's, writable by no one else, of at most ``max_bytes``; else None. Never
    blocks, never raises."""
    try:
        fd = os.open(path, _READ_FLAGS)
    except OSError:
        return None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_size > max_bytes:
            return None
        if not _owned_safely(st, path, "file", folder=False):
            return None
        chunks, left = [], max_bytes + 1
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 24))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
        data = b"".join(chunks)
        return data if len(data) <= max_bytes else None
    except OSError:
        return None
    finally:
        os.close(fd)


def _temp_beside(path: Path) -> Path:
    """An empty 0600 temporary next to ``path``, named as ``io.atomic`` names its own
    (so that a cleaner of what a killed writer left knows it)."""
    create = getattr(_atomic, "_create_temp", None)
    if create is not None:
        return create(path.parent, _atomic._temp_ending(path))
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.",
                                suffix=".tmp" + path.suffix)
    os.close(fd)
    return Path(name)


def _write_private(path: Path, data: bytes, replace: bool = True) -> bool:
    """Write ``data`` to ``path`` atomically as a 0600 file: a temporary beside it
    (mkstemp: 0600 from the start), fsynced, then renamed over ``path`` (``replace``) or
    linked to it only where nothing is yet (False when something was). Raises OSError."""
    folder = path.parent
    tmp = _temp_beside(path)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if replace:
            os.replace(tmp, path)
            tmp = None
        else:
            try:
                os.link(tmp, path)
            except FileExistsError:
                return False
        _atomic._fsync_dir(folder)
        return True
    finally:
        if tmp is not None:
            try:
                tmp.unlink()
            except OSError:
                pass


def _secret(folder: Path, create: bool) -> bytes | None:
    """The per-user secret of ``folder`` (a trusted folder): read from its
    :data:`SECRET_NAME` when that is a regular 0600-or-stricter file of this user's of
    the right length, else (``create``) a fresh one written there. None when there is none
    (and ``create`` is False) or it cannot be made."""
    folder = Path(folder)
    with _secret_lock:
        found = _secrets.get(folder)
        if found is not None:
            return found
        path = folder / SECRET_NAME
        data = _read_private(path, SECRET_BYTES)
        if data is not None and len(data) == SECRET_BYTES:
            try:
                st = os.stat(path, follow_symlinks=False)
                private = _uid() is None or not st.st_mode & 0o077
            except OSError:
                private = False
            if private:
                _secrets[folder] = data
                return data
            _note(f"the cache secret {os.fspath(path)} is readable by others: made anew")
            data = None
        if not create:
            return None
        fresh = os.urandom(SECRET_BYTES)
        try:
            if os.path.lexists(path):       # a bad one (or a link, a FIFO): replaced
                _write_private(path, fresh, replace=True)
            elif not _write_private(path, fresh, replace=False):
                # another process made it first: use that one
                data = _read_private(path, SECRET_BYTES)
                if data is None or len(data) != SECRET_BYTES:
                    return None
                fresh = data
        except OSError:
            return None
        _secrets[folder] = fresh
        return fresh


def _canonical(key) -> str:
    return json.dumps(key, sort_keys=True, separators=(",", ":"))


def _meta(key, payload, secret: bytes | None) -> dict:
    meta = {"bytes": len(payload), "key": json.loads(_canonical(key)),
            "sha256": hashlib.sha256(payload).hexdigest()}
    if secret is not None:
        meta["hmac"] = hmac.new(secret, _canonical(meta).encode(), hashlib.sha256).hexdigest()
    return meta


def header(key, payload: bytes, secret: bytes | None = None) -> bytes:
    """The magic line and JSON line that precede ``payload`` in a cache file."""
    return MAGIC + json.dumps(_meta(key, payload, secret), sort_keys=True).encode() + b"\n"


def read(path, key, max_payload: int, *, keyed: bool = False, root=None) -> bytes | None:
    """The payload of the cache file ``path`` written for ``key`` (JSON-able), when the
    file and its folders (up to ``root``) are safe to read and its header (magic, format,
    key, length, SHA-256 and, ``keyed``, the HMAC under this user's secret) matches;
    None otherwise. At most ``max_payload`` bytes of payload; never raises."""
    try:
        path = Path(path)
        if not trusted_folder(path.parent, root):
            return None
        secret = _secret(path.parent, create=False) if keyed else None
        if keyed and secret is None:
            return None
        data = _read_private(path, len(MAGIC) + HEADER_MAX + 1 + max_payload)
        if data is None or not data.startswith(MAGIC):
            return None
        end = data.find(b"\n", len(MAGIC), len(MAGIC) + HEADER_MAX + 1)
        if end < 0:
            return None
        meta = json.loads(data[len(MAGIC):end])
        payload = data[end + 1:]
        if (len(payload) > max_payload or not isinstance(meta, dict) or meta.get("bytes") != len(payload)
                or meta.get("key") != json.loads(_canonical(key))):
            return None
        want = _meta(key, payload, secret)
        if set(meta) != set(want) or not all(
                isinstance(meta[k], str) and hmac.compare_digest(meta[k], want[k])
                for k in ("sha256", "hmac") if k in want):
            return None
        return payload
    except (ValueError, TypeError, OSError, RecursionError):
        return None


def write(path, key, payload: bytes, *, keyed: bool = False, root=None) -> bool:
    """Write ``payload`` as the cache file ``path`` for ``key``, atomically, creating its
    folder (0700). False, without writing, when a folder up to ``root`` is not safe (see
    :func:`trusted_folder`) or, ``keyed``, no secret can be made. Raises OSError when the
    folder cannot be created or written."""
    path = Path(path)
    make_folder(path.parent, root)
    if not trusted_folder(path.parent, root):
        return False
    secret = _secret(path.parent, create=True) if keyed else None
    if keyed and secret is None:
        return False
    _write_private(path, header(key, payload, secret) + payload)
    return True


class _RestrictedUnpickler(pickle.Unpickler):
    allowed: frozenset = frozenset()

    def find_class(self, module, name):
        if module in self.allowed and "." not in name:
            obj = getattr(__import__(module, fromlist=[name]), name, None)
            if isinstance(obj, type) and obj.__module__ in self.allowed:
                return obj
        raise pickle.UnpicklingError(f"{module}.{name} is not allowed in a cache file")


def restricted_loads(blob: bytes, modules, persistent_load=None):
    """Unpickle ``blob`` resolving only classes defined in ``modules`` (names); with
    ``persistent_load`` for persistent ids. Raises on anything else."""
    unpickler = _RestrictedUnpickler(io.BytesIO(blob))
    unpickler.allowed = frozenset(modules)
    if persistent_load is not None:
        unpickler.persistent_load = persistent_load
    return unpickler.load()
