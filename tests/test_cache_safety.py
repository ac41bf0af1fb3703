"""The on-disk caches (issue 29) cannot run foreign code, hang, or be poisoned: a planted
pickle is never unpickled, a FIFO never blocks, a damaged entry is rebuilt, a cache that
other users can write is ignored (with one log line, not stderr), for the cffi parse cache
(``gpu/warmup.py``) and the marble volume cache (``scene/procedural.py``) alike, both
through ``io/cache.py``."""
from __future__ import annotations

import json
import logging
import os
import pickle
import shlex
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wgpu_tex.io import cache as C
from wgpu_tex.scene import procedural as R

CLI = Path(sys.executable).parent / "wgpu-tex"
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


def _env(xdg: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "WGPU_TEX_NO_WARMUP"}
    env["XDG_CACHE_HOME"] = str(xdg)
    return env


def _info(xdg: Path, timeout: float = 90) -> subprocess.CompletedProcess:
    """``wgpu-tex info`` with its cache under ``xdg``; fails the test if it hangs."""
    cmd = [str(CLI), "info"] if CLI.exists() else [sys.executable, "-m", "wgpu_tex", "info"]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=_env(xdg))
    except subprocess.TimeoutExpired:
        pytest.fail(f"wgpu-tex info did not finish within {timeout} s")
    assert res.returncode == 0, res.stderr
    return res


def _cparse(xdg: Path) -> Path:
    return xdg / "wgpu_tex" / "cparse"


def _entries(xdg: Path) -> list[Path]:
    return sorted(p for p in _cparse(xdg).iterdir()
                  if p.suffix in (".declarations", ".types", ".pickle"))


def _valid(path: Path, xdg: Path) -> bytes | None:
    """The payload of a parse-cache entry when it passes every check (HMAC included)."""
    from wgpu_tex.gpu.warmup import MAX_ENTRY
    C._secrets.clear()        # read the secret file again (a run may have made a new one)
    return C.read(path, path.name, MAX_ENTRY, keyed=True, root=xdg / "wgpu_tex")


@pytest.fixture(scope="module")
def primed(tmp_path_factory) -> Path:
    """A cache folder filled by one ``wgpu-tex info`` run."""
    xdg = tmp_path_factory.mktemp("primed") / "xdg"
    _info(xdg)
    entries = _entries(xdg)
    assert {p.suffix for p in entries} >= {".declarations", ".types"}, entries
    return xdg


@pytest.fixture
def xdg(primed, tmp_path) -> Path:
    """A private copy of the primed cache folder (modes kept)."""
    dst = tmp_path / "xdg"
    shutil.copytree(primed, dst)
    for p in _entries(dst):
        assert _valid(p, dst) is not None, p
    return dst


# ----------------------------------------------------------------------------- planted pickles

class _Evil:
    """Creates ``marker`` when unpickled."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {shlex.quote(str(self.marker))}",)


@pytest.mark.parametrize("how", ["raw", "unkeyed", "forged", "signed"])
def test_planted_pickle_is_not_run_on_start(xdg, tmp_path, how):
    """raw: a bare pickle; unkeyed: in the cache format with a right SHA-256 but no HMAC;
    forged: with an HMAC under a guessed secret; signed: under the user's real secret
    (as if it leaked), where the restricted unpickler is the wall."""
    marker = tmp_path / "pwned"
    evil = pickle.dumps(_Evil(marker), protocol=pickle.HIGHEST_PROTOCOL)
    pickle.loads(evil)                                   # the payload does work ...
    assert marker.exists()
    marker.unlink()
    entries = _entries(xdg)
    for p in entries:
        if how == "raw":
            p.write_bytes(evil)
        elif how == "unkeyed":
            p.write_bytes(C.header(p.name, evil) + evil)
        elif how == "forged":
            p.write_bytes(C.header(p.name, evil, secret=bytes(C.SECRET_BYTES)) + evil)
        else:
            C._secrets.clear()
            assert C.write(p, p.name, evil, keyed=True, root=xdg / "wgpu_tex")
            assert _valid(p, xdg) == evil
    res = _info(xdg)
    assert not marker.exists(), f"a planted pickle ({how}) ran on start-up"
    assert "ignoring" not in res.stderr and "Traceback" not in res.stderr, res.stderr
    for p in entries:                                    # ... and each entry was rebuilt
        payload = _valid(p, xdg)
        assert payload is not None and payload != evil, p
        assert b"system" not in payload


# ----------------------------------------------------------------------------- FIFOs

@pytest.mark.parametrize("which", ["entries", "secret"])
def test_fifo_named_like_a_cache_entry_does_not_block(xdg, which):
    targets = _entries(xdg) if which == "entries" else [_cparse(xdg) / C.SECRET_NAME]
    for p in targets:
        p.unlink()
        os.mkfifo(p)
    _info(xdg, timeout=60)
    for p in _entries(xdg):                              # replaced by real, valid entries
        assert stat.S_ISREG(os.lstat(p).st_mode) and _valid(p, xdg) is not None, p
    assert stat.S_ISREG(os.lstat(_cparse(xdg) / C.SECRET_NAME).st_mode)


def test_fifo_is_refused_by_the_reader_without_blocking(tmp_path):
    fifo = tmp_path / "x.rgb"
    os.mkfifo(fifo)
    assert C.read(fifo, "k", 100) is None
    link = tmp_path / "link.rgb"
    link.symlink_to(fifo)
    assert C.read(link, "k", 100) is None


# ----------------------------------------------------------------------------- damaged entries

def _damage(data: bytes, how: str) -> bytes:
    if how == "truncated":
        return data[: len(data) // 2]
    if how == "payload_bit":
        i = len(data) - 100
        return data[:i] + bytes([data[i] ^ 0x01]) + data[i + 1:]
    if how == "header_bit":
        i = data.index(b'"sha256": "') + 12
        return data[:i] + bytes([data[i] ^ 0x01]) + data[i + 1:]
    if how == "old_format":                               # the pre-issue-29 plain pickle
        return data.split(b"\n", 2)[2]
    return b"garbage\n" * 10


@pytest.mark.parametrize("how", ["truncated", "payload_bit", "header_bit", "old_format", "garbage"])
def test_damaged_parse_cache_entry_is_rebuilt(xdg, how):
    entries = _entries(xdg)
    before = {p: p.read_bytes() for p in entries}
    for p in entries:
        p.write_bytes(_damage(before[p], how))
        assert _valid(p, xdg) is None, p                 # the damage is seen
    _info(xdg)
    for p in entries:
        assert _valid(p, xdg) is not None, p             # rewritten, valid again
        assert p.read_bytes() != _damage(before[p], how)
        assert len(p.read_bytes()) == len(before[p])     # the same entry again


# ----------------------------------------------------------------------------- unsafe folders

PROBE = """
import json, logging, sys
if sys.argv[1] == "log":
    logging.basicConfig(level=logging.INFO, format="LOG %(name)s: %(message)s")
from wgpu_tex.gpu import warmup
cached = warmup.cache_parses()
warmup.preparse()
decl = cached.declarations
print(json.dumps({"declared": [decl.hits, decl.misses], "hits": cached.hits}))
"""


def _probe(xdg: Path, mode: str = "quiet") -> tuple[dict, str]:
    res = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True,
                         timeout=90, env=_env(xdg))
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1]), res.stderr


def _make_unsafe(xdg: Path, how: str) -> None:
    cparse = _cparse(xdg)
    if how == "world_writable":
        os.chmod(cparse, 0o777)
    elif how == "group_writable":
        os.chmod(cparse, 0o770)
    elif how == "root_world_writable":
        os.chmod(cparse.parent, 0o777)
    elif how == "file_writable":
        for p in _entries(xdg):
            os.chmod(p, 0o666)
    elif how == "file_other_owner":
        for p in _entries(xdg):
            os.chown(p, 54321, 54321)
    elif how == "folder_other_owner":
        os.chown(cparse, 54321, 54321)


UNSAFE = ["world_writable", "group_writable", "root_world_writable", "file_writable",
          pytest.param("file_other_owner", marks=pytest.mark.skipif(not IS_ROOT, reason="chown")),
          pytest.param("folder_other_owner", marks=pytest.mark.skipif(not IS_ROOT, reason="chown"))]


def test_safe_cache_folder_is_read(xdg):
    """The control of the next test: the same probe sees the entries when all is safe,
    and a sticky world-writable folder (like /tmp) is still the user's."""
    assert _probe(xdg)[0]["declared"] == [1, 0]
    os.chmod(_cparse(xdg), 0o1777)
    assert _probe(xdg)[0]["declared"] == [1, 0]


@pytest.mark.parametrize("how", UNSAFE)
def test_cache_other_users_can_write_is_ignored(xdg, how):
    """Not read; an unsafe folder is not written either, an unsafe file in a safe folder
    is replaced by a safe one."""
    before = {p: (p.read_bytes(), os.stat(p).st_mtime_ns) for p in _entries(xdg)}
    _make_unsafe(xdg, how)
    found, err = _probe(xdg, "log")
    assert found["declared"] == [0, 1] and found["hits"] == 0, found   # nothing read
    notes = [line for line in err.splitlines() if line.startswith("LOG wgpu_tex.cache")]
    assert len(notes) == 1 and "ignoring the cache" in notes[0], err    # one log line
    _make_unsafe(xdg, how)
    found, err = _probe(xdg)
    assert found["declared"] == [0, 1], found
    assert "ignoring" not in err, err                                   # no stderr spam
    after = {p: (p.read_bytes(), os.stat(p).st_mtime_ns) for p in _entries(xdg)}
    if how.startswith("file"):
        for p in _entries(xdg):
            st = os.stat(p)
            assert stat.S_IMODE(st.st_mode) == 0o600 and st.st_uid == os.geteuid(), p
            assert _valid(p, xdg) is not None
    else:
        assert after == before                           # nor written there
    assert not (_cparse(xdg) / C.SECRET_NAME).stat().st_mode & 0o077


def test_secret_readable_by_others_is_replaced(xdg):
    secret = _cparse(xdg) / C.SECRET_NAME
    old = secret.read_bytes()
    os.chmod(secret, 0o644)
    assert _probe(xdg)[0]["declared"] == [0, 1]          # entries under a leaked key: not read
    assert secret.read_bytes() != old and stat.S_IMODE(secret.stat().st_mode) == 0o600
    assert _probe(xdg)[0]["declared"] == [1, 0]          # rewritten under the new one


# ----------------------------------------------------------------------------- the reader

def test_reader_checks_every_field(tmp_path):
    path = tmp_path / "e.bin"
    body = b"payload bytes"
    assert C.write(path, {"a": 1}, body)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert C.read(path, {"a": 1}, 100) == body
    assert C.read(path, {"a": 2}, 100) is None                       # another key
    assert C.read(path, {"a": 1}, len(body) - 1) is None             # over the bound
    assert C.read(path, {"a": 1}, 100, keyed=True) is None           # not signed
    meta = json.loads(path.read_bytes().split(b"\n")[1])
    path.write_bytes(C.MAGIC + json.dumps(dict(meta, extra=1)).encode() + b"\n" + body)
    assert C.read(path, {"a": 1}, 100) is None                       # a field too many
    path.write_bytes(b"WGPU_TEX_CACHE/2\n" + json.dumps(meta).encode() + b"\n" + body)
    assert C.read(path, {"a": 1}, 100) is None                       # another format
    C.write(path, {"a": 1}, body)
    link = tmp_path / "link.bin"
    link.symlink_to(path)
    assert C.read(link, {"a": 1}, 100) is None                       # not through a link
    assert C.read(tmp_path / "missing", {"a": 1}, 100) is None


# ----------------------------------------------------------------------------- marble cache

@pytest.fixture
def marble_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    R._marble_cached.cache_clear()
    C._said.clear()
    yield tmp_path / "xdg" / "wgpu_tex"
    R._marble_cached.cache_clear()
    C._said.clear()


@pytest.mark.parametrize("how", ["truncated", "payload_bit", "header_bit", "garbage"])
def test_marble_cache_refuses_a_corrupt_entry_and_rebuilds_it(marble_cache, how):
    truth = R.generate_marble((10, 10, 10), 3)
    path = R.marble_cache_path(10, 3)
    R.marble_volume(10, 3)
    good = path.read_bytes()
    path.write_bytes(_damage(good, how))
    params, nbytes = R.marble_cache_params((10, 10, 10), 3), truth.nbytes
    assert R.read_cache(path, params, nbytes) is None                # refused
    R._marble_cached.cache_clear()
    np.testing.assert_array_equal(R.marble_volume(10, 3), truth)
    assert path.read_bytes() == good                                 # rebuilt, identical
    assert R.read_cache(path, params, nbytes) == truth.tobytes()
    assert oct(stat.S_IMODE(path.stat().st_mode)) == oct(0o600)
    assert oct(stat.S_IMODE(marble_cache.stat().st_mode)) == oct(0o700)


def test_marble_cache_other_users_can_write_is_ignored(marble_cache, caplog, capsys):
    path = R.marble_cache_path(8, 0)
    planted = np.full((8, 8, 8, 3), 7, np.uint8)
    R.write_cache(path, R.marble_cache_params((8, 8, 8), 0), planted.tobytes())
    np.testing.assert_array_equal(R.marble_volume(8, 0), planted)   # control: read when safe
    R._marble_cached.cache_clear()
    os.chmod(marble_cache, 0o777)
    with caplog.at_level(logging.INFO, logger="wgpu_tex.cache"):
        for seed in (0, 0, 1):
            R._marble_cached.cache_clear()
            np.testing.assert_array_equal(R.marble_volume(8, seed),
                                          R.generate_marble((8, 8, 8), seed))
    notes = [r for r in caplog.records if r.name == "wgpu_tex.cache"]
    assert len(notes) == 1 and "writable by other users" in notes[0].getMessage(), notes
    assert "ignoring" not in capsys.readouterr().err
    assert path.read_bytes().endswith(planted.tobytes())            # not rewritten there
    assert not R.marble_cache_path(8, 1).exists()                   # nothing written there
