"""Bad input through the command line: every malformed file of every format (.t, PPM
P3/P6, PNG, raw volumes, OBJ/PLY/STL/OFF/GLB) ends `wgpu-tex render` with status 65 (66
for a missing or unreadable file, 2 where a limit refuses a valid header) and one line on
stderr that names the file, never a traceback; no adapter ends with status 3 and the
install hint. Plus bounded fuzzing of load_volume and of the trimesh formats.

The in-process runs (``cli.main``) fail before any GPU work, so they are fast; two runs
go through a real ``python -m wgpu_tex`` process.
"""
from __future__ import annotations

import struct
import subprocess
import sys
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wgpu_tex.apps import cli
from wgpu_tex.errors import BadInputError
from wgpu_tex.io import load_mesh, load_volume

from test_io import MESH_CORPUS, PPM_CORPUS, T_CORPUS


def _png(width: int, height: int, rows: bytes) -> bytes:
    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(
            ">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(rows))
            + chunk(b"IEND", b""))


GOOD_PNG = _png(2, 1, b"\x00" + bytes(6))
IMAGE_CORPUS = [(f"{name}.ppm", data) for name, data, _ in PPM_CORPUS] + [
    ("truncated.png", GOOD_PNG[:30]),
    ("bad_signature.png", b"\x89PNX" + GOOD_PNG[4:]),
    ("bad_crc.png", GOOD_PNG[:29] + b"\x00\x00\x00\x00" + GOOD_PNG[33:]),
    ("bomb.png", _png(40000, 40000, b"\x00" + bytes(6))),   # 1.6e9 px declared, 60 bytes
    ("text.png", b"this is not an image\n"),
    ("empty.jpg", b""),
]
MESH_FILES = [(f"{name}.t", data) for name, data, _ in T_CORPUS] + [
    (name, data) for name, data, _ in MESH_CORPUS] + [
    ("unknown.xyz", b"1 2 3\n"),
    ("only_normals.obj", b"vn 0 0 1\nvn 0 1 0\n"),
    ("index_zero.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),
    ("binary_ply_short.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
                             b"property float x\nproperty float y\nproperty float z\n"
                             b"element face 1\nproperty list uchar int vertex_indices\n"
                             b"end_header\n" + bytes(10)),
    ("huge_count.ply", b"ply\nformat ascii 1.0\nelement vertex 999999999999\n"
                       b"property float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n"),
]
VOLUME_FILES = [  # (name, bytes, --volume-size or None)
    ("empty.rgb", b"", None),
    ("not_cube.rgb", bytes(100), None),
    ("short.rgb", bytes(3 * 4 * 4 * 4 - 1), (4, 4, 4)),
    ("long.rgb", bytes(3 * 4 * 4 * 4 + 1), (4, 4, 4)),
    ("zero_size.rgb", bytes(192), (4, 4, 0)),
    ("negative_size.rgb", bytes(192), (4, -4, 4)),
    ("huge_size.rgb", bytes(192), (1 << 20, 1 << 20, 1 << 20)),
    pytest.param("over_device_limit.rgb", bytes(3 * 5000), (5000, 1, 1), marks=pytest.mark.gpu,
                 id="over_device_limit.rgb"),
]


INVALID, MISSING, USAGE = 65, 66, 2     # cli's exit statuses: EX_DATAERR, EX_NOINPUT
LIMITS = ("huge.ppm", "huge_p3.ppm", "bomb.png")   # valid headers refused by a limit: usage


def _expect_one_line(capsys, argv, path, status=INVALID):
    code = cli.main(argv)
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == status, (code, err)
    assert len(lines) == 1, err
    assert lines[0].startswith("wgpu-tex: "), err
    assert str(path) in lines[0], err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("name,data", MESH_FILES, ids=[n for n, _ in MESH_FILES])
def test_malformed_mesh(tmp_path, capsys, name, data):
    path = tmp_path / name
    path.write_bytes(data)
    for tech in ("carve", "mirror"):
        _expect_one_line(capsys, ["render", tech, "--model", str(path), "--size", "8",
                                  "-o", str(tmp_path / "x.png")], path)
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("name,data", IMAGE_CORPUS, ids=[n for n, _ in IMAGE_CORPUS])
def test_malformed_image(tmp_path, capsys, name, data):
    path = tmp_path / name
    path.write_bytes(data)
    status = USAGE if name in LIMITS else INVALID
    _expect_one_line(capsys, ["render", "mirror", "--envmap", str(path), "--size", "8",
                              "-o", str(tmp_path / "x.png")], path, status)
    _expect_one_line(capsys, ["render", "torus", "--texture", str(path), "--size", "8",
                              "-o", str(tmp_path / "x.png")], path, status)


@pytest.mark.parametrize("name,data,size", VOLUME_FILES)
def test_malformed_volume(tmp_path, capsys, name, data, size):
    path = tmp_path / name
    path.write_bytes(data)
    argv = ["render", "carve", "--volume", str(path), "--size", "8", "--msaa", "1",
            "-o", str(tmp_path / "x.png")]
    if size:
        argv += ["--volume-size", *map(str, size)]
    if name in ("zero_size.rgb", "negative_size.rgb"):   # refused by the option's parser
        line = _expect_one_line(capsys, argv, "--volume-size", USAGE)
        assert "must be at least 1" in line
        return
    if name == "over_device_limit.rgb":   # loads fine; the upload names the device limit
        line = _expect_one_line(capsys, argv, path, USAGE)
        assert "limit" in line
        return
    _expect_one_line(capsys, argv, path)


def test_missing_and_directory_inputs(tmp_path, capsys):
    for flag, tech in (("--model", "carve"), ("--envmap", "mirror"), ("--texture", "torus"),
                       ("--volume", "carve")):
        missing = tmp_path / f"missing{flag[2:]}.t"
        out = str(tmp_path / "x.png")
        _expect_one_line(capsys, ["render", tech, flag, str(missing), "-o", out], missing,
                         MISSING)
        folder = tmp_path / f"dir{flag[2:]}.ppm"
        folder.mkdir()
        _expect_one_line(capsys, ["render", tech, flag, str(folder), "-o", out], folder,
                         MISSING)


@pytest.mark.parametrize("name,data", [("bad.t", b"2 3\n0 1 2\n0 1 7\n0 0 0 1 0 0 0 1 0\n"),
                                       ("bad.ppm", b"P6\n2 2\n255\n" + bytes(5))])
def test_malformed_file_from_a_real_process(tmp_path, name, data):
    path = tmp_path / name
    path.write_bytes(data)
    flag, tech = ("--model", "carve") if name.endswith(".t") else ("--envmap", "mirror")
    p = subprocess.run([sys.executable, "-m", "wgpu_tex", "render", tech, flag, str(path),
                        "-o", str(tmp_path / "x.png")], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == INVALID, p.stderr
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0], p.stderr


# ----------------------------------------------------------------------------- no adapter

@pytest.fixture
def no_adapter(monkeypatch):
    import wgpu_tex.gpu.device
    import wgpu_tex.gpu.renderer
    monkeypatch.setattr(wgpu_tex.gpu.device, "list_adapters", lambda: [])
    monkeypatch.setattr(wgpu_tex.gpu.device, "_gpu", None)
    monkeypatch.setattr(wgpu_tex.gpu.renderer, "_default_renderer", None)


@pytest.mark.parametrize("argv", [["render", "carve", "--size", "8", "-o", "x.png"],
                                  ["render", "torus", "--size", "8", "-o", "x.png"],
                                  ["info"]])
def test_no_adapter_exits_3_with_the_install_hint(no_adapter, tmp_path, capsys, argv):
    argv = [a if a != "x.png" else str(tmp_path / "x.png") for a in argv]
    assert cli.main(argv) == 3
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("wgpu-tex: GPU error: no GPU adapter"), err
    assert "apt-get install mesa-vulkan-drivers" in lines[0]
    assert not (tmp_path / "x.png").exists()


def test_no_adapter_from_the_api(no_adapter):
    from wgpu_tex import render
    from wgpu_tex.errors import GPUError
    with pytest.raises(GPUError, match="mesa-vulkan-drivers"):
        render("carve", size=8)


# ----------------------------------------------------------------------------- fuzzing

FUZZ = settings(max_examples=60, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture])
SIZES = st.none() | st.tuples(*[st.integers(-2, 6)] * 3) | st.sampled_from(
    [(4, 4), "444", (1.5, 2, 2), (True, 1, 1), (2 ** 40, 2 ** 40, 2 ** 40)])


@FUZZ
@given(st.binary(max_size=400), SIZES)
def test_fuzz_load_volume(tmp_path_factory, data, size):
    path = tmp_path_factory.getbasetemp() / "fuzz.rgb"
    path.write_bytes(data)
    try:
        vol = load_volume(path, size)
    except BadInputError as exc:
        assert str(path) in str(exc)
        return
    z, y, x, c = vol.shape
    assert vol.dtype == np.uint8 and c == 3 and 3 * x * y * z == len(data)
    assert np.array_equal(vol.reshape(-1), np.frombuffer(data, np.uint8))


OBJ_LINES = st.sampled_from([b"v 0 0 0", b"v 1 0 0", b"v 0 1 0", b"v 1e40 0 0", b"v nan 0 0",
                             b"vn 0 0 1", b"vt 0.5 0.5", b"f 1 2 3", b"f 1/1/1 2/1/1 3/1/1",
                             b"f 1 2 9", b"f -1 -2 -3", b"f 0 0 0", b"f 1 2", b"o x", b"#",
                             b"\xff\xfe", b"usemtl m", b"mtllib none.mtl", b""])
PLY_HEAD = (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
            b"property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
            b"end_header\n")


@FUZZ
@given(st.lists(OBJ_LINES, max_size=12), st.binary(max_size=60))
def test_fuzz_obj_and_ply(tmp_path_factory, lines, tail):
    d = tmp_path_factory.getbasetemp()
    for name, data in (("fuzz.obj", b"\n".join(lines) + b"\n"), ("fuzz.ply", PLY_HEAD + tail)):
        path = d / name
        path.write_bytes(data)
        try:
            mesh = load_mesh(path)
        except BadInputError as exc:
            assert str(path) in str(exc)
            continue
        assert mesh.n_triangles > 0 and np.isfinite(mesh.positions).all()
        assert mesh.triangles.min() >= 0 and mesh.triangles.max() < mesh.n_vertices
