"""Models and textures from the Python world (issue 14 item 1), mesh-loader failures in one
style and only regular files read (issue 19 items 2 and 5), scale-free geometry (issue 19
item 3). Every input kind is checked against the render of the equivalent Mesh or array;
every refusal for its message."""
from __future__ import annotations

import os
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

from wgpu_tex.api import make_object, render
from wgpu_tex.errors import BadInputError
from wgpu_tex.io import load_mesh
from wgpu_tex.scene.geometry import prepare_mesh
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.scene.texels import texture_data

from test_bad_input_cli import _expect_one_line

import trimesh  # noqa: E402  (a dependency of the package)


def ico(subdivisions=2):
    """An icosphere whose coordinates are float32-exact (so file round trips are exact),
    stretched so that no axis is special."""
    s = trimesh.creation.icosphere(subdivisions)
    v = (s.vertices * [1.0, 0.75, 0.5]).astype(np.float32).astype(np.float64)
    return v, np.asarray(s.faces, dtype=np.int64)


def rnd(*args, **kw):
    return render(*args, size=kw.pop("size", 40), rotate=kw.pop("rotate", (20, 30, 0)), **kw)


# ------------------------------------------------------------------ model input kinds
@pytest.mark.gpu
def test_every_model_kind_renders_as_the_equivalent_mesh(tmp_path):
    v, f = ico()
    want = rnd("carve", Mesh(v, f))
    tm = trimesh.Trimesh(v, f, process=False)
    tm.export(tmp_path / "m.obj")
    tm.export(tmp_path / "m.glb")
    kinds = {
        "Trimesh": tm,
        "Scene": trimesh.Scene(tm),
        "float32 pair": (v.astype(np.float32), f.astype(np.uint32)),
        "list pair": (v.tolist(), f.tolist()),
        "uint16 faces": (v, f.astype(np.uint16)),
        "obj path": str(tmp_path / "m.obj"),
        "glb Path": tmp_path / "m.glb",
    }
    for name, model in kinds.items():
        assert np.array_equal(rnd("carve", model), want), name
    # integer vertices of any width: the same image as their float64 values
    iv = np.rint(v * 1000).astype(np.int32)
    assert np.array_equal(rnd("mirror", (iv, f)), rnd("mirror", Mesh(iv.astype(float), f)))


@pytest.mark.gpu
def test_gltf_scene_nodes_are_flattened_with_their_transforms(tmp_path):
    v, f = ico(1)
    a = np.eye(4)
    a[:3, 3] = [1.5, 0.0, -0.25]
    b = np.diag([0.5, 0.5, 0.5, 1.0])
    b[:3, :3] = b[:3, :3] @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]])   # 90 deg about z
    b[:3, 3] = [-1.0, 0.5, 0.0]
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.Trimesh(v, f, process=False), node_name="a", transform=a)
    scene.add_geometry(trimesh.Trimesh(v, f, process=False), node_name="b", transform=b)
    scene.export(tmp_path / "two.glb")
    pre = [v @ m[:3, :3].T + m[:3, 3] for m in (a, b)]
    flat = Mesh(np.vstack(pre), np.vstack([f, f + len(v)]))
    loaded = load_mesh(tmp_path / "two.glb")
    assert loaded.n_triangles == 2 * len(f)
    want = rnd("carve", flat)
    assert np.array_equal(rnd("carve", tmp_path / "two.glb"), want)
    assert np.array_equal(rnd("carve", scene), want)        # the in-memory scene alike
    assert not np.array_equal(rnd("carve", Mesh(v, f)), want)


MODEL_REFUSALS = [
    (42, "got builtins.int"),
    ({"vertices": 1}, "got builtins.dict"),
    (np.zeros((3, 3)), "got numpy.ndarray"),
    ((np.zeros((3, 3)), np.zeros((1, 3), np.int64), 1), "got builtins.tuple"),
    (("a", "b"), "vertices must be a (V, 3) array of real numbers"),
    ((np.zeros((3, 2)), [[0, 1, 2]]), "got shape (3, 2)"),
    ((np.zeros((3, 3), complex), [[0, 1, 2]]), "complex128"),
    ((np.eye(3), np.zeros((0, 3), np.int64)), "point cloud"),
    ((np.eye(3), [[0.0, 1.0, 2.0]]), "faces must be a (T, 3) array of integers"),
    ((np.eye(3), [[0, 1, 3]]), "outside 0..2"),
    ((np.eye(3), [[0, -1, 2]]), "outside 0..2"),
    (([[0, 0, 0], [1, np.nan, 0], [0, 1, 0]], [[0, 1, 2]]), "non-finite"),
    (([[0, 0, 0], [1, np.inf, 0], [0, 1, 0]], [[0, 1, 2]]), "non-finite"),
    (([[1, 2, 3]] * 3, [[0, 1, 2]]), "all vertices are equal"),
    (([[0, 0, 0], [1, 1, 1], [3, 3, 3], [2, 2, 2]], [[0, 1, 2], [1, 2, 3]]), "collinear"),
    (([[-1e308, 0, 0], [1e308, 0, 0], [0, 1e308, 0]], [[0, 1, 2]]), "overflow"),
]


@pytest.mark.parametrize("model,fragment", MODEL_REFUSALS,
                         ids=[str(i) for i in range(len(MODEL_REFUSALS))])
def test_model_refusals_name_what_was_given(model, fragment):
    with warnings.catch_warnings():
        warnings.simplefilter("error")                   # no numpy RuntimeWarning leaks
        with pytest.raises(BadInputError) as info:
            make_object("carve", model)
    msg = str(info.value)
    assert fragment in msg, msg
    if fragment.startswith("got ") and "." in fragment:
        assert "trimesh.Trimesh" in msg and "(vertices, faces)" in msg, msg  # what is accepted


def test_trimesh_objects_without_triangles_are_refused():
    for obj, fragment in [(trimesh.PointCloud(np.eye(3)), "point cloud (3 points)"),
                          (trimesh.Trimesh(np.eye(3), np.zeros((0, 3), np.int64)), "no faces"),
                          (trimesh.Scene(), "no geometry"),
                          (trimesh.Scene(trimesh.PointCloud(np.eye(3))), "point cloud")]:
        with pytest.raises(BadInputError, match=re.escape(fragment)):
            make_object("mirror", obj)


# ------------------------------------------------------------------ texture input kinds
def test_texture_arrays_convert_to_uint8():
    rng = np.random.default_rng(3)
    u8 = rng.integers(0, 256, (5, 6, 3), dtype=np.uint8)
    assert np.array_equal(texture_data(u8), u8)
    assert np.array_equal(texture_data(u8.astype(np.uint16) * 257), u8)    # 16-bit scale
    assert np.array_equal(texture_data(u8 / 255.0), u8)
    assert np.array_equal(texture_data(u8.astype(np.float32) / 255), u8)
    grey = u8[..., 0]
    assert np.array_equal(texture_data(grey), np.repeat(grey[..., None], 3, -1))
    la = np.stack([grey, u8[..., 1]], -1)
    assert np.array_equal(texture_data(la), np.stack([grey, grey, grey, u8[..., 1]], -1))
    rgba = np.concatenate([u8, u8[..., :1]], -1)
    assert np.array_equal(texture_data(rgba), rgba)
    vol = rng.integers(0, 256, (2, 3, 4, 1), dtype=np.uint8)
    assert texture_data(vol, "3d").shape == (2, 3, 4, 3)


def test_pil_images_convert_like_their_arrays():
    from PIL import Image
    rng = np.random.default_rng(4)
    rgb = rng.integers(0, 256, (4, 5, 3), dtype=np.uint8)
    assert np.array_equal(texture_data(Image.fromarray(rgb)), rgb)
    grey = rgb[..., 0]
    assert np.array_equal(texture_data(Image.fromarray(grey)), np.repeat(grey[..., None], 3, -1))
    pal = Image.fromarray(rgb).convert("P")
    assert np.array_equal(texture_data(pal), np.asarray(pal.convert("RGB")))
    cmyk = Image.fromarray(rgb).convert("CMYK")
    assert np.array_equal(texture_data(cmyk), np.asarray(cmyk.convert("RGB")))
    g16 = Image.fromarray(grey.astype(np.uint16) * 257)
    assert np.array_equal(texture_data(g16), np.repeat(grey[..., None], 3, -1))


def test_float_texture_outside_unit_range_is_clipped_with_a_warning():
    with pytest.warns(UserWarning, match=r"outside \[0, 1\]: clipped"):
        out = texture_data(np.array([[[-0.5, 0.5, 2.0]]]))
    assert out.tolist() == [[[0, 128, 255]]]


TEXTURE_REFUSALS = [
    ("carve", np.zeros((8, 8)), "got shape (8, 8)"),                 # 2D array to carve
    ("carve", np.zeros((8, 8, 3), np.uint8), "got shape (8, 8, 3)"),
    ("torus", np.zeros((2, 8, 8, 3), np.uint8), "got shape (2, 8, 8, 3)"),
    ("torus", np.zeros((8, 8, 5), np.uint8), "got shape (8, 8, 5)"),
    ("torus", np.zeros((0, 8, 3), np.uint8), "empty"),
    ("torus", np.zeros((8, 8, 3), np.int32), "dtype int32"),
    ("torus", np.zeros((8, 8, 3), bool), "bool"),
    ("mirror", np.full((8, 8, 3), np.nan), "non-finite"),
    ("mirror", [["a"]], "<U1"),
]


@pytest.mark.parametrize("tech,data,fragment", TEXTURE_REFUSALS,
                         ids=[str(i) for i in range(len(TEXTURE_REFUSALS))])
def test_texture_refusals_name_the_shape_or_dtype(tech, data, fragment):
    with pytest.raises(BadInputError) as info:
        make_object(tech, texture=data)
    assert fragment in str(info.value) and tech in str(info.value), str(info.value)


@pytest.mark.gpu
def test_texture_kinds_render_like_the_uint8_array(tmp_path):
    from PIL import Image
    from wgpu_tex.io import save_image
    rng = np.random.default_rng(5)
    u8 = rng.integers(0, 256, (16, 32, 3), dtype=np.uint8)
    want = rnd("torus", texture=u8)
    save_image(tmp_path / "t.png", u8)
    for name, tex in {"uint16": u8.astype(np.uint16) * 257, "float": u8 / 255.0,
                      "PIL": Image.fromarray(u8), "path": tmp_path / "t.png"}.items():
        assert np.array_equal(rnd("torus", texture=tex), want), name
    vol = rng.integers(0, 256, (8, 8, 8, 3), dtype=np.uint8)
    assert np.array_equal(rnd("carve", texture=vol / 255.0), rnd("carve", texture=vol))


# ------------------------------------------------------------------ scale-free geometry
@pytest.mark.parametrize("scale", [1e-300, 1e-30, 1e30, 1e300, 2.0 ** -1000, 2.0 ** 1000])
def test_prepared_positions_are_scale_free(scale):
    v, f = ico(1)
    base, big = prepare_mesh(Mesh(v, f)), prepare_mesh(Mesh(v * scale, f))
    assert np.abs(big.positions_rel).max() <= 1.5
    assert big.radius == pytest.approx(base.radius * scale, rel=1e-12)
    np.testing.assert_allclose(big.positions_rel, base.positions_rel * (base.unit * scale
                                                                         / big.unit), rtol=1e-6)
    np.testing.assert_allclose(big.normals, base.normals, atol=1e-6)
    assert big.box_scale * big.positions_rel.max(0) + big.box_offset == pytest.approx(
        base.box_scale * base.positions_rel.max(0) + base.box_offset, abs=1e-6)


@pytest.mark.gpu
@pytest.mark.parametrize("technique", ["carve", "mirror"])
def test_any_extent_renders_the_unit_model_image(technique):
    """Powers of two scale every float exactly, so their images are bit-identical to the
    unit model's. A decimal scale rounds the model itself (p * 1e-300 is not exactly p
    scaled) and with it the float32 positions' last bits: at most a few edge pixels by 1
    level, measured here."""
    v, f = ico(3)
    v = v + [0.3, 0.1, -0.2]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        want = rnd(technique, Mesh(v, f), size=64)
        for k in (-1000, -100, 100, 1000):
            assert np.array_equal(rnd(technique, Mesh(v * 2.0 ** k, f), size=64), want), k
        for scale in (1e-300, 1e-30, 1e30, 1e300):
            got = rnd(technique, Mesh(v * scale, f), size=64)
            diff = np.abs(got.astype(int) - want)
            assert diff.max() <= 1, scale
            assert np.count_nonzero(diff.any(-1)) <= 4, scale         # of 4096 pixels


def test_tiny_and_huge_obj_files_load_and_frame(tmp_path):
    v, f = ico(1)
    for scale in (1e-300, 1e300):
        p = tmp_path / f"s{scale:g}.obj"      # full precision (trimesh's export has 8 digits)
        p.write_text("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in (v * scale).tolist())
                     + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f.tolist()))
        prep = prepare_mesh(load_mesh(p))
        assert np.abs(prep.positions_rel).max() <= 1.5
        assert prep.radius == pytest.approx(prepare_mesh(Mesh(v, f)).radius * scale, rel=1e-6)


@pytest.mark.parametrize("text,fragment", [
    ("v 0 0 0\nv 1e308 0 0\nv -1e308 1e308 0\nf 1 2 3\n", "overflow"),
    ("v 0 0 0\nv 1e400 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite"),
    ("v 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\n", "all vertices are equal"),
    ("v 0 0 0\nv 1 1 1\nv 2 2 2\nf 1 2 3\n", "collinear"),
])
def test_undrawable_mesh_files_are_refused_with_the_file_named(tmp_path, capsys, text, fragment):
    p = tmp_path / "bad.obj"
    p.write_text(text)
    line = _expect_one_line(capsys, ["render", "carve", "--model", str(p), "--size", "8",
                                     "-o", str(tmp_path / "x.png")], p)
    assert fragment in line, line


# ------------------------------------------------------------------ loader failures
@pytest.mark.parametrize("name,data,fragment", [
    # garbage: refused as unreadable, or (where charset_normalizer is installed, as the
    # `peers` extra brings it, and trimesh decodes the bytes as text) as empty
    ("garbage.obj", bytes(range(256)) * 8, "(cannot read as OBJ|read as OBJ: no triangles)"),
    ("garbage.stl", bytes(range(255, -1, -1)) * 8, "(cannot read as STL|read as STL: no triangles)"),
    ("empty.glb", b"", "cannot read as GLB: the file is empty"),
    ("empty.stl", b"", "cannot read as STL: the file is empty"),
    ("short.glb", b"glTF\x02\x00\x00\x00", "cannot read as GLB"),
    ("points.xyz", b"0 0 0\n1 0 0\n0 1 0\n", "point cloud"),
    ("vertices_only.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no triangles"),
])
def test_loader_failures_share_one_message_style(tmp_path, capsys, name, data, fragment):
    p = tmp_path / name
    p.write_bytes(data)
    line = _expect_one_line(capsys, ["render", "mirror", "--model", str(p), "--size", "8",
                                     "-o", str(tmp_path / "x.png")], p)
    assert re.search(fragment, line) and "charset_normalizer" not in line, line
    assert "IndexError" not in line or "truncated or malformed" in line, line


def test_symlink_loop_is_named_as_one(tmp_path):
    (tmp_path / "a.obj").symlink_to(tmp_path / "b.obj")
    (tmp_path / "b.obj").symlink_to(tmp_path / "a.obj")
    with pytest.raises(BadInputError, match="loop of symbolic links"):
        load_mesh(tmp_path / "a.obj")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_a_fifo_model_is_refused(tmp_path):
    os.mkfifo(tmp_path / "pipe.obj")
    with pytest.raises(BadInputError, match="not a regular file"):
        load_mesh(tmp_path / "pipe.obj")


_LOAD = ("import sys, warnings; warnings.simplefilter('always');"
         "from wgpu_tex.io import load_mesh; m = load_mesh(sys.argv[1]);"
         "print('loaded', m.n_triangles)")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
@pytest.mark.parametrize("mtl", [None, "newmtl m\nmap_Kd pipe.png\n"])
def test_obj_referring_to_a_fifo_returns(tmp_path, mtl):
    """mtllib (or the material's map_Kd) names a FIFO with no writer: reading it would
    block forever; it is skipped with a warning. The subprocess timeout is the guard."""
    os.mkfifo(tmp_path / ("pipe.png" if mtl else "pipe.mtl"))
    if mtl:
        (tmp_path / "pipe.mtl").write_text(mtl)
    obj = tmp_path / "m.obj"
    obj.write_text("mtllib pipe.mtl\nusemtl m\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\n"
                   "vt 0 1\nf 1/1 2/2 3/3\n")
    try:
        run = subprocess.run([sys.executable, "-c", _LOAD, str(obj)], capture_output=True,
                             text=True, timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail("load_mesh blocked on a FIFO")
    assert run.returncode == 0, run.stderr
    assert "loaded 1" in run.stdout
    assert "not a regular file" in run.stderr and "pipe." in run.stderr
