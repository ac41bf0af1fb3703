"""Nothing lost, nothing silently wrong (issue 19): outputs written atomically and checked
before any work, bounded reading (pixel and voxel limits checked from headers, only
regular files opened, mip chains without a float copy of level 0), caches with checked
headers, inputs read as meant (CMYK and other modes, EXIF orientation), numeric options
checked and options without effect warned about.

Every case is checked for its exit status, one line on stderr naming the path or flag, no
traceback, and existing files byte-identical after a failure. Cases that need a real
failing file system (a full or read-only tmpfs) run only as root where mounting works."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from wgpu_tex.apps import cli, options
from wgpu_tex.errors import BadInputError
from wgpu_tex.io import atomic, limits, load_image, load_volume, read_ppm, save_image
from wgpu_tex.io import save_volume, write_ppm
from wgpu_tex.scene import procedural as R
from wgpu_tex.scene.textures import mip_chain

OLD = b"the earlier output, which must survive\n"


def _one_line(capsys, argv, needle, status=2) -> str:
    code = cli.main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == status, (code, err)
    assert len(lines) == 1, err
    assert lines[0].startswith("wgpu-tex: ") and str(needle) in lines[0], err
    assert "Traceback" not in err
    return lines[0]


def _listing(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


@pytest.fixture
def no_render(monkeypatch):
    """Any rendering fails the test: the output must be refused before it."""
    from wgpu_tex.gpu import renderer

    def refuse(*a, **k):
        raise AssertionError("rendering started before the output was checked")
    monkeypatch.setattr(renderer, "default_renderer", refuse)


def _mount_tmpfs(folder: Path, *opts: str) -> bool:
    folder.mkdir(parents=True, exist_ok=True)
    if os.name != "posix" or os.geteuid() != 0:
        return False
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", ",".join(opts), "tmpfs", str(folder)],
                       capture_output=True)
    return r.returncode == 0


def _umount(folder: Path):
    subprocess.run(["umount", str(folder)], capture_output=True)


def _no_tmpfs():
    """Without a tmpfs the disk-full and read-only cases cannot run: a skip off root, a
    failure in CI, which runs as root and can mount one."""
    if os.environ.get("CI") and hasattr(os, "geteuid") and os.geteuid() == 0:
        pytest.fail("CI (root): could not mount a tmpfs for the disk-full / read-only cases")
    pytest.skip("cannot mount a tmpfs here (needs root)")


@pytest.fixture
def full_disk(tmp_path):
    """A 64 KiB tmpfs holding one small earlier output (root only)."""
    mnt = tmp_path / "full"
    if not _mount_tmpfs(mnt, "size=64k"):
        _no_tmpfs()
    try:
        yield mnt
    finally:
        _umount(mnt)


@pytest.fixture
def read_only_dir(tmp_path):
    """A read-only tmpfs holding old.png (EROFS stops root too)."""
    mnt = tmp_path / "ro"
    if not _mount_tmpfs(mnt, "size=1m"):
        _no_tmpfs()
    (mnt / "old.png").write_bytes(OLD)
    subprocess.run(["mount", "-o", "remount,ro", str(mnt)], check=True)
    try:
        yield mnt
    finally:
        _umount(mnt)


# ----------------------------------------------------------------------------- bad outputs

# (case, command template): {out} is the bad output path
COMMANDS = {
    "render": ["render", "carve", "--size", "8", "-o", "{out}"],
    "scene": ["scene", "carve", "torus", "--size", "16x8", "-o", "{out}"],
    "turntable": ["turntable", "torus", "--frames", "2", "--size", "8", "-o", "{out}"],
    "export-torus": ["export-torus", "-o", "{out}"],
    "make-volume": ["make-volume", "--size", "4", "4", "4", "-o", "{out}"],
    "make-probe": ["make-probe", "--size", "8", "-o", "{out}"],
}
SUFFIX = {"render": ".png", "scene": ".jpg", "turntable": ".gif", "export-torus": ".ply",
          "make-volume": ".rgb", "make-probe": ".ppm"}


def _bad_outputs(tmp_path: Path, suffix: str):
    """(name, path, fragment, file that must stay byte-identical or None)."""
    (tmp_path / f"dir{suffix}").mkdir()
    blocker = tmp_path / "file.txt"
    blocker.write_bytes(OLD)
    fifo = tmp_path / f"fifo{suffix}"
    os.mkfifo(fifo)
    loop = tmp_path / f"loop{suffix}"
    loop.symlink_to(loop)
    cases = [
        ("directory", tmp_path / f"dir{suffix}", "is a directory", None),
        ("missing folder", tmp_path / "missing" / f"x{suffix}", "does not exist", None),
        ("under a file", blocker / f"x{suffix}", "Not a directory", blocker),
        ("a FIFO", fifo, "not a regular file", None),
        ("symlink loop", loop, "symbolic links", None),
    ]
    if Path("/proc/self").is_dir():   # Linux: nobody, root included, creates files there
        cases.append(("in /proc", Path("/proc") / f"x{suffix}", "cannot create files", None))
    return cases


@pytest.mark.parametrize("command", list(COMMANDS))
def test_bad_output_paths_refused_before_work(tmp_path, capsys, no_render, command):
    for name, path, fragment, keep in _bad_outputs(tmp_path, SUFFIX[command]):
        before = _listing(tmp_path)
        argv = [a.replace("{out}", str(path)) for a in COMMANDS[command]]
        line = _one_line(capsys, argv, path)
        assert fragment in line, (name, line)
        assert _listing(tmp_path) == before, name        # nothing written, nothing left
        if keep is not None:
            assert keep.read_bytes() == OLD
    assert not (tmp_path / "missing").exists()
    assert Path(tmp_path / f"fifo{SUFFIX[command]}").is_fifo()


@pytest.mark.parametrize("command,suffix", [("render", ".gif"), ("render", ".exr"),
                                            ("turntable", ".png"), ("export-torus", ".png"),
                                            ("make-probe", ".txt")])
def test_unsupported_suffix_keeps_the_existing_file(tmp_path, capsys, no_render, command,
                                                    suffix):
    out = tmp_path / f"x{suffix}"
    out.write_bytes(OLD)
    argv = [a.replace("{out}", str(out)) for a in COMMANDS[command]]
    line = _one_line(capsys, argv, out)
    assert "end in" in line or "must end" in line
    assert out.read_bytes() == OLD and _listing(tmp_path) == {out.name: OLD}


def test_read_only_folder_refused_and_old_file_kept(read_only_dir, capsys, no_render):
    out = read_only_dir / "old.png"
    for argv in (COMMANDS["render"], COMMANDS["make-probe"]):
        argv = [a.replace("{out}", str(out)) for a in argv]
        assert "Read-only file system" in _one_line(capsys, argv, out)
    assert out.read_bytes() == OLD and sorted(os.listdir(read_only_dir)) == ["old.png"]


def test_demo_output_folder_checked_first(tmp_path, capsys, no_render):
    blocker = tmp_path / "file"
    blocker.write_bytes(OLD)
    _one_line(capsys, ["demo", "--out", str(blocker)], blocker)
    _one_line(capsys, ["demo", "--out", str(blocker / "sub")], blocker / "sub")
    assert blocker.read_bytes() == OLD


# ----------------------------------------------------------------------------- atomic writes

def _image(seed=0, shape=(64, 96, 4)):
    return np.random.default_rng(seed).integers(0, 256, shape, dtype=np.uint8)


@pytest.mark.parametrize("suffix", [".png", ".jpg", ".bmp", ".tif", ".ppm"])
def test_encoder_failure_mid_write_leaves_the_old_file(tmp_path, monkeypatch, suffix):
    out = tmp_path / f"a{suffix}"
    out.write_bytes(OLD)
    from PIL import Image

    def broken_save(self, fp, *a, **k):
        with open(fp, "wb") as f:
            f.write(b"half an image")
        raise RuntimeError("encoder died")
    monkeypatch.setattr(Image.Image, "save", broken_save)
    if suffix == ".ppm":   # our own encoder: make the write itself fail half way
        real_open = open

        def failing_open(path, mode="r", *a, **k):
            f = real_open(path, mode, *a, **k)
            if "w" in mode and str(path).endswith(".tmp.ppm"):
                f.write(b"P6\n")
                f.close()
                raise OSError(28, "No space left on device")
            return f
        monkeypatch.setattr("builtins.open", failing_open)
    with pytest.raises(BadInputError) as info:
        save_image(out, _image())
    assert str(out) in str(info.value)
    assert _listing(tmp_path) == {out.name: OLD}     # old file intact, no temporary left


def test_make_probe_encoder_failure_exit_2_old_file_kept(tmp_path, capsys, monkeypatch):
    out = tmp_path / "probe.png"
    out.write_bytes(OLD)
    from PIL import Image
    monkeypatch.setattr(Image.Image, "save", lambda *a, **k: (_ for _ in ()).throw(
        ValueError("simulated encoder failure")))
    assert "simulated encoder failure" in _one_line(
        capsys, ["make-probe", "--size", "16", "-o", str(out)], out)
    assert _listing(tmp_path) == {out.name: OLD}


def test_full_disk_keeps_the_old_files(full_disk, capsys):
    good = _image(1, (8, 8, 3))
    for name in ("old.png", "old.jpg", "old.ppm"):
        save_image(full_disk / name, good)
    save_volume(full_disk / "old.rgb", good[None])
    old = _listing(full_disk)
    big = _image(2, (256, 256, 3))            # ~196 KB of noise: cannot fit in 64 KiB
    writes = [(save_image, "old.png", big), (save_image, "old.jpg", big),
              (write_ppm, "old.ppm", big), (save_volume, "old.rgb", big[None]),
              (atomic.write_bytes, "old.png", bytes(200_000))]
    for write, name, data in writes:
        with pytest.raises(BadInputError, match="no space left") as info:
            write(full_disk / name, data)
        assert str(full_disk / name) in str(info.value)
        assert _listing(full_disk) == old, name       # old files intact, no temporary left
    np.testing.assert_array_equal(load_image(full_disk / "old.png"), good)
    line = _one_line(capsys, ["make-probe", "--size", "512", "-o", str(full_disk / "old.png")],
                     full_disk / "old.png")
    assert "no space left" in line
    assert _listing(full_disk) == old


def test_jpeg_gets_rgb_and_replaces_an_existing_jpeg(tmp_path):
    out = tmp_path / "a.jpg"
    out.write_bytes(OLD)
    smooth = np.zeros((32, 48, 4), np.uint8)
    smooth[..., 0] = np.linspace(0, 255, 48)[None, :]
    smooth[..., 1] = np.linspace(0, 255, 32)[:, None]
    smooth[..., 2] = 128
    smooth[..., 3] = 7                     # alpha is dropped, not written as a channel
    save_image(out, smooth)
    back = load_image(out)
    assert back.shape == (32, 48, 3)
    assert np.abs(back.astype(int) - smooth[..., :3]).max() <= 8
    assert _listing(tmp_path).keys() == {"a.jpg"}


def test_concurrent_writers_leave_one_whole_image(tmp_path):
    out = tmp_path / "same.png"
    images = [_image(k, (128, 128, 3)) for k in range(2)]

    def writer(img):
        for _ in range(10):
            save_image(out, img)
    threads = [threading.Thread(target=writer, args=(img,)) for img in images]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    got = load_image(out)
    assert any(np.array_equal(got, img) for img in images)
    assert _listing(tmp_path).keys() == {"same.png"}


def test_atomic_output_keeps_permissions_of_the_file_it_replaces(tmp_path):
    out = tmp_path / "a.json"
    out.write_text("{}")
    os.chmod(out, 0o640)
    atomic.write_text(out, json.dumps({"x": 1}))
    assert json.loads(out.read_text()) == {"x": 1}
    assert out.stat().st_mode & 0o777 == 0o640


# ----------------------------------------------------------------------------- bounded input

def _png_header_only(width: int, height: int) -> bytes:
    import struct
    import zlib

    def chunk(tag, data):
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    # a valid stream of all-zero rows, compressed: 13000^2 RGB is ~500 KB
    comp = zlib.compressobj(9)
    row = bytes(1 + 3 * width)
    body = b"".join(comp.compress(row) for _ in range(height)) + comp.flush()
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", body)
            + chunk(b"IEND", b""))


PEAK = """
import json, resource, sys, time
sys.argv = ["x"]
from wgpu_tex.errors import BadInputError
from wgpu_tex.io import load_image, load_volume, read_ppm
from wgpu_tex.scene import procedural
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
try:
    result = repr(%s)[:80]
except BadInputError as exc:
    result = "refused: " + str(exc)
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"result": result, "grew_kib": after - before,
                  "seconds": time.perf_counter() - t0}))
"""


def measure(expr: str, env=None) -> dict:
    """Run ``expr`` in a fresh Python: its result (or refusal) and the peak-RSS growth."""
    full_env = dict(os.environ, **(env or {}))
    p = subprocess.run([sys.executable, "-c", PEAK % expr], capture_output=True, text=True,
                       timeout=120, env=full_env)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


BOUND_KIB = 64 * 1024   # a refusal may grow the peak memory by at most 64 MiB


def test_big_png_refused_from_its_header(tmp_path):
    path = tmp_path / "big.png"
    path.write_bytes(_png_header_only(13000, 13000))
    assert path.stat().st_size < 2_000_000
    r = measure(f"load_image({str(path)!r})")
    assert r["result"].startswith("refused") and "more than the limit" in r["result"]
    assert str(path) in r["result"] and r["grew_kib"] < BOUND_KIB, r


def test_pixel_limit_env_and_option(tmp_path, capsys, monkeypatch):
    path = tmp_path / "small.png"
    save_image(path, _image(0, (4, 5, 3)))
    monkeypatch.setenv("WGPU_TEX_MAX_PIXELS", "19")
    with pytest.raises(BadInputError, match="5x4 = 20 pixels, more than the limit of 19"):
        load_image(path)
    monkeypatch.setenv("WGPU_TEX_MAX_PIXELS", "20")
    assert load_image(path).shape == (4, 5, 3)
    monkeypatch.delenv("WGPU_TEX_MAX_PIXELS")
    _one_line(capsys, ["--max-pixels", "10", "render", "torus", "--texture", str(path),
                       "-o", str(tmp_path / "o.png")], path)
    assert limits.max_pixels() == 10
    monkeypatch.delenv("WGPU_TEX_MAX_PIXELS")
    assert limits.max_pixels() == 8192 * 8192 < 89_478_485   # below Pillow's bomb limit
    monkeypatch.setenv("WGPU_TEX_MAX_PIXELS", "lots")
    with pytest.raises(BadInputError, match="WGPU_TEX_MAX_PIXELS"):
        load_image(path)


def test_ppm_read_only_as_far_as_its_header_says(tmp_path):
    """An 8 GiB sparse file whose header says 100x100: only the raster is read."""
    path = tmp_path / "sparse.ppm"
    raster = _image(3, (100, 100, 3))
    with open(path, "wb") as f:
        f.write(b"P6\n100 100\n255\n" + raster.tobytes())
        f.truncate(8 << 30)
    r = measure(f"read_ppm({str(path)!r}).sum()")
    assert r["result"] == repr(raster.astype(np.uint64).sum()) and r["grew_kib"] < BOUND_KIB, r
    np.testing.assert_array_equal(load_image(path), raster)


def test_huge_image_file_refused_before_opening(tmp_path):
    path = tmp_path / "sparse.png"
    with open(path, "wb") as f:
        f.write(_png_header_only(4, 4))
        f.truncate(limits.MAX_IMAGE_BYTES + 1)
    with pytest.raises(BadInputError, match="more than the limit"):
        load_image(path)


@pytest.mark.parametrize("side,env,fragment", [
    (1024, {"WGPU_TEX_MAX_VOXELS": "1000000"}, "more than the limit of 1000000"),
    (4096, {}, "at most 2048"),
])
def test_big_volume_refused_before_reading(tmp_path, side, env, fragment):
    path = tmp_path / "big.rgb"
    with open(path, "wb") as f:
        f.truncate(3 * side ** 3)           # sparse: costs no disk
    r = measure(f"load_volume({str(path)!r})", env)
    assert r["result"].startswith("refused") and fragment in r["result"], r
    assert str(path) in r["result"] and r["grew_kib"] < BOUND_KIB, r


def test_volume_limit_follows_the_memory_available(monkeypatch):
    monkeypatch.delenv("WGPU_TEX_MAX_VOXELS", raising=False)
    monkeypatch.setattr(limits, "available_memory", lambda: 160 * 1000)
    assert limits.max_voxels() == 10_000
    with pytest.raises(BadInputError, match="22x22x22 = 10648 voxels"):
        limits.check_voxels(22, 22, 22)
    limits.check_voxels(21, 21, 21)
    with pytest.raises(BadInputError, match="more than the limit of 2000"):
        R.generate_marble((16, 16, 16))          # generation costs 80 bytes a voxel
    monkeypatch.setattr(limits, "available_memory", lambda: 1 << 50)
    assert limits.max_voxels() == limits.VOXEL_CAP


def test_volume_read_in_chunks_equals_the_file(tmp_path, monkeypatch):
    from wgpu_tex.io import volumes
    monkeypatch.setattr(volumes, "CHUNK_BYTES", 1000)
    vol = _image(5, (6, 7, 9, 3))
    save_volume(tmp_path / "v.rgb", vol)
    assert (tmp_path / "v.rgb").read_bytes() == vol.tobytes()
    np.testing.assert_array_equal(load_volume(tmp_path / "v.rgb", (9, 7, 6)), vol)


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_non_regular_inputs_refused_without_blocking(tmp_path, capsys, kind):
    if kind == "fifo":
        path = tmp_path / "pipe.png"
        os.mkfifo(path)
    else:
        path = Path("/dev/zero")
    for argv in (["render", "torus", "--texture", str(path)],
                 ["render", "mirror", "--envmap", str(path)],
                 ["render", "carve", "--volume", str(path)]):
        line = _one_line(capsys, argv + ["-o", str(tmp_path / "o.png")], path, 66)
        assert "not a regular file" in line      # EX_NOINPUT: an input that cannot be read
    for loader in (load_image, read_ppm, load_volume):
        with pytest.raises(BadInputError, match="not a regular file"):
            loader(path)


def test_a_file_swapped_for_a_fifo_after_the_check_is_caught(tmp_path, monkeypatch):
    from wgpu_tex.io import _checks
    path = tmp_path / "x.png"
    os.mkfifo(path)
    monkeypatch.setattr(_checks, "require_file", lambda p: None)   # as if it had passed
    with pytest.raises(BadInputError, match="not a regular file"):
        _checks.open_regular(path)


@pytest.mark.parametrize("shape,bound", [((128, 128, 128, 4), 1.5), ((2048, 1024, 4), 2.5)])
def test_mip_chain_has_no_float_copy_of_level_0(monkeypatch, shape, bound):
    from wgpu_tex.scene import textures
    monkeypatch.setattr(textures, "SLAB_BYTES", 1 << 20)   # slabs much smaller than level 0
    rgba = _image(7, shape)
    tracemalloc.start()
    try:
        levels = mip_chain(rgba)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < bound * rgba.nbytes, peak / rgba.nbytes   # a float copy alone is 4x
    # level 1 against the formula: the mean of each 2x2(x2) block, rounded
    nd = rgba.ndim - 1
    blocks = rgba.astype(np.float64)
    for ax in range(nd):
        blocks = blocks.reshape(blocks.shape[:ax] + (blocks.shape[ax] // 2, 2)
                                + blocks.shape[ax + 1:]).mean(axis=ax + 1)
    assert np.abs(levels[1].astype(np.float64) - blocks).max() <= 0.5 + 1e-4
    assert levels[-1].shape[:nd] == (1,) * nd


@pytest.mark.parametrize("shape", [(5, 3, 4), (9, 5, 7, 4), (1, 33, 4), (31, 1, 1, 4)])
def test_mip_chain_by_slabs_equals_whole_array(monkeypatch, shape):
    from wgpu_tex.scene import textures
    rgba = _image(8, shape)
    whole = mip_chain(rgba)
    monkeypatch.setattr(textures, "SLAB_BYTES", 1)      # one output row per slab
    for a, b in zip(whole, mip_chain(rgba), strict=True):
        np.testing.assert_array_equal(a, b)


# ----------------------------------------------------------------------------- caches

@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    R._marble_cached.cache_clear()
    R._cache_notes.clear()
    yield tmp_path / "xdg" / "wgpu_tex"
    R._marble_cached.cache_clear()
    R._cache_notes.clear()


def test_corrupt_cache_of_the_right_length_regenerated(cache):
    truth = R.generate_marble((12, 12, 12), 2)
    path = R.marble_cache_path(12, 2)
    R.marble_volume(12, 2)
    data = bytearray(path.read_bytes())
    data[-5] ^= 0xFF                                   # same length, one byte wrong
    path.write_bytes(bytes(data))
    R._marble_cached.cache_clear()
    np.testing.assert_array_equal(R.marble_volume(12, 2), truth)
    assert path.read_bytes().endswith(truth.tobytes())  # rewritten whole


@pytest.mark.parametrize("lie", ["none", "seed", "size", "format"])
def test_cache_header_for_other_parameters_regenerated(cache, lie):
    path = R.marble_cache_path(8, 1)
    params = R.marble_cache_params((8, 8, 8), 1)
    fake = bytes(3 * 8 ** 3)
    header = R._cache_header(params, fake)
    meta = json.loads(header.split(b"\n")[1])
    meta.update({"none": {}, "seed": {"seed": 9}, "size": {"size": [8, 8, 9]},
                 "format": {"format": R.MARBLE_VERSION + 1}}[lie])
    path.parent.mkdir(parents=True)
    path.write_bytes(R.CACHE_MAGIC + json.dumps(meta).encode() + b"\n" + fake)
    want = np.zeros((8, 8, 8, 3), np.uint8) if lie == "none" else R.generate_marble((8,) * 3, 1)
    np.testing.assert_array_equal(R.marble_volume(8, 1), want)   # "none": the file is trusted


def test_fifo_in_the_cache_folder_does_not_hang(cache):
    path = R.marble_cache_path(6, 0)
    path.parent.mkdir(parents=True)
    os.mkfifo(path)
    np.testing.assert_array_equal(R.marble_volume(6, 0), R.generate_marble((6, 6, 6), 0))
    assert path.is_file()                              # replaced by a real cache file


@pytest.mark.parametrize("home", [None, "", "relative/dir"])
def test_no_home_works_without_a_cache_and_says_so_once(cache, monkeypatch, capsys, home):
    monkeypatch.delenv("XDG_CACHE_HOME")
    if home is None:
        monkeypatch.delenv("HOME", raising=False)
        monkeypatch.setattr(Path, "home", classmethod(lambda cls: (_ for _ in ()).throw(
            RuntimeError("no home"))))
    else:
        monkeypatch.setenv("HOME", home)
    assert R.cache_dir() is None
    for seed in (0, 1):
        assert R.marble_volume(4, seed).shape == (4, 4, 4, 3)
    err = capsys.readouterr().err
    assert err.count("working without the cache") == 1, err


def test_read_only_cache_folder_noted_once(tmp_path, monkeypatch, capsys, read_only_dir):
    monkeypatch.setenv("XDG_CACHE_HOME", str(read_only_dir))
    R._marble_cached.cache_clear()
    R._cache_notes.clear()
    for seed in (0, 1):
        np.testing.assert_array_equal(R.marble_volume(4, seed), R.generate_marble((4,) * 3, seed))
    err = capsys.readouterr().err
    assert err.count("working without the cache") == 1 and str(read_only_dir) in err, err
    R._marble_cached.cache_clear()


# ----------------------------------------------------------------------------- input modes

def test_cmyk_and_other_modes_read_as_rgb(tmp_path):
    from PIL import Image
    rgb = np.array([[[255, 0, 0], [0, 255, 0], [0, 0, 255]],
                    [[255, 255, 255], [0, 0, 0], [200, 100, 50]]], np.uint8)
    base = Image.fromarray(rgb)
    for mode, fmt in (("CMYK", "TIFF"), ("CMYK", "JPEG"), ("YCbCr", "TIFF"), ("LAB", "TIFF")):
        path = tmp_path / f"{mode}.{fmt.lower()}"
        base.convert(mode).save(path, format=fmt, **({"quality": 100} if fmt == "JPEG" else {}))
        got = load_image(path)
        assert got.shape == (2, 3, 3), (mode, got.shape)
        # JPEG: lossy; 8-bit LAB: its a*/b* steps round saturated colours by up to ~22
        tol = {"JPEG": 40, "LAB": 24}.get(fmt if fmt == "JPEG" else mode, 3)
        assert np.abs(got.astype(int) - rgb).max() <= tol, (mode, fmt, got.tolist())
    # palette with transparency -> RGBA; 1-bit -> grey RGB; 16-bit and float grey scaled
    pal = Image.new("P", (2, 1))
    pal.putpalette([10, 20, 30, 40, 50, 60] + [0] * 762)
    pal.putpixel((1, 0), 1)
    pal.info["transparency"] = 0
    pal.save(tmp_path / "pt.png", transparency=0)
    assert load_image(tmp_path / "pt.png")[0].tolist() == [[10, 20, 30, 0], [40, 50, 60, 255]]
    Image.fromarray(np.array([[True, False]])).save(tmp_path / "b.png")
    assert load_image(tmp_path / "b.png")[0].tolist() == [[255] * 3, [0] * 3]
    Image.fromarray(np.array([[0.0, 0.5, 1.0]], np.float32), mode="F").save(tmp_path / "f.tif")
    assert load_image(tmp_path / "f.tif")[0, :, 0].tolist() == [0, 128, 255]


# where the stored pixel (r, c) of an h x w image goes when shown (EXIF orientation 1..8)
def _shown(a: np.ndarray, orientation: int) -> np.ndarray:
    return {1: lambda: a, 2: lambda: a[:, ::-1], 3: lambda: a[::-1, ::-1],
            4: lambda: a[::-1], 5: lambda: a.transpose(1, 0, 2),
            6: lambda: a.transpose(1, 0, 2)[:, ::-1], 7: lambda: a.transpose(1, 0, 2)[::-1, ::-1],
            8: lambda: a.transpose(1, 0, 2)[::-1]}[orientation]()


@pytest.mark.parametrize("orientation", range(1, 9))
def test_exif_orientation_applied(tmp_path, orientation):
    from PIL import Image
    stored = _image(9, (3, 5, 3))
    im = Image.fromarray(stored)
    exif = im.getexif()
    exif[0x0112] = orientation
    im.save(tmp_path / "o.png", exif=exif)
    np.testing.assert_array_equal(load_image(tmp_path / "o.png"), _shown(stored, orientation))


# ----------------------------------------------------------------------------- options

BAD_OPTIONS = [
    (["render", "carve", "--rotate", "nan,0,0"], "--rotate"),
    (["render", "carve", "--rotate", "0,inf,0"], "--rotate"),
    (["render", "carve", "--rotate", "1e300,0,0"], "--rotate"),
    (["render", "carve", "--zoom", "1e-30"], "--zoom"),
    (["render", "carve", "--zoom", "0"], "--zoom"),
    (["render", "carve", "--zoom", "-2"], "--zoom"),
    (["render", "carve", "--zoom", "nan"], "--zoom"),
    (["render", "carve", "--fov", "0"], "--fov"),
    (["render", "carve", "--fov", "180"], "--fov"),
    (["render", "carve", "--fov", "-10"], "--fov"),
    (["render", "carve", "--fov", "inf"], "--fov"),
    (["render", "carve", "--background", "1.5,0,0"], "--background"),
    (["render", "carve", "--background", "0,-0.1,0"], "--background"),
    (["render", "carve", "--background", "nan,0,0"], "--background"),
    (["render", "carve", "--wrap", "border", "--border-color", "0,0,2"], "--border-color"),
    (["render", "carve", "--volume-size", "0", "4", "4"], "--volume-size"),
    (["render", "carve", "--size", "0"], "--size"),
    (["render", "carve", "--size", "-5x4"], "--size"),
    (["scene", "carve", "--zoom", "inf"], "--zoom"),
    (["turntable", "torus", "--frames", "0"], "--frames"),
    (["turntable", "torus", "--seconds", "inf"], "--seconds"),
    (["make-volume", "--seed", "-1"], "--seed"),
    (["make-volume", "--size", "4", "0", "4"], "--size"),
    (["make-probe", "--size", "0"], "--size"),
    (["--max-pixels", "0", "info"], "--max-pixels"),
]


@pytest.mark.parametrize("argv,flag", BAD_OPTIONS, ids=[" ".join(a) for a, _ in BAD_OPTIONS])
def test_bad_numeric_options_one_line_naming_the_flag(tmp_path, capsys, no_render, argv, flag):
    out = tmp_path / ("o.gif" if argv[0] == "turntable" else "o.png")
    if "--max-pixels" not in argv:
        argv = argv + ["-o", str(out)]
    _one_line(capsys, argv, flag)
    assert not out.exists()


UNUSED = [
    (["render", "carve", "--volume-size", "4", "4", "4"], []),   # the GPU marble at 4^3
    (["render", "carve", "--seed", "3"], ["--seed has no effect without a procedural volume"]),
    (["render", "carve", "--volume", "wood", "--seed", "3"], []),
    (["render", "torus", "--seed", "3"], ["--seed has no effect with torus"]),
    (["render", "mirror", "--volume-size", "4", "4", "4"], ["--volume-size has no effect with mirror"]),
    (["render", "carve", "--radii", "1,0.3"], ["--radii has no effect with carve"]),
    (["render", "mirror", "--segments", "8,8", "--tiles", "1,1"],
     ["--segments has no effect with mirror", "--tiles has no effect with mirror"]),
    (["render", "torus", "--border-color", "1,0,0"], ["--border-color has no effect without --wrap border"]),
    (["render", "carve", "--lookup", "normal"], ["--lookup has no effect with carve"]),
    (["render", "torus", "--lookup", "reflect"], ["--lookup has no effect with torus"]),
    (["render", "mirror", "--lookup", "normal", "--wrap", "border", "--border-color", "1,0,0"], []),
    (["render", "torus", "--radii", "1,0.3", "--segments", "8,8", "--tiles", "1,1"], []),
]


@pytest.mark.parametrize("argv,notes", UNUSED, ids=[" ".join(a) for a, _ in UNUSED])
def test_options_without_effect_warned(capsys, argv, notes):
    args = cli.build_parser().parse_args(argv + ["-o", "x.png"])
    got = options.warn_unused(args, args.technique)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(got) == len(notes) and all(g.startswith(n) for g, n in zip(got, notes)), got
    assert err == [f"wgpu-tex: warning: {g}" for g in got]


@pytest.mark.gpu
def test_warning_then_render_to_jpeg_over_an_old_one(tmp_path, capsys, renderer):
    out = tmp_path / "c.jpg"
    out.write_bytes(OLD)
    assert cli.main(["render", "carve", "--size", "16", "--msaa", "1", "--radii", "1,0.3",
                     "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "wgpu-tex: warning: --radii has no effect with carve" in err
    from wgpu_tex import render
    ref = render("carve", size=16, msaa=1)[..., :3]
    got = load_image(out)
    assert got.shape == (16, 16, 3) and np.abs(got.astype(int) - ref).mean() < 6
    assert _listing(tmp_path).keys() == {"c.jpg"}
