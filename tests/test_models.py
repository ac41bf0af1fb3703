"""load_textured / own_texture_note (wgpu_tex.io.models): every input is generated here
(trimesh exports, hand-written glTF JSON with data: URI buffers, hand-written PLY); CPU
only."""
from __future__ import annotations

import base64
import io
import json
import math
import struct
import warnings

import numpy as np
import pytest
import trimesh
from PIL import Image

from wgpu_tex.errors import BadInputError
from wgpu_tex.io.models import load_textured, own_texture_note

RED, BLUE = (255, 0, 0), (0, 0, 255)


def _top_red_image(h=4, w=4) -> np.ndarray:
    """uint8 (h, w, 3): the top row red, the bottom row blue, grey between."""
    img = np.full((h, w, 3), 128, np.uint8)
    img[0], img[-1] = RED, BLUE
    return img


def _png_bytes(img: np.ndarray) -> bytes:
    out = io.BytesIO()
    Image.fromarray(img).save(out, format="PNG")
    return out.getvalue()


def _quad(image: np.ndarray) -> trimesh.Trimesh:
    verts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)   # trimesh: v up
    visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.fromarray(image))
    return trimesh.Trimesh(verts, [[0, 1, 2], [0, 2, 3]], visual=visual, process=False)


def _sample(image: np.ndarray, uv) -> np.ndarray:
    """The texel the v-up convention maps ``uv`` to (nearest, row 0 = top)."""
    h, w = image.shape[:2]
    col = min(int(uv[0] * w), w - 1)
    row = min(int((1.0 - uv[1]) * h), h - 1)
    return image[row, col]


# -- uv orientation: OBJ (v up) and glTF (v down) agree ---------------------------------

def test_same_quad_as_obj_and_glb_loads_identical_uvs_and_image(tmp_path):
    img = _top_red_image()
    quad = _quad(img)
    quad.export(tmp_path / "quad.obj")
    quad.export(tmp_path / "quad.glb")
    obj, glb = load_textured(tmp_path / "quad.obj"), load_textured(tmp_path / "quad.glb")
    np.testing.assert_array_equal(obj.positions, glb.positions)
    np.testing.assert_array_equal(obj.uvs, glb.uvs)
    np.testing.assert_array_equal(obj.uvs, quad.visual.uv.astype(np.float32))
    for mesh in (obj, glb):
        assert mesh.name == "quad"
        assert len(mesh.parts) == 1 and (mesh.parts[0].first, mesh.parts[0].count) == (0, 2)
        material = mesh.parts[0].material
        assert material.image.shape == (4, 4, 4) and material.image.dtype == np.uint8
        assert (material.image[:, :, 3] == 255).all()
        np.testing.assert_array_equal(material.image[:, :, :3], img)   # row 0 = top
        top = mesh.uvs[:, 1] == 1.0        # v up = 1 shows the image's top row
        assert top.sum() == 2
        for uv in mesh.uvs[top]:
            assert tuple(_sample(material.image, uv)[:3]) == RED
        for uv in mesh.uvs[~top]:
            assert tuple(_sample(material.image, uv)[:3]) == BLUE
    assert obj.parts[0].material.image_name.endswith(".png")
    assert obj.parts[0].material.base_color[:3] == pytest.approx(
        tuple(quad.visual.material.diffuse[:3] / 255), abs=1 / 255)


def test_textured_box_as_obj_and_glb(tmp_path):
    box = trimesh.creation.box()
    v = box.vertices
    box_uv = np.c_[(v[:, 0] + 0.5) * 0.5 + 0.25 * (v[:, 2] > 0), v[:, 1] + 0.5]
    box.visual = trimesh.visual.TextureVisuals(
        uv=box_uv, image=Image.fromarray(_top_red_image(8, 16)))
    box.export(tmp_path / "box.obj")
    box.export(tmp_path / "box.glb")
    expected = {tuple(p): tuple(np.float32(box_uv[k])) for k, p in enumerate(box.vertices)}
    for name in ("box.obj", "box.glb"):
        mesh = load_textured(tmp_path / name)
        assert mesh.n_triangles == 12 and mesh.parts[0].count == 12
        assert mesh.parts[0].material.image.shape == (8, 16, 4)
        got = {tuple(p): tuple(uv) for p, uv in zip(mesh.positions, mesh.uvs)}
        assert got == expected, name


# -- a hand-written glTF ------------------------------------------------------------------

class GltfBuilder:
    """Accessors packed into one buffer, written as a data: URI."""

    def __init__(self):
        self.blob = bytearray()
        self.doc = {"asset": {"version": "2.0"}, "buffers": [], "bufferViews": [],
                    "accessors": []}

    def view(self, data: bytes, stride=None) -> int:
        while len(self.blob) % 4:
            self.blob += b"\0"
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if stride:
            view["byteStride"] = stride
        self.blob += data
        self.doc["bufferViews"].append(view)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, values, ctype=5126, kind=None, normalized=False, **extra) -> int:
        dtype = {5126: "<f4", 5121: "<u1", 5123: "<u2", 5125: "<u4"}[ctype]
        values = np.asarray(values)
        width = 1 if values.ndim == 1 else values.shape[1]
        acc = {"bufferView": self.view(values.astype(dtype).tobytes()), "componentType": ctype,
               "count": len(values),
               "type": kind or {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}[width]}
        if normalized:
            acc["normalized"] = True
        acc.update(extra)
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def write(self, path):
        self.doc["buffers"] = [{"byteLength": len(self.blob), "uri": "data:application/"
                                "octet-stream;base64," + base64.b64encode(self.blob).decode()}]
        path.write_text(json.dumps(self.doc))
        return path


QUAD = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
QUAD_TRIS = np.array([0, 1, 2, 0, 2, 3])


def spec_texture_transform(offset, rotation, scale):
    """KHR_texture_transform's GLSL, transcribed: mat3(...) lists COLUMNS."""
    def mat3(*columns):
        return np.array(columns, float).reshape(3, 3).T
    c, s = math.cos(rotation), math.sin(rotation)
    translation = mat3(1, 0, 0, 0, 1, 0, offset[0], offset[1], 1)
    rot = mat3(c, s, 0, -s, c, 0, 0, 0, 1)
    sc = mat3(scale[0], 0, 0, 0, scale[1], 0, 0, 0, 1)
    return translation @ rot @ sc


def _two_material_gltf(tmp_path):
    """Mesh 0 (node 0, TRS, with a child node 1 by matrix): primitive 0 textured
    (material 0: MASK, clamp/mirror + nearest, transform choosing TEXCOORD_1), primitive
    1 with COLOR_0 (material 1), primitive 2 without a material (non-indexed)."""
    b = GltfBuilder()
    uv0 = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    uv1 = np.array([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6], [0.7, 0.8]], float)
    colors = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [51, 102, 204]])
    prim0 = {"attributes": {"POSITION": b.accessor(QUAD), "TEXCOORD_0": b.accessor(uv0),
                            "TEXCOORD_1": b.accessor(uv1)},
             "indices": b.accessor(QUAD_TRIS, 5123), "material": 0}
    prim1 = {"attributes": {"POSITION": b.accessor(QUAD + [0, 0, 1]),
                            "TEXCOORD_0": b.accessor(uv0),
                            "COLOR_0": b.accessor(colors, 5121, normalized=True)},
             "indices": b.accessor(QUAD_TRIS, 5121), "material": 1}
    prim2 = {"attributes": {"POSITION": b.accessor(QUAD[[0, 1, 2]] + [0, 0, 2])}}
    transform = {"offset": [0.25, -0.5], "rotation": 0.3, "scale": [2.0, 0.5], "texCoord": 1}
    b.doc.update({
        "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "translation": [1, 2, 3], "scale": [2, 2, 2],
                   "rotation": [0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)],
                   "children": [1]},
                  {"mesh": 1, "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 5, 0, 0, 1]}],
        "meshes": [{"primitives": [prim0, prim1, prim2]},
                   {"primitives": [{"attributes": {"POSITION": prim0["attributes"]["POSITION"],
                                                   "TEXCOORD_0": 1}, "indices": 3}]}],
        "materials": [
            {"name": "tex", "alphaMode": "MASK", "alphaCutoff": 0.3, "doubleSided": True,
             "pbrMetallicRoughness": {
                 "baseColorFactor": [0.5, 0.25, 1.0, 1.0],
                 "baseColorTexture": {"index": 0, "texCoord": 0,
                                      "extensions": {"KHR_texture_transform": transform}}}},
            {"name": "paint", "alphaMode": "BLEND",
             "pbrMetallicRoughness": {"baseColorFactor": [0.1, 0.2, 0.3, 0.4]}}],
        "textures": [{"sampler": 0, "source": 0}],
        "samplers": [{"wrapS": 33071, "wrapT": 33648, "magFilter": 9728}],
        "images": [{"uri": "data:image/png;base64,"
                    + base64.b64encode(_png_bytes(_top_red_image())).decode()}],
        "extensionsUsed": ["KHR_texture_transform"],
    })
    return b.write(tmp_path / "two.gltf"), uv1, colors, transform


def test_gltf_parts_materials_sampler_transform_colours(tmp_path):
    path, uv1, colors, transform = _two_material_gltf(tmp_path)
    mesh = load_textured(path)
    assert mesh.name == "two"
    assert [(p.first, p.count) for p in mesh.parts] == [(0, 2), (2, 2), (4, 1), (5, 2)]
    tex, paint, plain, child = (p.material for p in mesh.parts)
    assert tex.base_color == (0.5, 0.25, 1.0, 1.0) and paint.base_color == (0.1, 0.2, 0.3, 0.4)
    assert (tex.alpha_mode, tex.cutoff, tex.double_sided) == ("MASK", pytest.approx(0.3), True)
    assert (paint.alpha_mode, paint.cutoff, paint.double_sided) == ("BLEND", 0.5, False)
    assert (tex.wrap, tex.filter) == (("clamp", "mirror"), "nearest")
    assert (paint.wrap, paint.filter, paint.image) == (("repeat", "repeat"), "linear", None)
    assert (plain.name, plain.base_color, plain.image) == ("material", (1, 1, 1, 1), None)
    assert child.image is None and child.base_color == (1, 1, 1, 1)
    want = spec_texture_transform(transform["offset"], transform["rotation"], transform["scale"])
    np.testing.assert_allclose(tex.uv_transform, want, rtol=0, atol=1e-15)
    assert not np.allclose(tex.uv_transform, want.T)     # the rotation's sense matters
    np.testing.assert_array_equal(plain.uv_transform, np.eye(3))
    np.testing.assert_array_equal(tex.image[:, :, :3], _top_red_image())
    # the transform's texCoord (1) overrides baseColorTexture's (0); v flipped to v up
    np.testing.assert_allclose(mesh.uvs[:4], np.c_[uv1[:, 0], 1 - uv1[:, 1]], atol=1e-7)
    np.testing.assert_allclose(mesh.uvs[4:8], [[0, 1], [1, 1], [1, 0], [0, 0]])
    np.testing.assert_array_equal(mesh.uvs[8:11], 0)     # a primitive without uvs
    np.testing.assert_allclose(mesh.colors[4:8], np.c_[colors / 255, np.ones(4)], atol=1e-7)
    np.testing.assert_array_equal(mesh.colors[:4], 1)    # parts without colours: white
    assert mesh.normals is None


def test_gltf_node_transforms(tmp_path):
    path, *_ = _two_material_gltf(tmp_path)
    mesh = load_textured(path)
    # node 0: T (1, 2, 3) * Rz(90 deg) * S 2: (x, y, z) -> (1 - 2y, 2 + 2x, 3 + 2z)
    local = np.concatenate([QUAD, QUAD + [0, 0, 1], QUAD[:3] + [0, 0, 2]])
    want = np.c_[1 - 2 * local[:, 1], 2 + 2 * local[:, 0], 3 + 2 * local[:, 2]]
    np.testing.assert_allclose(mesh.positions[:11], want, atol=1e-12)
    # node 1 (child, column-major matrix translating x by 5) under node 0: x 5 -> y + 10
    q = QUAD + [5, 0, 0]
    np.testing.assert_allclose(mesh.positions[11:],
                               np.c_[1 - 2 * q[:, 1], 2 + 2 * q[:, 0], 3 + 2 * q[:, 2]],
                               atol=1e-12)
    np.testing.assert_array_equal(mesh.triangles[:2], [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(mesh.triangles[4], [8, 9, 10])


def test_gltf_mirroring_node_flips_winding(tmp_path):
    b = GltfBuilder()
    prim = {"attributes": {"POSITION": b.accessor(QUAD), "COLOR_0": b.accessor(
        np.ones((4, 4)))}, "indices": b.accessor(QUAD_TRIS, 5125)}
    b.doc.update({"nodes": [{"mesh": 0, "scale": [-1, 1, 1]}],
                  "meshes": [{"primitives": [prim]}]})
    mesh = load_textured(b.write(tmp_path / "mirror.gltf"))
    np.testing.assert_array_equal(mesh.positions[:, 0], -QUAD[:, 0])
    np.testing.assert_array_equal(mesh.triangles, [[2, 1, 0], [3, 2, 0]])
    assert mesh.uvs is None and mesh.colors.shape == (4, 4)


def test_gltf_sparse_accessor_and_byte_stride(tmp_path):
    b = GltfBuilder()
    interleaved = np.zeros((4, 5), np.float32)    # position xyz + uv, 20-byte stride
    interleaved[:, :3], interleaved[:, 3:] = QUAD, [[0, 0], [1, 0], [1, 1], [0, 1]]
    view = b.view(interleaved.tobytes(), stride=20)
    b.doc["accessors"] += [
        {"bufferView": view, "componentType": 5126, "count": 3, "type": "VEC3",
         "sparse": {"count": 1,
                    "indices": {"bufferView": b.view(np.array([2], "<u2").tobytes()),
                                "componentType": 5123},
                    "values": {"bufferView": b.view(np.array([7, 8, 9], "<f4").tobytes())}}},
        {"bufferView": view, "byteOffset": 12, "componentType": 5126, "count": 3,
         "type": "VEC2"}]
    b.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}}]}]
    mesh = load_textured(b.write(tmp_path / "sparse.gltf"))
    want = QUAD.copy()
    want[2] = [7, 8, 9]
    np.testing.assert_array_equal(mesh.positions, want[:3])  # non-indexed: one triangle
    np.testing.assert_array_equal(mesh.uvs, [[0, 1], [1, 1], [1, 0]])


def test_gltf_bad_accessor_names_file_and_accessor(tmp_path):
    b = GltfBuilder()
    b.accessor(QUAD)
    bad = b.accessor(QUAD)
    b.doc["accessors"][bad]["count"] = 40            # 480 bytes from a 48-byte view
    b.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": bad}}]}]
    path = b.write(tmp_path / "broken.gltf")
    with pytest.raises(BadInputError) as err:
        load_textured(path)
    assert str(path) in str(err.value)
    assert f"accessor {bad} reads past the end of bufferView {bad}" in str(err.value)
    b.doc["accessors"][bad]["count"] = 4
    b.doc["bufferViews"][bad]["byteLength"] = 4800   # the view itself past the buffer
    with pytest.raises(BadInputError, match=r"bufferView 1 reads past the end of buffer 0"):
        load_textured(b.write(path))


@pytest.mark.parametrize("change, message", [
    (lambda d: d["meshes"][0]["primitives"][0].update(mode=9), "mode 9"),
    (lambda d: d["meshes"][0]["primitives"][0].update(indices=99), "accessor 99 does not exist"),
    (lambda d: d["materials"][0].update(alphaMode="CUTOUT"), "alphaMode 'CUTOUT'"),
    (lambda d: d.update(extensionsRequired=["KHR_draco_mesh_compression"]),
     "requires KHR_draco_mesh_compression"),
    (lambda d: d["nodes"][1].update(children=[0]), "node 0 is reached twice"),
    (lambda d: d["images"][0].update(uri="../outside.png"), "outside the model's folder"),
])
def test_gltf_bad_files_say_what_is_wrong(tmp_path, change, message):
    path, *_ = _two_material_gltf(tmp_path)
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(BadInputError, match=message) as err:
        load_textured(path)
    assert str(err.value).startswith(str(path))


def test_glb_with_external_image_and_truncated_glb(tmp_path):
    img = _top_red_image(2, 6)
    (tmp_path / "tex dir").mkdir()
    (tmp_path / "tex dir" / "t.png").write_bytes(_png_bytes(img))
    b = GltfBuilder()
    prim = {"attributes": {"POSITION": b.accessor(QUAD), "TEXCOORD_0": b.accessor(QUAD[:, :2])},
            "indices": b.accessor(QUAD_TRIS, 5123), "material": 0}
    b.doc.update({"meshes": [{"primitives": [prim]}],
                  "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
                  "textures": [{"source": 0}], "images": [{"uri": "tex%20dir/t.png"}],
                  "buffers": [{"byteLength": len(b.blob)}]})
    text = json.dumps(b.doc).encode()
    text += b" " * (-len(text) % 4)
    blob = bytes(b.blob) + b"\0" * (-len(b.blob) % 4)
    body = (struct.pack("<II", len(text), 0x4E4F534A) + text
            + struct.pack("<II", len(blob), 0x004E4942) + blob)
    glb = struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body
    (tmp_path / "ext.glb").write_bytes(glb)
    mesh = load_textured(tmp_path / "ext.glb")
    material = mesh.parts[0].material
    assert material.image_name == "t.png"
    np.testing.assert_array_equal(material.image[:, :, :3], img)
    assert own_texture_note(tmp_path / "ext.glb") == "ext.glb has its own texture (t.png)"
    (tmp_path / "cut.glb").write_bytes(glb[:len(glb) - 8])
    with pytest.raises(BadInputError, match="truncated GLB"):
        load_textured(tmp_path / "cut.glb")


# -- OBJ + MTL, PLY -------------------------------------------------------------------

OBJ_TWO = """mtllib two.mtl
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
usemtl red
f 1/1 2/2 3/3
usemtl pic
f 1/1 3/3 4/4
"""


def test_obj_two_materials_and_missing_map_warns(tmp_path):
    (tmp_path / "two.obj").write_text(OBJ_TWO)
    (tmp_path / "two.mtl").write_text(
        "newmtl red\nKd 1 0 0\nd 0.5\nnewmtl pic\nKd 0.2 0.4 0.6\nmap_Kd -clamp on gone.png\n")
    with pytest.warns(UserWarning, match=r"two\.mtl.*'gone\.png'.*not found"):
        mesh = load_textured(tmp_path / "two.obj")
    by_name = {p.material.name: p for p in mesh.parts}
    assert sorted(by_name) == ["pic", "red"] and sum(p.count for p in mesh.parts) == 2
    assert by_name["red"].material.base_color == (1.0, 0.0, 0.0, 0.5)
    pic = by_name["pic"].material
    assert pic.base_color == pytest.approx((0.2, 0.4, 0.6, 1.0)) and pic.image is None
    assert pic.wrap == ("clamp", "clamp")
    firsts = sorted((p.first, p.count) for p in mesh.parts)
    assert firsts == [(0, 1), (1, 1)]
    assert own_texture_note(tmp_path / "two.obj") == "two.obj has its own texture (gone.png)"


def test_no_uv_and_no_colours_is_refused(tmp_path):
    path = tmp_path / "bare.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(BadInputError) as err:
        load_textured(path)
    assert str(err.value) == (f"{path}: no texture coordinates and no vertex colours: the uv "
                              "technique has nothing to show")
    assert own_texture_note(path) is None
    b = GltfBuilder()
    b.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": b.accessor(QUAD[:3])}}]}]
    with pytest.raises(BadInputError, match="no texture coordinates and no vertex colours"):
        load_textured(b.write(tmp_path / "bare.gltf"))


PLY = """ply
format ascii 1.0
comment TextureFile skin.png
element vertex 4
property float x
property float y
property float z
property float s
property float t
property uchar red
property uchar green
property uchar blue
element face 2
property list uchar int vertex_indices
end_header
0 0 0 0 0 255 0 0
1 0 0 1 0 0 255 0
1 1 0 1 1 0 0 255
0 1 0 0 1 51 102 153
3 0 1 2
3 0 2 3
"""


def test_ply_uv_colours_texture_file_and_override(tmp_path):
    img = _top_red_image()
    (tmp_path / "skin.png").write_bytes(_png_bytes(img))
    path = tmp_path / "skin.ply"
    path.write_text(PLY)
    mesh = load_textured(path)
    np.testing.assert_array_equal(mesh.uvs, [[0, 0], [1, 0], [1, 1], [0, 1]])
    np.testing.assert_allclose(mesh.colors[3], [0.2, 0.4, 0.6, 1.0], atol=1e-7)
    np.testing.assert_allclose(mesh.colors[0], [1, 0, 0, 1])
    material = mesh.parts[0].material
    assert material.image_name == "skin.png"
    np.testing.assert_array_equal(material.image[:, :, :3], img)
    assert own_texture_note(path) == "skin.ply has its own texture (skin.png)"
    other = np.zeros((3, 5, 3), np.uint8)
    (tmp_path / "other.png").write_bytes(_png_bytes(other))
    overridden = load_textured(path, texture=tmp_path / "other.png")
    assert overridden.parts[0].material.image.shape == (3, 5, 4)
    assert overridden.parts[0].material.image_name == "other.png"
    path.write_text(PLY.replace("comment TextureFile skin.png\n", ""))
    assert own_texture_note(path) == "skin.ply has its own vertex colours"


def test_own_texture_note_never_raises(tmp_path):
    path, *_ = _two_material_gltf(tmp_path)
    assert own_texture_note(path) == "two.gltf has its own texture (an embedded image)"
    (tmp_path / "junk.gltf").write_bytes(b"\xff{not json")
    (tmp_path / "junk.glb").write_bytes(b"glTF\x02")
    (tmp_path / "junk.ply").write_bytes(b"\x00" * 10)
    for name in ("junk.gltf", "junk.glb", "junk.ply", "missing.obj", "x.stl"):
        assert own_texture_note(tmp_path / name) is None
    b = GltfBuilder()
    b.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": b.accessor(QUAD[:3])}}]}]
    b.doc["materials"] = [{"pbrMetallicRoughness": {"baseColorFactor": [1, 0.5, 1, 1]}}]
    assert own_texture_note(b.write(tmp_path / "tint.gltf")) == \
        "tint.gltf has its own material colours"


def test_unknown_suffix_and_empty_file(tmp_path):
    with pytest.raises(BadInputError, match="unknown model suffix"):
        load_textured(tmp_path / "a.stl")
    (tmp_path / "e.glb").write_bytes(b"")
    with pytest.raises(BadInputError, match="empty"):
        load_textured(tmp_path / "e.glb")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert own_texture_note(tmp_path / "e.glb") is None


def test_embedded_image_over_the_pixel_limit_is_refused(tmp_path, monkeypatch):
    path, *_ = _two_material_gltf(tmp_path)      # a 4 x 4 = 16-pixel embedded image
    monkeypatch.setenv("WGPU_TEX_MAX_PIXELS", "15")
    with pytest.raises(BadInputError, match=r"image 0\).*4x4 = 16 pixels"):
        load_textured(path)
    monkeypatch.setenv("WGPU_TEX_MAX_PIXELS", "16")
    assert load_textured(path).parts[0].material.image.shape == (4, 4, 4)


@pytest.mark.parametrize("mode, want", [(5, [[0, 1, 2], [1, 3, 2]]),
                                        (6, [[1, 2, 0], [2, 3, 0]])])
def test_gltf_strips_and_fans_follow_the_spec(tmp_path, mode, want):
    b = GltfBuilder()
    prim = {"attributes": {"POSITION": b.accessor(QUAD[[0, 1, 3, 2]]),
                           "TEXCOORD_0": b.accessor(QUAD[:, :2])}, "mode": mode}
    b.doc["meshes"] = [{"primitives": [prim]}]
    mesh = load_textured(b.write(tmp_path / "strip.gltf"))
    np.testing.assert_array_equal(mesh.triangles, want)
