"""Tests for wgpu_tex.io: round trips, the real course files, a malformed corpus, fuzzing."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wgpu_tex.errors import BadInputError
from wgpu_tex.io import (load_image, load_mesh, load_volume, read_ppm, read_t, save_image,
                         save_mesh, save_volume, write_ppm, write_t)
from wgpu_tex.scene.mesh import Mesh

TETRA_POS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
TETRA_TRI = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int64)


def tetra(normals=False, uvs=False) -> Mesh:
    n = TETRA_POS - 0.25
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    uv = np.array([[0, 0], [1, 0], [0, 1], [0.5, 0.25]], dtype=np.float32)
    return Mesh(TETRA_POS.copy(), TETRA_TRI.copy(), n if normals else None,
                uv if uvs else None)


def expect_bad(fn, path, *fragments):
    """fn(path) raises BadInputError (a ValueError) naming the file and each fragment."""
    with pytest.raises(BadInputError) as info:
        fn(path)
    msg = str(info.value)
    assert isinstance(info.value, ValueError)
    assert str(path) in msg, msg
    for frag in fragments:
        assert frag in msg, msg
    return msg


# ---------------------------------------------------------------- .t meshes

def test_t_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    pos = rng.normal(size=(50, 3)) * 1e3
    tris = rng.integers(0, 50, size=(80, 3))
    write_t(tmp_path / "m.t", Mesh(pos, tris))
    m = read_t(tmp_path / "m.t")
    assert np.array_equal(m.positions, pos) and np.array_equal(m.triangles, tris)
    assert m.positions.dtype == np.float64 and m.triangles.dtype == np.int64
    assert m.name == "m" and m.normals is None and m.uvs is None


def test_t_layout_free_tokens(tmp_path):
    p = tmp_path / "odd.t"
    p.write_text("\n\n 1\t3 \n\n0 1\n2   0.5 0 0\n\n0 1.5e0 0 0 0 -2\n\n")
    m = read_t(p)
    assert m.triangles.tolist() == [[0, 1, 2]]
    assert m.positions.tolist() == [[0.5, 0, 0], [0, 1.5, 0], [0, 0, -2]]


def test_t_crlf(tmp_path):
    p = tmp_path / "crlf.t"
    p.write_bytes(b"1 3\r\n0 1 2\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n")
    assert read_t(p).n_triangles == 1


@pytest.mark.parametrize("name,t,v", [("short.t", 4, 4), ("sphere.t", 8192, 4098),
                                      ("bunny.t", 69451, 35947), ("eight.t", 1536, 766),
                                      ("orange.t", 528, 266), ("galleon.t", 4698, 2372),
                                      ("shark.t", 5116, 2560)])
def test_course_t_files(shared_data, name, t, v):
    m = load_mesh(shared_data / "models" / name)
    assert (m.n_triangles, m.n_vertices) == (t, v)
    assert m.name == name[:-2]
    assert np.isfinite(m.positions).all()


def test_short_t_content(shared_data):
    m = read_t(shared_data / "models" / "short.t")
    assert m.triangles.tolist() == [[0, 1, 2], [2, 1, 3], [2, 3, 0], [0, 3, 1]]
    assert m.positions.tolist() == [[0, 0, 1], [1, 0, 0], [0, 1, 0], [0, 0, 0]]


def test_bunny_bbox(shared_data):
    m = read_t(shared_data / "models" / "bunny.t")
    lo, hi = m.positions.min(axis=0), m.positions.max(axis=0)
    assert np.allclose(lo, [-0.095, 0.033, -0.062], atol=2e-3)
    assert np.allclose(hi, [0.061, 0.187, 0.059], atol=2e-3)


T_CORPUS = [
    ("empty", b"", "empty file"),
    ("blank", b"  \n\n\t ", "empty file"),
    ("one_count", b"3", "missing vertex count"),
    ("float_count", b"1.5 3\n0 1 2\n0 0 0 1 0 0 0 1 0", "not an integer"),
    ("word_count", b"tri 3", "not an integer"),
    ("neg_count", b"-1 3\n", "negative"),
    ("neg_vcount", b"1 -3\n0 1 2", "negative"),
    ("huge_counts", b"999999999 999999999\n0 1 2\n", "holds only"),
    ("absurd_count", b"9" * 5000 + b" 3\n", "absurdly large"),
    ("short_tris", b"2 3\n0 1 2\n0 0 0\n1 0 0\n0 1 0\n", "holds only"),
    ("truncated", b"1 3\n0 1 2\n0 0 0\n1 0", "holds only"),
    ("trailing", b"1 3\n0 1 2\n0 0 0 1 0 0 0 1 0\n7 8\n", "2 extra"),
    ("float_index", b"1 3\n0 1.0 2\n0 0 0 1 0 0 0 1 0", "triangle 0"),
    ("word_index", b"2 3\n0 1 2\n0 x 2\n0 0 0 1 0 0 0 1 0", "triangle 1"),
    ("index_high", b"2 3\n0 1 2\n0 3 2\n0 0 0 1 0 0 0 1 0", "triangle 1"),
    ("index_neg", b"1 3\n0 -1 2\n0 0 0 1 0 0 0 1 0", "out of range"),
    ("index_huge", b"1 3\n0 99999999999999999999999 2\n0 0 0 1 0 0 0 1 0", "out of range"),
    ("nan_coord", b"1 3\n0 1 2\n0 0 0\n1 nan 0\n0 1 0", "vertex 1"),
    ("inf_coord", b"1 3\n0 1 2\n0 0 0\n1 0 0\n0 1 -inf", "vertex 2"),
    ("overflow_coord", b"1 3\n0 1 2\n0 0 1e999\n1 0 0\n0 1 0", "not finite"),
    ("word_coord", b"1 3\n0 1 2\n0 0 0\n1 zero 0\n0 1 0", "vertex 1"),
    ("underscore", b"1 3\n0 1 2\n0 0 0\n1_0 0 0\n0 1 0", "unexpected byte"),
    ("nul_byte", b"1 3\n0 1 2\n0 0 0\x00\n1 0 0\n0 1 0", "unexpected byte"),
    ("binary", bytes(range(256)), "unexpected byte"),
]


@pytest.mark.parametrize("name,content,fragment", T_CORPUS, ids=[c[0] for c in T_CORPUS])
def test_t_malformed(tmp_path, name, content, fragment):
    p = tmp_path / f"{name}.t"
    p.write_bytes(content)
    expect_bad(read_t, p, fragment)
    expect_bad(load_mesh, p, fragment)


def test_t_error_positions(tmp_path):
    p = tmp_path / "pos.t"
    p.write_bytes(b"2 3\n0 1 2\n\n0 5 2\n0 0 0 1 0 0 0 1 0")
    msg = expect_bad(read_t, p, "triangle 1", "index 5", "[0, 3)")
    assert "token 7, line 4" in msg
    p.write_bytes(b"1 3\n0 1 2\n0 0 0\n1 0 0\n0 nan 0\n")
    assert "token 13, line 5" in expect_bad(read_t, p, "vertex 2")


def test_t_overlong_token(tmp_path):
    p = tmp_path / "long.t"
    p.write_bytes(b"1 3\n0 1 2\n0 0 0\n1 0 0\n0 1 " + b"0" * 100_000 + b"\n")
    expect_bad(read_t, p, "too long", "token 14")


def test_t_zero_triangles(tmp_path):
    p = tmp_path / "none.t"
    p.write_bytes(b"0 0\n")
    assert read_t(p).n_triangles == 0  # valid format ...
    expect_bad(load_mesh, p, "no triangles")  # ... but not a usable mesh


def test_t_missing_file(tmp_path):
    expect_bad(read_t, tmp_path / "nope.t", "no such file")
    expect_bad(load_mesh, tmp_path / "nope.t", "no such file")
    expect_bad(load_mesh, tmp_path / "nope.obj", "no such file")


# ---------------------------------------------------------------- other mesh formats

def test_unknown_suffix(tmp_path):
    p = tmp_path / "m.abc"
    p.write_text("1 2 3")
    msg = expect_bad(load_mesh, p, "supported")
    for suffix in (".t", ".obj", ".ply", ".stl", ".off", ".glb", ".gltf"):
        assert suffix in msg
    with pytest.raises(BadInputError):
        save_mesh(tmp_path / "m.xyz", tetra())


def test_course_trimesh_files(shared_data):
    tea = load_mesh(shared_data / "models" / "teapot.obj")
    assert (tea.n_vertices, tea.n_triangles) == (3644, 6320) and tea.name == "teapot"
    bun = load_mesh(shared_data / "models" / "bun_zipper_res3.ply")
    assert (bun.n_vertices, bun.n_triangles) == (1889, 3851)
    assert np.isclose(bun.positions[0], [-0.0369122, 0.127512, 0.00276757]).all()


@pytest.mark.parametrize("suffix", [".ply", ".obj", ".off", ".t"])
@pytest.mark.parametrize("normals,uvs", [(False, False), (True, False), (False, True),
                                         (True, True)])
def test_mesh_round_trip(tmp_path, suffix, normals, uvs):
    src = tetra(normals, uvs)
    save_mesh(tmp_path / "sub" / f"m{suffix}", src)
    m = load_mesh(tmp_path / "sub" / f"m{suffix}")
    assert np.allclose(m.positions, src.positions) and np.array_equal(m.triangles, src.triangles)
    if suffix in (".ply", ".obj"):
        assert (m.normals is None) == (not normals) and (m.uvs is None) == (not uvs)
        if normals:
            assert np.allclose(m.normals, src.normals, atol=1e-6)
        if uvs:
            assert np.allclose(m.uvs, src.uvs, atol=1e-6)


def test_ply_keeps_unreferenced_vertices(tmp_path):
    src = Mesh(np.vstack([TETRA_POS, [[9, 9, 9]]]), TETRA_TRI,
               uvs=np.arange(10, dtype=np.float32).reshape(5, 2) / 10)
    save_mesh(tmp_path / "u.ply", src)
    m = load_mesh(tmp_path / "u.ply")
    # trimesh's public PLY reader assigns uvs through the faces: an unreferenced vertex
    # keeps its position, its uv (never drawn) is not kept
    assert np.allclose(m.positions, src.positions) and np.allclose(m.uvs[:4], src.uvs[:4])


def test_stl_round_trip_geometry(tmp_path):
    save_mesh(tmp_path / "m.stl", tetra())
    m = load_mesh(tmp_path / "m.stl")  # STL has no shared vertices: compare corners
    assert np.allclose(m.positions[m.triangles], TETRA_POS[TETRA_TRI], atol=1e-6)


def test_glb_scene_concatenated(tmp_path):
    import trimesh

    scene = trimesh.Scene()
    scene.add_geometry(trimesh.Trimesh(TETRA_POS, TETRA_TRI, process=False), node_name="a")
    shift = np.eye(4)
    shift[:3, 3] = [10, 0, 0]
    scene.add_geometry(trimesh.Trimesh(TETRA_POS, TETRA_TRI, process=False), node_name="b",
                       transform=shift)
    scene.export(tmp_path / "s.glb")
    m = load_mesh(tmp_path / "s.glb")
    assert (m.n_vertices, m.n_triangles, m.name) == (8, 8, "s")
    assert np.allclose(m.positions.max(axis=0), [11, 1, 1])
    assert m.triangles.max() == 7

MESH_CORPUS = [
    ("garbage.ply", b"\x00\xffnot a ply at all" * 10, "cannot read as PLY"),
    ("bad_header.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2", ""),
    ("points.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                   b"property float y\nproperty float z\nend_header\n1 2 3\n", "no triangles"),
    ("empty.obj", b"", "no triangles"),
    ("novfaces.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no triangles"),
    ("nan.obj", b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite"),
    ("range.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", ""),
    ("garbage.stl", b"solid x\nfacet nonsense\n", ""),
    ("garbage.off", b"OFF\n3 1 0\n0 0 0\n", ""),
    ("garbage.glb", b"glTF\x02\x00\x00\x00garbage", ""),
]


@pytest.mark.parametrize("name,content,fragment", MESH_CORPUS, ids=[c[0] for c in MESH_CORPUS])
def test_trimesh_malformed(tmp_path, name, content, fragment):
    p = tmp_path / name
    p.write_bytes(content)
    expect_bad(load_mesh, p, fragment)


# ---------------------------------------------------------------- PPM / PGM images

def random_rgb(h=5, w=7, seed=0):
    return np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)


@pytest.mark.parametrize("binary", [True, False])
def test_ppm_round_trip(tmp_path, binary):
    img = random_rgb()
    write_ppm(tmp_path / "a.ppm", img, binary=binary)
    assert (tmp_path / "a.ppm").read_bytes()[:2] == (b"P6" if binary else b"P3")
    out = read_ppm(tmp_path / "a.ppm")
    assert out.dtype == np.uint8 and out.shape == (5, 7, 3) and np.array_equal(out, img)


def test_ppm_drops_alpha(tmp_path):
    rgba = np.dstack([random_rgb(), np.full((5, 7), 9, np.uint8)])
    save_image(tmp_path / "a.ppm", rgba)
    assert np.array_equal(load_image(tmp_path / "a.ppm"), rgba[:, :, :3])


def test_ppm_orientation(tmp_path):
    """Row 0 of the array is the first row in the file: the top of the image."""
    rows = [b"\xff\x00\x00" * 2, b"\x00\xff\x00" * 2, b"\x00\x00\xff" * 2]
    (tmp_path / "o.ppm").write_bytes(b"P6\n2 3\n255\n" + b"".join(rows))
    arr = read_ppm(tmp_path / "o.ppm")
    assert arr[0].tolist() == [[255, 0, 0]] * 2 and arr[-1].tolist() == [[0, 0, 255]] * 2


def test_ppm_comments_everywhere(tmp_path):
    p = tmp_path / "c.ppm"
    p.write_bytes(b"P6# right after magic\n#full line\n 2 # w\n#h next\n1\n#max\n255\n"
                  b"\x01\x02\x03\x04\x05\x06")
    assert read_ppm(p).tolist() == [[[1, 2, 3], [4, 5, 6]]]
    p.write_bytes(b"P3\n# c\n2 1 # c\n255\n1 2 3\n4 5 6\n")
    assert read_ppm(p).tolist() == [[[1, 2, 3], [4, 5, 6]]]


def test_plain_raster_comments_are_read(tmp_path):
    # Pillow decodes the raster: a comment between plain samples is skipped, as netpbm does
    p = tmp_path / "c.ppm"
    p.write_bytes(b"P3\n2 1\n255\n1 2 3 # first pixel\n4 5 6\n")
    assert read_ppm(p).tolist() == [[[1, 2, 3], [4, 5, 6]]]


def test_pnm_raster_decoded_by_pillow(tmp_path, monkeypatch):
    from PIL import Image
    seen = []
    real_open = Image.open
    monkeypatch.setattr(Image, "open", lambda f, *a, **k: seen.append(f.read(2)) or
                        f.seek(0) or real_open(f, *a, **k))
    p = tmp_path / "g.pgm"
    p.write_bytes(b"P5 # c\n2 1\n255\n\x07\x08")
    assert read_ppm(p)[0, :, 0].tolist() == [7, 8]
    assert seen == [b"P5"]


def test_ppm_16bit_big_endian(tmp_path):
    samples = np.array([0, 65535, 256, 1, 32896, 65280], dtype=">u2")
    (tmp_path / "w.ppm").write_bytes(b"P6 2 1 65535\n" + samples.tobytes())
    out = read_ppm(tmp_path / "w.ppm")
    assert out.reshape(-1).tolist() == [0, 255, 1, 0, 128, 254]


def test_ppm_maxval_scaling_rounds(tmp_path):
    p = tmp_path / "m.ppm"
    p.write_bytes(b"P3 2 1 1000\n0 1000 2 500 998 3\n")
    expected = [round(v * 255 / 1000 + 1e-9) for v in (0, 1000, 2, 500, 998, 3)]
    assert read_ppm(p).reshape(-1).tolist() == expected
    p.write_bytes(b"P6 1 1 1\n\x00\x01\x01")
    assert read_ppm(p).reshape(-1).tolist() == [0, 255, 255]


@pytest.mark.parametrize("magic", [b"P5", b"P2"])
def test_pgm_grey_expanded(tmp_path, magic):
    body = b"\x00\x80\xff" if magic == b"P5" else b"0 128 255"
    (tmp_path / "g.pgm").write_bytes(magic + b"\n3 1\n255\n" + body)
    out = load_image(tmp_path / "g.pgm")
    assert out.shape == (1, 3, 3) and out[0, :, 0].tolist() == [0, 128, 255]
    assert (out[..., 0] == out[..., 1]).all() and (out[..., 1] == out[..., 2]).all()


def test_ppm_trailing_bytes_ignored(tmp_path):
    (tmp_path / "t.ppm").write_bytes(b"P6\n1 1\n255\n\x01\x02\x03\n")
    assert read_ppm(tmp_path / "t.ppm").tolist() == [[[1, 2, 3]]]


@pytest.mark.parametrize("name", ["beach_probe", "campus_probe", "kitchen_probe", "mat1",
                                  "thn_spheremap_studio"])
def test_course_envmaps(shared_data, name):
    p = shared_data / "envmaps" / f"{name}.ppm"
    img = load_image(p)
    assert img.shape == (256, 256, 3) and img.dtype == np.uint8
    assert p.stat().st_size - 15 - 256 * 256 * 3 in (0, 1)  # some carry one trailing byte


def test_course_envmap_trailing_byte_present(shared_data):
    sizes = {p.stat().st_size for p in (shared_data / "envmaps").glob("*.ppm")}
    assert 15 + 256 * 256 * 3 + 1 in sizes


@pytest.mark.parametrize("name,shape", [("brick", (512, 1024, 3)), ("wood", (512, 1024, 3)),
                                        ("mines", (512, 512, 3))])
def test_course_textures(shared_data, name, shape):
    img = load_image(shared_data / "textures" / f"{name}.ppm")
    assert img.shape == shape and 0 < img.mean() < 255


PPM_CORPUS = [
    ("empty", b"", "bad magic"),
    ("bad_magic", b"P7\n1 1\n255\n\x00\x00\x00", "bad magic"),
    ("p1", b"P1\n1 1\n1\n", "bad magic"),
    ("magic_glued", b"P61 1 255\n\x00\x00\x00", "bad magic"),
    ("no_width", b"P6\n", "missing width"),
    ("no_height", b"P6\n4 # only width\n", "missing height"),
    ("no_maxval", b"P6 4 4", "missing maxval"),
    ("neg_width", b"P6\n-4 4\n255\n", "negative"),
    ("neg_height", b"P6\n4 -4\n255\n", "negative"),
    ("zero_width", b"P6\n0 4\n255\n", "width is zero"),
    ("zero_height", b"P3\n4 0\n255\n", "height is zero"),
    ("word_width", b"P6\nfour 4\n255\n", "not a decimal integer"),
    ("maxval0", b"P6\n1 1\n0\n\x00\x00\x00", "maxval 0"),
    ("maxval70000", b"P6\n1 1\n70000\n\x00\x00\x00\x00\x00\x00", "maxval 70000"),
    ("no_ws_after_maxval", b"P6\n1 1\n255", "whitespace"),
    ("truncated", b"P6\n2 2\n255\n" + b"\x00" * 11, "expected 12 bytes, 11 available"),
    ("truncated16", b"P6\n1 1\n65535\n" + b"\x00" * 5, "expected 6 bytes"),
    ("huge", b"P6\n999999999 999999999\n255\n\x00\x00\x00", "more than the limit"),
    ("absurd", b"P6\n" + b"9" * 5000 + b" 1\n255\n", "absurdly large"),
    ("huge_p3", b"P3\n999999999 999999999\n255\n1 2 3\n", "more than the limit"),
    ("p3_short", b"P3\n2 1\n255\n10 20 30 40 50", "expected 6 samples, found 5"),
    ("p3_over", b"P3\n2 1\n100\n1 2 3 4 101 5", "exceeds maxval 100"),
    ("p3_word", b"P3\n2 1\n255\n1 2 3 x 5 6", "not a decimal integer"),
    ("p3_neg", b"P3\n2 1\n255\n1 2 3 -4 5 6", "not a decimal integer"),
    ("p3_huge_sample", b"P3\n1 1\n255\n1 2 99999999999999999999999999", "exceeds maxval"),
    ("p2_float", b"P2\n1 1\n255\n1.5", "not a decimal integer"),
    ("p6_over", b"P6\n1 1\n100\n\x00\x65\x00", "exceeds maxval 100"),
]


@pytest.mark.parametrize("name,content,fragment", PPM_CORPUS, ids=[c[0] for c in PPM_CORPUS])
def test_ppm_malformed(tmp_path, name, content, fragment):
    p = tmp_path / f"{name}.ppm"
    p.write_bytes(content)
    msg = expect_bad(read_ppm, p, fragment)
    assert "byte " in msg  # the byte offset is named
    expect_bad(load_image, p, fragment)


def test_ppm_error_offset(tmp_path):
    p = tmp_path / "o.ppm"
    p.write_bytes(b"P3\n2 1\n100\n1 2 3 4 101 5")
    assert "(byte 19)" in expect_bad(read_ppm, p)
    p.write_bytes(b"P6\n1 1\n0\n\x00\x00\x00")
    assert "(byte 7)" in expect_bad(read_ppm, p)


def test_write_ppm_rejects_bad_arrays(tmp_path):
    with pytest.raises(BadInputError):
        write_ppm(tmp_path / "f.ppm", np.zeros((2, 2, 3), np.float32))
    with pytest.raises(BadInputError):
        write_ppm(tmp_path / "f.ppm", np.zeros((2, 2, 5), np.uint8))


# ---------------------------------------------------------------- other images

def test_png_round_trip(tmp_path):
    img = random_rgb(9, 4)
    save_image(tmp_path / "deep" / "dir" / "a.png", img)
    assert np.array_equal(load_image(tmp_path / "deep" / "dir" / "a.png"), img)
    rgba = np.dstack([img, np.arange(36, dtype=np.uint8).reshape(9, 4)])
    save_image(tmp_path / "b.png", rgba)
    assert np.array_equal(load_image(tmp_path / "b.png"), rgba)


def test_png_grey_and_16bit(tmp_path):
    import imageio.v3 as iio

    grey = np.arange(12, dtype=np.uint8).reshape(3, 4) * 20
    iio.imwrite(tmp_path / "g.png", grey)
    out = load_image(tmp_path / "g.png")
    assert out.shape == (3, 4, 3) and np.array_equal(out[..., 1], grey)
    deep = np.array([[0, 65535, 257 * 100]], dtype=np.uint16)
    iio.imwrite(tmp_path / "d.png", deep)
    assert load_image(tmp_path / "d.png")[0, :, 0].tolist() == [0, 255, 100]


def test_png_palette(tmp_path):
    from PIL import Image

    pal = Image.new("P", (2, 1))
    pal.putpalette([10, 20, 30, 40, 50, 60] + [0] * 762)
    pal.putpixel((1, 0), 1)
    pal.save(tmp_path / "p.png")
    assert load_image(tmp_path / "p.png")[0].tolist() == [[10, 20, 30], [40, 50, 60]]


def test_image_errors(tmp_path):
    expect_bad(load_image, tmp_path / "missing.png", "no such file")
    expect_bad(load_image, tmp_path / "missing.ppm", "no such file")
    (tmp_path / "junk.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really")
    expect_bad(load_image, tmp_path / "junk.png", "cannot read image")
    (tmp_path / "junk.jpg").write_bytes(b"")
    expect_bad(load_image, tmp_path / "junk.jpg", "cannot read image")


# ---------------------------------------------------------------- raw volumes

def test_volume_offset_convention(tmp_path):
    nx, ny, nz = 4, 3, 2
    raw = bytearray(3 * nx * ny * nz)
    for k in range(nz):
        for j in range(ny):
            for i in range(nx):
                off = 3 * (i + nx * (j + ny * k))
                raw[off:off + 3] = bytes([i, j * 10, k * 100])
    (tmp_path / "v.rgb").write_bytes(bytes(raw))
    vol = load_volume(tmp_path / "v.rgb", size=(nx, ny, nz))
    assert vol.shape == (nz, ny, nx, 3) and vol.dtype == np.uint8
    for k in range(nz):
        for j in range(ny):
            for i in range(nx):
                assert vol[k, j, i].tolist() == [i, j * 10, k * 100]


def test_volume_round_trip_and_infer(tmp_path):
    vol = np.random.default_rng(5).integers(0, 256, (6, 6, 6, 3), dtype=np.uint8)
    save_volume(tmp_path / "a" / "c.rgb", vol)
    assert np.array_equal(load_volume(tmp_path / "a" / "c.rgb"), vol)  # 3 * 6**3 inferred
    rgba = np.concatenate([vol, np.zeros((6, 6, 6, 1), np.uint8)], axis=3)
    save_volume(tmp_path / "d.rgb", rgba)
    assert np.array_equal(load_volume(tmp_path / "d.rgb", (6, 6, 6)), vol)


def test_volume_default_128(tmp_path):
    p = tmp_path / "odd.rgb"
    p.write_bytes(b"\x00" * 100)
    expect_bad(load_volume, p, "128x128x128", "6291456", "100")


@pytest.mark.parametrize("size", [(4, 4, 0), (4, -1, 4), (4, 4), (4.0, 4, 4), "444",
                                  (True, 4, 4)])
def test_volume_bad_sizes(tmp_path, size):
    p = tmp_path / "v.rgb"
    p.write_bytes(b"\x00" * 192)
    expect_bad(lambda q: load_volume(q, size), p)


def test_volume_size_mismatch(tmp_path):
    p = tmp_path / "v.rgb"
    p.write_bytes(b"\x00" * 191)
    expect_bad(lambda q: load_volume(q, (4, 4, 4)), p, "192", "191")
    p.write_bytes(b"\x00" * 193)
    expect_bad(lambda q: load_volume(q, (4, 4, 4)), p, "192", "193")
    p.write_bytes(b"")
    expect_bad(load_volume, p, "6291456")
    expect_bad(load_volume, tmp_path / "none.rgb", "no such file")


# ---------------------------------------------------------------- fuzzing

VALID_T = b"2 4\n0 1 2\n2 1 3\n0 0 1\n1 0 0\n0 1 0\n0 0 0\n"
VALID_PPMS = [b"P6\n2 1\n255\n\x01\x02\x03\x04\x05\x06", b"P3 # c\n1 1\n7\n1 2 3\n",
              b"P5\n2 1\n65535\n\x01\x02\x03\x04", b"P2\n2 1\n255\n0 9\n"]
FUZZ = settings(max_examples=200, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])
TOKENS = st.sampled_from([b"0", b"1", b"2", b"3", b"4", b"-1", b"1e9", b"nan", b"inf", b"x",
                          b"255", b"65535", b"0.5", b"#", b"P6", b"P3", b"\n", b" ", b"\x00",
                          b"999999999", b"\xff"])


def _mutate(data: bytes, where: int, tok: bytes, mode: int) -> bytes:
    parts = data.split(b" ")
    i = where % len(parts)
    if mode == 0:
        parts[i] = tok
    elif mode == 1:
        parts.insert(i, tok)
    else:
        del parts[i]
    return b" ".join(parts)


def _only_bad_input(fn, path, data):
    path.write_bytes(data)
    try:
        fn(path)
    except BadInputError as exc:
        assert str(path) in str(exc)


@FUZZ
@given(st.binary(max_size=300))
def test_fuzz_random_bytes(tmp_path_factory, data):
    d = tmp_path_factory.getbasetemp()
    _only_bad_input(read_t, d / "fuzz.t", data)
    _only_bad_input(read_ppm, d / "fuzz.ppm", data)
    _only_bad_input(read_ppm, d / "fuzz2.ppm", b"P6\n" + data)
    _only_bad_input(read_ppm, d / "fuzz3.ppm", b"P3\n" + data)


@FUZZ
@given(st.lists(st.tuples(st.integers(0, 40), TOKENS, st.integers(0, 2)), min_size=1,
                max_size=4), st.integers(0, 3))
def test_fuzz_token_mutations(tmp_path_factory, edits, which):
    d = tmp_path_factory.getbasetemp()
    t_data = VALID_T.replace(b"\n", b" ")
    ppm = VALID_PPMS[which]
    for where, tok, mode in edits:
        t_data = _mutate(t_data, where, tok, mode)
        ppm = _mutate(ppm, where, tok, mode)
    _only_bad_input(read_t, d / "mut.t", t_data)
    _only_bad_input(read_ppm, d / "mut.ppm", ppm)

