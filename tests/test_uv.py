"""The uv technique: a model's own texture, vertex colours, cut-outs and materials, drawn
as the file says; checked per pixel against what the file defines (every input made here
with trimesh, numpy and hand-written glTF)."""
from __future__ import annotations

import base64
import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from PIL import Image

from wgpu_tex import make_scene
from wgpu_tex.api import make_object, make_objects
from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.view import frame_view

pytestmark = pytest.mark.gpu
SIZE = 64


def _texels(h=8, w=8, seed=0) -> np.ndarray:
    return (np.random.default_rng(seed).random((h, w, 3)) * 255).astype(np.uint8)


def _quad_mesh(image: np.ndarray) -> trimesh.Trimesh:
    verts = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)          # trimesh: v up
    mat = trimesh.visual.material.SimpleMaterial(image=Image.fromarray(image),
                                                 diffuse=(255, 255, 255, 255))
    return trimesh.Trimesh(verts, [[0, 1, 2], [0, 2, 3]], process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uv, material=mat))


def _plane_points(scene):
    """Each pixel centre's point (x, y) on the z = 0 plane under the ortho camera."""
    vp = frame_view(scene).camera.view_proj()
    w, h = scene.size
    X, Y = np.meshgrid((np.arange(w) + 0.5) / w * 2 - 1, 1 - (np.arange(h) + 0.5) / h * 2)
    xy = np.linalg.solve(vp[:2, :2], np.stack([X.ravel() - vp[0, 3], Y.ravel() - vp[1, 3]]))
    return xy[0].reshape(h, w), xy[1].reshape(h, w)


def _render(renderer, objs, **kw):
    scene = make_scene(objs, size=SIZE, projection="ortho", msaa=1, light=False, **kw)
    return renderer.render(scene)[..., :3], scene


def test_quad_at_nearest_shows_the_texel_at_every_interior_pixels_uv(renderer, tmp_path):
    """OBJ (v up) and GLB (v down) of the same quad: every pixel whose uv is not on a
    texel edge is exactly the texel there (row 0 of the image at the top), and the two
    files render identically."""
    img = _texels()
    _quad_mesh(img).export(tmp_path / "quad.obj")
    _quad_mesh(img).export(tmp_path / "quad.glb")
    got = {}
    for name in ("quad.obj", "quad.glb"):
        got[name], scene = _render(renderer, make_objects("uv", tmp_path / name, filter="nearest"))
    x, y = _plane_points(scene)
    u, v = (x + 1) / 2, (y + 1) / 2
    tu, tv = u * 8, (1 - v) * 8                          # texel coordinates, row 0 = top
    inside = (u > 0) & (u < 1) & (v > 0) & (v < 1)
    clear = (np.abs(tu - np.round(tu)) > 0.05) & (np.abs(tv - np.round(tv)) > 0.05)
    keep = inside & clear
    assert keep.sum() > 1500
    want = img[np.clip(tv.astype(int), 0, 7), np.clip(tu.astype(int), 0, 7)]
    assert np.array_equal(got["quad.obj"][keep], want[keep])
    assert np.array_equal(got["quad.glb"], got["quad.obj"])
    # the top-left texel shows near the image's top-left corner
    row, col = np.unravel_index(np.argmin((u - 0.06) ** 2 + (v - 0.94) ** 2), u.shape)
    assert row < SIZE // 4 and col < SIZE // 4
    assert np.array_equal(got["quad.obj"][row, col], img[0, 0])


def _gltf(tmp_path, primitives, materials, name="m.gltf"):
    """A glTF file of one mesh: ``primitives`` [(positions, indices, extra attributes
    {name: array}, material index)], every array in one data: URI buffer."""
    blob, views, accessors, prims = b"", [], [], []

    def add(arr, kind, target=None):
        nonlocal blob
        arr = np.ascontiguousarray(arr)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": arr.nbytes})
        blob += arr.tobytes() + b"\0" * (-arr.nbytes % 4)
        comp = 5125 if arr.dtype == np.uint32 else 5126
        acc = {"bufferView": len(views) - 1, "componentType": comp, "count": len(arr),
               "type": kind}
        if kind == "VEC3" and comp == 5126:
            acc["min"], acc["max"] = arr.min(0).tolist(), arr.max(0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    for pos, idx, extra, mat in primitives:
        attrs = {"POSITION": add(np.asarray(pos, np.float32), "VEC3")}
        for key, arr in extra.items():
            arr = np.asarray(arr, np.float32)
            attrs[key] = add(arr, {2: "VEC2", 3: "VEC3", 4: "VEC4"}[arr.shape[1]])
        prims.append({"attributes": attrs, "indices": add(np.asarray(idx, np.uint32).ravel(),
                                                          "SCALAR"), "material": mat})
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
           "nodes": [{"mesh": 0}], "meshes": [{"primitives": prims}], "materials": materials,
           "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                        + base64.b64encode(blob).decode()}],
           "bufferViews": views, "accessors": accessors}
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


QUAD = ([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], [[0, 1, 2], [0, 2, 3]])


def test_vertex_colours_times_the_factor(renderer, tmp_path):
    colours = np.tile([0.2, 0.6, 0.4, 1.0], (4, 1))
    path = _gltf(tmp_path, [(*QUAD, {"COLOR_0": colours}, 0)],
                 [{"pbrMetallicRoughness": {"baseColorFactor": [1.0, 0.5, 1.0, 1.0]}}])
    img, scene = _render(renderer, make_objects("uv", path))
    x, y = _plane_points(scene)
    inside = (np.abs(x) < 0.95) & (np.abs(y) < 0.95)
    want = np.round(np.array([0.2, 0.3, 0.4]) * 255)
    assert np.abs(img[inside].astype(int) - want).max() <= 1


def test_mask_cuts_out_below_the_cutoff(renderer, tmp_path):
    """A texture transparent on its left half (alpha 0.2), MASK at 0.5: the background
    shows there, the texture's colour on the right."""
    tex = np.zeros((4, 4, 4), np.uint8)
    tex[..., :3] = (200, 40, 40)
    tex[..., 3] = 255
    tex[:, :2, 3] = 51
    Image.fromarray(tex).save(tmp_path / "cut.png")
    uv = [[0, 1], [1, 1], [1, 0], [0, 0]]                 # glTF: v down
    path = _gltf(tmp_path, [(*QUAD, {"TEXCOORD_0": uv}, 0)],
                 [{"alphaMode": "MASK", "alphaCutoff": 0.5,
                   "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}])
    doc = json.loads(path.read_text())
    doc["images"], doc["textures"] = [{"uri": "cut.png"}], [{"source": 0, "sampler": 0}]
    doc["samplers"] = [{"magFilter": 9728, "wrapS": 33071, "wrapT": 33071}]
    path.write_text(json.dumps(doc))
    img, scene = _render(renderer, make_objects("uv", path))
    x, y = _plane_points(scene)
    bg = np.round(np.array(scene.background) * 255)
    left = (x < -0.1) & (x > -0.9) & (np.abs(y) < 0.9)
    right = (x > 0.1) & (x < 0.9) & (np.abs(y) < 0.9)
    assert np.abs(img[left].astype(int) - bg).max() <= 1
    assert np.abs(img[right].astype(int) - (200, 40, 40)).max() <= 1


def test_several_materials_are_several_objects_in_the_models_frame(renderer, tmp_path):
    """Two quads side by side, each its own material: two objects, each drawn where the
    file puts it (not centred on its own box), in its own colour."""
    left = ([[-2, -1, 0], [0, -1, 0], [0, 1, 0], [-2, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    right = ([[0, -1, 0], [2, -1, 0], [2, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    white = {"COLOR_0": np.ones((4, 4))}
    path = _gltf(tmp_path, [(*left, white, 0), (*right, white, 1)],
                 [{"pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 1]}},
                  {"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 1, 1]}}])
    objs = make_objects("uv", path)
    assert len(objs) == 2
    img, scene = _render(renderer, objs)
    x, y = _plane_points(scene)
    inner = np.abs(y) < 0.9
    assert np.array_equal(np.unique(img[inner & (x < -0.1) & (x > -1.9)], axis=0), [[255, 0, 0]])
    assert np.array_equal(np.unique(img[inner & (x > 0.1) & (x < 1.9)], axis=0), [[0, 0, 255]])


def test_texture_flag_replaces_the_models_image(renderer, tmp_path):
    _quad_mesh(_texels()).export(tmp_path / "quad.glb")
    other = np.zeros((2, 2, 3), np.uint8)
    other[...] = (10, 220, 30)
    Image.fromarray(other).save(tmp_path / "green.png")
    img, scene = _render(renderer, make_objects("uv", tmp_path / "quad.glb",
                                                tmp_path / "green.png"))
    x, y = _plane_points(scene)
    inside = (np.abs(x) < 0.9) & (np.abs(y) < 0.9)
    assert np.abs(img[inside].astype(int) - (10, 220, 30)).max() <= 1


def test_a_model_without_uv_or_colours_is_refused_naming_it(tmp_path):
    trimesh.creation.box().export(tmp_path / "plain.obj")
    with pytest.raises(BadInputError, match="plain.obj"):
        make_objects("uv", tmp_path / "plain.obj")


def test_torus_refuses_a_model_and_carve_names_the_technique_that_draws_its_texture(tmp_path):
    _quad_mesh(_texels()).export(tmp_path / "quad.glb")
    with pytest.raises(BadInputError, match="generates its own geometry"):
        make_object("torus", tmp_path / "quad.glb")
    res = subprocess.run([sys.executable, "-m", "wgpu_tex", "render", "carve", "--model",
                          str(tmp_path / "quad.glb"), "-o", str(tmp_path / "c.png"),
                          "--size", "16"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    notes = [ln for ln in res.stderr.splitlines() if "own texture" in ln]
    assert len(notes) == 1 and "uv" in notes[0] and "carve" in notes[0], res.stderr


def test_uv_matches_its_float64_truth_on_the_crate():
    """The built-in crate at default quality against the ray-cast truth (barycentric uv,
    the same texel filtering, Phong): interior RMS within 4 levels at 128 px."""
    from wgpu_tex.gpu.renderer import default_renderer
    from wgpu_tex.truth.metrics import compare
    from wgpu_tex.truth.reference import render_reference
    scene = make_scene(make_objects("uv", rotate=(20, -30, 0)), size=128)
    img = default_renderer().render(scene)
    ref = render_reference(scene, samples=4)
    res = compare(img, ref.rgb, ref.coverage, background=scene.background)
    assert res["covered"] > 5000
    assert res["rms"] < 4.0, res
    # a texture flipped upside down is far off: the check can fail
    flipped = make_scene(make_objects("uv", rotate=(20, -30, 0)), size=128)
    for o in flipped.objects:
        o.mesh.uvs[:, 1] = 1 - o.mesh.uvs[:, 1]
    bad = compare(default_renderer().render(flipped), ref.rgb, ref.coverage)
    assert bad["rms"] > 2 * res["rms"]


def _expected_texels(scene, img, transform=np.eye(3)):
    """Each pixel's texel at nearest filtering under ``transform`` (on (u, 1 - v, 1)),
    and the pixels well inside the quad and away from texel edges."""
    x, y = _plane_points(scene)
    u, v = (x + 1) / 2, (y + 1) / 2
    h, w = img.shape[:2]
    tc = np.einsum("ij,...j->...i", transform[:2], np.stack([u, 1 - v, np.ones_like(u)], -1))
    tu, tv = tc[..., 0] * w, tc[..., 1] * h
    inside = (u > 0.02) & (u < 0.98) & (v > 0.02) & (v < 0.98)
    clear = (np.abs(tu - np.round(tu)) > 0.05) & (np.abs(tv - np.round(tv)) > 0.05)
    col, row = np.floor(tu).astype(int) % w, np.floor(tv).astype(int) % h
    return img[row, col], inside & clear


def test_ply_with_uv_and_its_texture_file_matches_the_obj(renderer, tmp_path):
    """An ASCII PLY with per-vertex s, t and ``comment TextureFile``: the texel at every
    pixel's uv, like the OBJ of the same quad."""
    img = _texels(seed=3)
    Image.fromarray(img).save(tmp_path / "tex.png")
    verts = [(-1, -1, 0, 0, 0), (1, -1, 0, 1, 0), (1, 1, 0, 1, 1), (-1, 1, 0, 0, 1)]
    (tmp_path / "quad.ply").write_text(
        "ply\nformat ascii 1.0\ncomment TextureFile tex.png\nelement vertex 4\n"
        "property float x\nproperty float y\nproperty float z\nproperty float s\n"
        "property float t\nelement face 2\nproperty list uchar int vertex_indices\n"
        "end_header\n" + "".join(" ".join(map(str, v)) + "\n" for v in verts)
        + "3 0 1 2\n3 0 2 3\n")
    got, scene = _render(renderer, make_objects("uv", tmp_path / "quad.ply", filter="nearest"))
    want, keep = _expected_texels(scene, img)
    assert keep.sum() > 1500
    assert np.array_equal(got[keep], want[keep])


def test_khr_texture_transform_moves_the_texture_as_the_spec_says(renderer, tmp_path):
    """offset (0.25, 0.5), rotation 0, scale (2, 0.5) on glTF uv: the texel at
    T (u, 1 - v, 1) with T = translate * scale, repeat wrap, nearest."""
    img = _texels(seed=5)
    Image.fromarray(img).save(tmp_path / "t.png")
    uv = [[0, 1], [1, 1], [1, 0], [0, 0]]                   # glTF: v down
    ext = {"KHR_texture_transform": {"offset": [0.25, 0.5], "scale": [2.0, 0.5]}}
    path = _gltf(tmp_path, [(*QUAD, {"TEXCOORD_0": uv}, 0)],
                 [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0,
                                                                 "extensions": ext}}}])
    doc = json.loads(path.read_text())
    doc["images"], doc["textures"] = [{"uri": "t.png"}], [{"source": 0, "sampler": 0}]
    doc["samplers"] = [{"magFilter": 9728, "minFilter": 9728}]
    doc["extensionsUsed"] = ["KHR_texture_transform"]
    path.write_text(json.dumps(doc))
    got, scene = _render(renderer, make_objects("uv", path))
    T = np.array([[2.0, 0, 0.25], [0, 0.5, 0.5], [0, 0, 1]])
    want, keep = _expected_texels(scene, img, T)
    assert keep.sum() > 1000
    assert np.array_equal(got[keep], want[keep])
    plain, _ = _expected_texels(scene, img)
    assert not np.array_equal(want[keep], plain[keep])     # the transform shows
