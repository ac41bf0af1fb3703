"""Models with their own materials: :func:`load_textured` reads an OBJ (+ MTL), glTF / GLB
or PLY file as ONE `Mesh` whose ``parts`` give each range of triangles its `Material`
(base colour factor, base-colour image, sampler, alpha mode, KHR_texture_transform), with
uvs in the v-up convention of :mod:`wgpu_tex.scene.material`; :func:`own_texture_note`
says cheaply whether a model file carries a texture or colours of its own.

Who reads what: OBJ geometry and PLY through trimesh's loaders (as :mod:`.meshes` does);
MTL files, glTF / GLB (JSON, GLB chunks, buffers, bufferViews, accessors, the node
hierarchy) by the small readers here, because trimesh drops samplers, texCoord sets and
texture transforms; every image through :mod:`.images` (pixel limit checked from the
header before decoding). A file a model refers to is read only if it is a regular file
inside the model's folder. Plain geometry is :func:`.meshes.load_mesh`'s (unchanged).

Not read: morph targets, skins, animations, cameras, Draco / meshopt compression,
KTX2 / basisu images, metallic-roughness, normal, occlusion and emissive maps."""
from __future__ import annotations

import base64
import binascii
import io
import json
import math
import os
import re
import struct
import urllib.parse
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wgpu_tex.errors import BadInputError
from wgpu_tex.io._checks import open_regular, require_file
from wgpu_tex.io.images import _decode, _to_uint8, load_image
from wgpu_tex.io.meshes import (_check_obj_indices, _failure, _transformed, read_regular,
                                validate_mesh)
from wgpu_tex.scene.material import ALPHA_MODES, Material, MeshPart
from wgpu_tex.scene.mesh import Mesh

MODEL_SUFFIXES = (".obj", ".gltf", ".glb", ".ply")
NOTHING_TO_SHOW = ("no texture coordinates and no vertex colours: the uv technique has "
                   "nothing to show")


# -- the whole model ------------------------------------------------------------------

@dataclass(eq=False)
class _Part:
    """One part as read: its own vertices (float64, transformed), local triangles, and
    optional per-vertex normals, uvs (v up) and RGBA colours in [0, 1]."""

    positions: np.ndarray
    triangles: np.ndarray
    material: Material
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    colors: np.ndarray | None = None


def load_textured(path: str | os.PathLike,
                  texture: str | os.PathLike | None = None) -> Mesh:
    """Load an OBJ (+ MTL), glTF, GLB or PLY model with its own materials as one Mesh:
    the parts' vertices concatenated (glTF node transforms applied), triangles part by
    part, ``parts`` a MeshPart per OBJ material / glTF primitive / PLY file, ``uvs`` v up
    ((0, 0) for a part without uvs; None when no part has any), ``colors`` RGBA in [0, 1]
    (white for a part without; None when none has any), ``normals`` only when every part
    supplies them, ``name`` the file stem. ``texture``: an image file that replaces every
    part's image (for a PLY without a ``TextureFile`` comment, say). BadInputError naming
    the file for anything unreadable, and when there are neither uvs nor colours."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MODEL_SUFFIXES:
        raise BadInputError(f"unknown model suffix {path.suffix!r}; models with their own "
                            "materials are read from " + " ".join(MODEL_SUFFIXES), path)
    require_file(path)
    data = read_regular(path, "model file")
    if not data:
        raise BadInputError("the file is empty (no triangles)", path)
    if suffix == ".obj":
        parts = _obj_parts(path, data)
    elif suffix == ".ply":
        parts = _ply_parts(path, data)
    else:
        parts = _Gltf(path, data).parts()
    if texture is not None:
        _override_image(parts, Path(texture))
    return _assemble(path, parts)


def _override_image(parts, texture: Path) -> None:
    image = _rgba(load_image(texture))
    for part in parts:
        part.material.image, part.material.image_name = image, texture.name


def _assemble(path: Path, parts) -> Mesh:
    parts = [p for p in parts if len(p.triangles)]
    if not parts:
        raise BadInputError("no triangles to draw", path)
    for k, p in enumerate(parts):
        if p.triangles.min() < 0 or p.triangles.max() >= len(p.positions):
            raise BadInputError(f"part {k} ({p.material.name!r}) has a triangle index out of "
                                f"range [0, {len(p.positions)})", path)
    uvs = _stacked(parts, "uvs", 2, 0.0)
    colors = _stacked(parts, "colors", 4, 1.0)
    if uvs is None and colors is None:
        raise BadInputError(NOTHING_TO_SHOW, path)
    for name, values in (("texture coordinates", uvs), ("vertex colours", colors)):
        if values is not None and not np.isfinite(values).all():
            raise BadInputError(f"{name} include non-finite values", path)
    normals = None
    if all(p.normals is not None for p in parts):
        normals = np.concatenate([p.normals for p in parts])
    vertex_offsets = np.cumsum([0] + [len(p.positions) for p in parts])
    firsts = np.cumsum([0] + [len(p.triangles) for p in parts])
    mesh = Mesh(np.concatenate([p.positions for p in parts]),
                np.concatenate([p.triangles + off for p, off in zip(parts, vertex_offsets)]),
                normals=normals, uvs=uvs, colors=colors, name=path.stem,
                parts=[MeshPart(int(first), len(p.triangles), p.material)
                       for p, first in zip(parts, firsts)])
    return validate_mesh(mesh, path)


def _stacked(parts, attr: str, width: int, fill: float):
    got = [getattr(p, attr) for p in parts]
    if all(g is None for g in got):
        return None
    return np.concatenate([np.full((len(p.positions), width), fill, np.float32)
                           if g is None else np.asarray(g, np.float32).reshape(-1, width)
                           for p, g in zip(parts, got)])


def _rgba(image: np.ndarray) -> np.ndarray:
    """uint8 (H, W, 3|4) as (H, W, 4), alpha 255 where the file has none."""
    if image.shape[2] == 4:
        return image
    alpha = np.full(image.shape[:2] + (1,), 255, np.uint8)
    return np.ascontiguousarray(np.concatenate([image, alpha], axis=2))


def _unit_colors(colors) -> np.ndarray:
    """(n, 3|4) colours as float32 RGBA in [0, 1]: integers scaled by their type's
    maximum, floats clipped; alpha 1 where there is none."""
    c = np.asarray(colors)
    if c.dtype.kind in "ui":
        c = c.astype(np.float64) / np.iinfo(c.dtype).max
    c = np.clip(np.nan_to_num(c.astype(np.float64)), 0.0, 1.0)
    if c.shape[1] == 3:
        c = np.concatenate([c, np.ones((len(c), 1))], axis=1)
    return c[:, :4].astype(np.float32)


def _inside(model: Path, name: str) -> Path | None:
    """``name`` (relative to the model's folder) as a path inside that folder, or None
    when it would lie outside (absolute, or climbing out with '..')."""
    folder = os.path.abspath(model.parent)
    name = name.strip().replace("\\", "/")
    target = os.path.normpath(os.path.join(folder, name))
    if os.path.isabs(name) or os.path.commonpath([folder, target]) != folder:
        return None
    return Path(target)


def _referenced(model: Path, name: str) -> Path | None:
    """An OBJ / PLY reference to a file: the name inside the model's folder, else (an
    absolute or outside path, as exporters write) its base name there; None if neither
    exists."""
    for cand in (_inside(model, name), _inside(model, re.split(r"[\\/]", name.strip())[-1])):
        if cand is not None and os.path.lexists(cand):
            return cand
    return None


def _warn(model: Path, message: str) -> None:
    warnings.warn(f"{model}: {message}", stacklevel=3)


def _image_file(model: Path, name: str, what: str):
    """(image RGBA, file name) of an OBJ / PLY texture, or (None, "") with a warning when
    the file is not there."""
    file = _referenced(model, name)
    if file is None:
        _warn(model, f"{what} {name!r} not found: using the colour factor")
        return None, ""
    return _rgba(load_image(file)), file.name


# -- OBJ + MTL --------------------------------------------------------------------------

_MTLLIB = re.compile(r"(?m)^[ \t]*mtllib[ \t]+(.+?)[ \t]*$")
# map_Kd options and how many arguments each takes (-o -s -t: up to 3 numbers)
_MAP_OPTIONS = {"-blendu": 1, "-blendv": 1, "-bm": 1, "-boost": 1, "-cc": 1, "-clamp": 1,
                "-imfchan": 1, "-mm": 2, "-texres": 1, "-type": 1, "-o": 3, "-s": 3, "-t": 3}


def _obj_parts(path: Path, data: bytes) -> list:
    """An OBJ as parts, one per material (trimesh groups the faces by ``usemtl``)."""
    from trimesh.exchange.obj import load_obj

    _check_obj_indices(path, data)
    text = data.decode("utf-8", "replace")
    materials = _obj_materials(path, text)
    # trimesh is given only the material names (no map_Kd: it decodes no image)
    names = "".join(f"newmtl {name}\n" for name in materials)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            kw = load_obj(io.BytesIO(data), resolver=_NamesOnly(names), group_material=True,
                          maintain_order=True)
    except Exception as exc:  # trimesh raises many unrelated types on bad files
        raise BadInputError(f"cannot read as OBJ: {_failure(exc, 'OBJ')}", path) from None
    geometry = kw.get("geometry") if isinstance(kw.get("geometry"), dict) else {}
    parts = []
    for geom in geometry.values():
        if not isinstance(geom, dict) or geom.get("faces") is None:
            continue
        visual = geom.get("visual")
        name = getattr(getattr(visual, "material", None), "name", None)
        material = materials.get(name) or Material(name=name or "material")
        uv = getattr(visual, "uv", None)
        verts = np.asarray(geom["vertices"], np.float64)
        colors = geom.get("vertex_colors")
        if colors is not None:
            colors = np.asarray(colors, np.float64)
            colors = _unit_colors(colors / 255 if colors.max(initial=0) > 1 else colors)
        parts.append(_Part(verts, np.asarray(geom["faces"], np.int64).reshape(-1, 3),
                           material, normals=geom.get("vertex_normals"),
                           uvs=None if uv is None else np.asarray(uv, np.float64),
                           colors=colors))
    return parts


class _NamesOnly:
    """A trimesh resolver that answers every request with the same MTL text."""

    def __init__(self, mtl: str):
        self.mtl = mtl.encode()

    def get(self, name):
        return self.mtl

    __getitem__ = get


def _obj_materials(path: Path, text: str) -> dict:
    """name -> Material for every ``newmtl`` of every ``mtllib`` the OBJ names."""
    materials = {}
    for line in _MTLLIB.findall(text):
        for name in line.split():
            file = _referenced(path, name)
            if file is None:
                _warn(path, f"material library {name!r} not found")
                continue
            mtl = read_regular(file, "material library").decode("utf-8", "replace")
            for entry in _parse_mtl(mtl):
                materials[entry["name"]] = _mtl_material(file, entry)
    return materials


def _parse_mtl(text: str) -> list:
    """The MTL's materials as dicts: name, and the Kd, d, Tr, map_Kd lines' values."""
    entries = []
    for line in text.splitlines():
        key, _, rest = line.strip().partition(" ")
        key, rest = key.lower(), rest.strip()
        if key == "newmtl":
            entries.append({"name": " ".join(rest.split())})
        elif entries and key in ("kd", "d", "tr", "map_kd") and rest:
            entries[-1][key] = rest
    return entries


def _floats(text: str, n: int) -> list:
    try:
        values = [float(v) for v in text.split()[:n]]
    except ValueError:
        return []
    return values if all(math.isfinite(v) for v in values) else []


def _mtl_material(mtl: Path, entry: dict) -> Material:
    """A Material from an MTL entry: Kd, d (or 1 - Tr) as alpha, the map_Kd image
    (relative to the MTL's folder) with its -clamp, -o and -s options."""
    kd = _floats(entry.get("kd", ""), 3)
    rgb = (kd * 3)[:3] if len(kd) in (1, 3) else [1.0, 1.0, 1.0]
    alpha = _floats(entry.get("d", ""), 1) or [1.0 - v for v in _floats(entry.get("tr", ""), 1)]
    color = tuple(float(np.clip(v, 0, 1)) for v in rgb + (alpha or [1.0]))
    material = Material(name=entry["name"], base_color=color)
    if "map_kd" in entry:
        file, options = _map_options(entry["map_kd"])
        material.image, material.image_name = _image_file(
            mtl, file, f"texture (map_Kd of material {entry['name']!r})")
        if options.get("-clamp", ["off"])[0].lower() == "on":
            material.wrap = ("clamp", "clamp")
        material.uv_transform = _mtl_transform(options)
    return material


def _map_options(text: str):
    """A map_Kd statement's file name and its options (name -> argument strings)."""
    tokens, options, k = text.split(), {}, 0
    while k < len(tokens) - 1 and tokens[k].lower() in _MAP_OPTIONS:
        opt, k = tokens[k].lower(), k + 1
        args = []
        while len(args) < _MAP_OPTIONS[opt] and k < len(tokens) - 1:
            if opt in ("-o", "-s", "-t") and not _floats(tokens[k], 1):
                break
            args.append(tokens[k])
            k += 1
        options[opt] = args
    return " ".join(tokens[k:]), options


def _mtl_transform(options: dict) -> np.ndarray:
    """map_Kd ``-o`` / ``-s`` (on v-up uvs: u' = s u + o) as the image-convention matrix
    on (u, 1 - v, 1)."""
    o = (_floats(" ".join(options.get("-o", [])), 2) + [0.0, 0.0])[:2]
    s = (_floats(" ".join(options.get("-s", [])), 2) + [1.0, 1.0])[:2]
    return np.array([[s[0], 0, o[0]], [0, s[1], 1 - s[1] - o[1]], [0, 0, 1]], np.float64)


# -- PLY ------------------------------------------------------------------------------

_TEXTURE_FILE = re.compile(rb"(?im)^comment[ \t]+TextureFile[ \t]+(.+?)[ \t]*\r?$")


def _ply_header(data: bytes) -> bytes:
    end = data.find(b"end_header")
    return data[:end if end >= 0 else 1 << 16]


def _ply_parts(path: Path, data: bytes) -> list:
    """A PLY as one part: per-vertex uvs, vertex colours, the ``TextureFile`` image."""
    from trimesh.exchange.ply import load_ply
    from trimesh.visual import TextureVisuals

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            kw = load_ply(io.BytesIO(data), fix_texture=False, skip_materials=True)
    except Exception as exc:  # trimesh raises many unrelated types on bad files
        raise BadInputError(f"cannot read as PLY: {_failure(exc, 'PLY')}", path) from None
    if kw.get("faces") is None or kw.get("vertices") is None:
        raise BadInputError("no triangles to draw (the PLY has no faces)", path)
    material = Material(name=path.stem)
    named = _TEXTURE_FILE.search(_ply_header(data))
    if named:
        name = named.group(1).decode("utf-8", "replace")
        material.image, material.image_name = _image_file(path, name, "TextureFile")
    visual = kw.get("visual")
    uv = visual.uv if isinstance(visual, TextureVisuals) else None
    colors = kw.get("vertex_colors")
    return [_Part(np.asarray(kw["vertices"], np.float64),
                  np.asarray(kw["faces"], np.int64).reshape(-1, 3), material,
                  normals=kw.get("vertex_normals"),
                  uvs=None if uv is None else np.asarray(uv, np.float64),
                  colors=None if colors is None else _unit_colors(colors))]


# -- glTF / GLB -----------------------------------------------------------------------

_GLB_JSON, _GLB_BIN = 0x4E4F534A, 0x004E4942
_COMPONENTS = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_WRAPS = {10497: "repeat", 33071: "clamp", 33648: "mirror"}
_NEAREST = 9728
_SINGULAR = {"accessors": "accessor", "bufferViews": "bufferView", "buffers": "buffer",
             "meshes": "mesh", "nodes": "node", "materials": "material", "scenes": "scene",
             "textures": "texture", "images": "image", "samplers": "sampler"}
# extensions a file may require that change nothing this reader needs, or that it reads
_UNDERSTOOD = {"KHR_texture_transform", "KHR_mesh_quantization", "KHR_materials_unlit",
               "KHR_materials_emissive_strength", "KHR_materials_ior",
               "KHR_materials_specular", "KHR_texture_basisu"}


def _glb_chunks(path: Path, data: bytes):
    """The (JSON bytes, BIN bytes or None) of a GLB file."""
    if len(data) < 20:
        raise BadInputError(f"truncated GLB: {len(data)} bytes, fewer than a header", path)
    _, version, length = struct.unpack_from("<4sII", data)
    if version != 2:
        raise BadInputError(f"GLB version {version}: only glTF 2.0 is read", path)
    if length > len(data):
        raise BadInputError(f"truncated GLB: the header says {length} bytes, the file has "
                            f"{len(data)}", path)
    chunks, pos = [], 12
    while pos + 8 <= length:
        size, kind = struct.unpack_from("<II", data, pos)
        if pos + 8 + size > length:
            raise BadInputError(f"GLB chunk {len(chunks)} runs past the end of the file", path)
        chunks.append((kind, data[pos + 8:pos + 8 + size]))
        pos += 8 + size
    if not chunks or chunks[0][0] != _GLB_JSON:
        raise BadInputError("the first GLB chunk is not the JSON chunk", path)
    binary = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == _GLB_BIN else None
    return chunks[0][1], binary


def _gltf_json(path: Path, text: bytes) -> dict:
    try:
        doc = json.loads(text.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise BadInputError(f"the glTF JSON is not UTF-8 text (byte {exc.start})", path) from None
    except json.JSONDecodeError as exc:
        raise BadInputError(f"not valid glTF JSON: {exc.msg}", path,
                            f"line {exc.lineno}, column {exc.colno}") from None
    if not isinstance(doc, dict):
        raise BadInputError("the glTF JSON is not an object", path)
    version = str((doc.get("asset") or {}).get("version", "2.0"))
    if not version.startswith("2"):
        raise BadInputError(f"glTF version {version}: only glTF 2.0 is read", path)
    return doc


def _trs_matrix(translation, rotation, scale) -> np.ndarray:
    """glTF's T * R * S, with R from the unit quaternion (x, y, z, w)."""
    x, y, z, w = np.asarray(rotation, np.float64) / np.linalg.norm(rotation)
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3] = r * np.asarray(scale, np.float64)
    m[:3, 3] = translation
    return m


def texture_transform(offset: tuple = (0.0, 0.0), rotation: float = 0.0,
                      scale: tuple = (1.0, 1.0)) -> np.ndarray:
    """KHR_texture_transform's matrix T * R * S (3x3, on image-convention (u, v, 1)), as
    the extension's GLSL writes it (its ``mat3`` constructors are column-major)."""
    c, s = math.cos(rotation), math.sin(rotation)
    t = np.array([[1, 0, offset[0]], [0, 1, offset[1]], [0, 0, 1]], np.float64)
    r = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]], np.float64).T
    sc = np.diag([scale[0], scale[1], 1.0])
    return t @ r @ sc


def _triangles(mode: int, idx: np.ndarray) -> np.ndarray:
    """Triangle list, strip (5) or fan (6) indices as (T, 3) triangles."""
    if mode == 4:
        return idx.reshape(-1, 3)
    k = np.arange(max(len(idx) - 2, 0))
    if mode == 5:   # the glTF spec: {v_i, v_{i+(1+i%2)}, v_{i+(2-i%2)}}
        return np.stack([idx[k], idx[k + 1 + k % 2], idx[k + 2 - k % 2]], axis=1)
    return np.stack([idx[k + 1], idx[k + 2], np.full_like(k, idx[0] if len(idx) else 0)],
                    axis=1)


class _Gltf:
    """One glTF / GLB file: its JSON, its buffers (read on first use) and decoded images,
    each checked as it is used; failures name the file and the object at fault."""

    def __init__(self, path: Path, data: bytes):
        self.path = path
        text, self.binary = _glb_chunks(path, data) if data[:4] == b"glTF" else (data, None)
        self.doc = _gltf_json(path, text)
        self.buffers, self.images, self.materials = {}, {}, {}
        unknown = [e for e in self._list(self.doc, "extensionsRequired", "the file")
                   if e not in _UNDERSTOOD]
        if unknown:
            raise self.bad(f"the file requires {', '.join(map(str, unknown))}, which this "
                           "reader does not support")

    def bad(self, message: str) -> BadInputError:
        return BadInputError(message, self.path)

    # JSON values, checked

    def item(self, kind: str, index, where: str) -> dict:
        items = self.doc.get(kind)
        count = len(items) if isinstance(items, list) else 0
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < count:
            raise self.bad(f"{where}: {_SINGULAR[kind]} {index!r} does not exist (the file has "
                           f"{count})")
        if not isinstance(items[index], dict):
            raise self.bad(f"{_SINGULAR[kind]} {index} is not a JSON object")
        return items[index]

    def uint(self, obj: dict, key: str, where: str, default=None) -> int:
        value = obj.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            what = "is missing" if value is None else f"{value!r} is not a non-negative integer"
            raise self.bad(f"{where}: {key} {what}")
        return value

    def numbers(self, obj: dict, key: str, n: int, default, where: str) -> tuple:
        value = obj.get(key, default)
        ok = (isinstance(value, list) and len(value) == n
              and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                      and math.isfinite(v) for v in value))
        if not ok:
            raise self.bad(f"{where}: {key} {value!r} is not {n} finite numbers")
        return tuple(float(v) for v in value)

    def number(self, obj: dict, key: str, default: float, where: str) -> float:
        value = obj.get(key, default)
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value)):
            raise self.bad(f"{where}: {key} {value!r} is not a finite number")
        return float(value)

    def _list(self, obj: dict, key: str, where: str) -> list:
        value = obj.get(key, [])
        if not isinstance(value, list):
            raise self.bad(f"{where}: {key} is not a list")
        return value

    def _dict(self, obj: dict, key: str, where: str) -> dict:
        value = obj.get(key, {})
        if not isinstance(value, dict):
            raise self.bad(f"{where}: {key} is not a JSON object")
        return value

    # bytes

    def data_uri(self, uri, what: str) -> bytes | None:
        """The bytes of a data: URI; None for a file URI."""
        if not isinstance(uri, str):
            raise self.bad(f"{what}: uri {uri!r} is not a string")
        if not uri.startswith("data:"):
            return None
        head, comma, body = uri.partition(",")
        if not comma:
            raise self.bad(f"{what}: malformed data: URI (no ',')")
        if not head.endswith(";base64"):
            return urllib.parse.unquote_to_bytes(body)
        try:
            return base64.b64decode(body, validate=True)
        except (binascii.Error, ValueError):
            raise self.bad(f"{what}: the data: URI is not valid base64") from None

    def uri_file(self, uri: str, what: str) -> Path:
        """The file a relative URI names, inside the model's folder."""
        if re.match(r"[A-Za-z][A-Za-z0-9+.-]*:", uri):
            raise self.bad(f"{what}: uri {uri[:60]!r} is neither a data: URI nor a relative "
                           "file name")
        file = _inside(self.path, urllib.parse.unquote(uri))
        if file is None:
            raise self.bad(f"{what}: {uri[:60]!r} lies outside the model's folder")
        return file

    def buffer(self, i, where: str) -> bytes:
        if i not in self.buffers:
            buf = self.item("buffers", i, where)
            length = self.uint(buf, "byteLength", f"buffer {i}")
            if "uri" in buf:
                data = self.data_uri(buf["uri"], f"buffer {i}")
                if data is None:
                    data = read_regular(self.uri_file(buf["uri"], f"buffer {i}"),
                                        f"file of buffer {i}")
            elif self.binary is None or i != 0:
                raise self.bad(f"buffer {i} has no uri and is not a GLB's binary chunk")
            else:
                data = self.binary
            if len(data) < length:
                raise self.bad(f"buffer {i} holds {len(data)} bytes, fewer than its "
                               f"byteLength {length}")
            self.buffers[i] = data
        return self.buffers[i]

    def view(self, i, where: str):
        """(bytes, start, length, byteStride or None) of bufferView ``i``."""
        view = self.item("bufferViews", i, where)
        b = self.uint(view, "buffer", f"bufferView {i}")
        data = self.buffer(b, f"bufferView {i}")
        start = self.uint(view, "byteOffset", f"bufferView {i}", 0)
        length = self.uint(view, "byteLength", f"bufferView {i}")
        if start + length > len(data):
            raise self.bad(f"{where}: bufferView {i} reads past the end of buffer {b} "
                           f"(bytes {start}..{start + length} of {len(data)})")
        stride = view.get("byteStride")
        if stride is not None and not 4 <= self.uint(view, "byteStride", f"bufferView {i}") <= 252:
            raise self.bad(f"bufferView {i}: byteStride {stride} is outside 4..252")
        return data, start, length, stride

    def _strided(self, view_index, offset: int, dtype, width: int, count: int,
                 name: str, tight: bool = False) -> np.ndarray:
        """``count`` elements of ``width`` x ``dtype`` from a bufferView, copied."""
        data, start, length, stride = self.view(view_index, name)
        size = dtype.itemsize * width
        stride = size if tight or not stride else stride
        if count == 0:
            return np.zeros((0, width), dtype)
        end = offset + stride * (count - 1) + size if count else offset
        if end > length:
            raise self.bad(f"{name} reads past the end of bufferView {view_index} (needs "
                           f"{end} bytes, it has {length})")
        return np.ndarray((count, width), dtype, buffer=data, offset=start + offset,
                          strides=(stride, dtype.itemsize)).copy()

    def accessor(self, i, where: str, widths=None, integer=False) -> np.ndarray:
        """Accessor ``i`` as (count, width): normalized integers as float64 in [0, 1] or
        [-1, 1]; others in their own type (``integer``: must be unsigned, for indices)."""
        acc = self.item("accessors", i, where)
        name = f"{where}: accessor {i}"
        ctype, kind = acc.get("componentType"), acc.get("type")
        if ctype not in _COMPONENTS or kind not in _WIDTHS:
            raise self.bad(f"{name}: componentType {ctype!r} / type {kind!r} is not a glTF "
                           "accessor type")
        width = _WIDTHS[kind]
        if widths and width not in widths:
            raise self.bad(f"{name} has type {kind}; expected "
                           + " or ".join(k for k, w in _WIDTHS.items() if w in widths))
        if integer and ctype not in (5121, 5123, 5125):
            raise self.bad(f"{name}: indices must be unsigned integers, not componentType "
                           f"{ctype}")
        dtype, count = np.dtype(_COMPONENTS[ctype]), self.uint(acc, "count", name)
        if "bufferView" in acc:
            values = self._strided(acc["bufferView"], self.uint(acc, "byteOffset", name, 0),
                                   dtype, width, count, name)
        else:
            values = np.zeros((count, width), dtype)
        if "sparse" in acc:
            self._apply_sparse(acc["sparse"], values, name)
        if acc.get("normalized") and dtype.kind in "ui":
            scale = float(np.iinfo(dtype).max)
            values = np.maximum(values.astype(np.float64) / scale, -1.0)
        return values

    def _apply_sparse(self, sparse, values: np.ndarray, name: str) -> None:
        where = f"{name} sparse"
        if not isinstance(sparse, dict):
            raise self.bad(f"{where} is not a JSON object")
        n = self.uint(sparse, "count", where)
        indices, subst = self._dict(sparse, "indices", where), self._dict(sparse, "values", where)
        ctype = indices.get("componentType")
        if ctype not in (5121, 5123, 5125):
            raise self.bad(f"{where}: indices componentType {ctype!r} is not unsigned")
        idx = self._strided(self.uint(indices, "bufferView", where),
                            self.uint(indices, "byteOffset", where, 0),
                            np.dtype(_COMPONENTS[ctype]), 1, n, f"{where} indices", True)[:, 0]
        new = self._strided(self.uint(subst, "bufferView", where),
                            self.uint(subst, "byteOffset", where, 0), values.dtype,
                            values.shape[1], n, f"{where} values", True)
        if n and idx.max() >= len(values):
            raise self.bad(f"{where}: index {int(idx.max())} is out of range [0, "
                           f"{len(values)})")
        values[idx.astype(np.int64)] = new

    # materials

    def material(self, i, where: str):
        """(Material, the texCoord set its base-colour texture reads) of material ``i``."""
        if i is None:
            return Material(), 0
        if i not in self.materials:
            self.materials[i] = self._read_material(self.item("materials", i, where), i)
        return self.materials[i]

    def _read_material(self, mat: dict, i: int):
        where = f"material {i}"
        pbr = self._dict(mat, "pbrMetallicRoughness", where)
        alpha_mode = mat.get("alphaMode", "OPAQUE")
        if alpha_mode not in ALPHA_MODES:
            raise self.bad(f"{where}: alphaMode {alpha_mode!r} is not one of "
                           + ", ".join(ALPHA_MODES))
        out = Material(name=str(mat.get("name") or where),
                       base_color=self.numbers(pbr, "baseColorFactor", 4, [1, 1, 1, 1], where),
                       alpha_mode=alpha_mode,
                       alpha_cutoff=self.number(mat, "alphaCutoff", 0.5, where),
                       double_sided=bool(mat.get("doubleSided", False)))
        info = pbr.get("baseColorTexture")
        if info is None:
            return out, 0
        if not isinstance(info, dict):
            raise self.bad(f"{where}: baseColorTexture is not a JSON object")
        texcoord = self.uint(info, "texCoord", where, 0)
        transform = self._dict(info, "extensions", where).get("KHR_texture_transform")
        if transform is not None:
            out.uv_transform, texcoord = self._transform(transform, texcoord, where)
        self._texture(out, self.uint(info, "index", f"{where} baseColorTexture"), where)
        return out, texcoord

    def _transform(self, ext, texcoord: int, where: str):
        where = f"{where} KHR_texture_transform"
        if not isinstance(ext, dict):
            raise self.bad(f"{where} is not a JSON object")
        matrix = texture_transform(self.numbers(ext, "offset", 2, [0, 0], where),
                                   self.number(ext, "rotation", 0.0, where),
                                   self.numbers(ext, "scale", 2, [1, 1], where))
        return matrix, self.uint(ext, "texCoord", where, texcoord)

    def _texture(self, out: Material, t: int, where: str) -> None:
        tex = self.item("textures", t, where)
        if "sampler" in tex:
            self._sampler(out, self.item("samplers", tex["sampler"], f"texture {t}"),
                          tex["sampler"])
        source = tex.get("source")
        if source is None:
            _warn(self.path, f"texture {t} has no PNG / JPEG source (only those are read): "
                             f"{out.name!r} uses its colour factor")
            return
        out.image, out.image_name = self.image(source, f"texture {t}")

    def _sampler(self, out: Material, sampler: dict, s: int) -> None:
        wraps = []
        for key in ("wrapS", "wrapT"):
            value = sampler.get(key, 10497)
            if value not in _WRAPS:
                raise self.bad(f"sampler {s}: {key} {value!r} is not one of "
                               + ", ".join(map(str, _WRAPS)))
            wraps.append(_WRAPS[value])
        out.wrap = tuple(wraps)
        out.filter = "nearest" if sampler.get("magFilter") == _NEAREST else "linear"

    def image(self, i, where: str):
        """(RGBA uint8, name) of image ``i``, decoded once; (None, "") with a warning if
        its file is missing."""
        if i not in self.images:
            self.images[i] = self._read_image(self.item("images", i, where), i)
        return self.images[i]

    def _read_image(self, img: dict, i: int):
        what = f"image {i}"
        name = str(img.get("name") or what)
        if "uri" in img:
            data = self.data_uri(img["uri"], what)
            if data is None:
                file = self.uri_file(img["uri"], what)
                if not os.path.lexists(file):
                    _warn(self.path, f"{what}: {file.name} not found: using the colour factor")
                    return None, ""
                return _rgba(load_image(file)), file.name
        elif "bufferView" in img:
            data, start, length, _ = self.view(img["bufferView"], what)
            data = data[start:start + length]
        else:
            raise self.bad(f"{what} has neither a uri nor a bufferView")
        return self._decode(data, what), name

    def _decode(self, data: bytes, what: str) -> np.ndarray:
        try:
            return _rgba(_to_uint8(_decode(self.path, io.BytesIO(data)), self.path))
        except BadInputError as exc:
            raise BadInputError(exc.detail, self.path, what) from None
        except Exception as exc:  # Pillow raises many types on bad data
            raise BadInputError(f"cannot read image: {type(exc).__name__}: {exc}", self.path,
                                what) from None

    # geometry

    def instances(self) -> list:
        """(mesh index, 4x4 world matrix) for every mesh the default scene places: its
        node trees (matrix or TRS); without scenes the root nodes; without nodes every
        mesh once, untransformed."""
        doc, nodes = self.doc, self._list(self.doc, "nodes", "the file")
        if self._list(doc, "scenes", "the file"):
            scene = self.item("scenes", doc.get("scene", 0), "the default scene")
            roots = self._list(scene, "nodes", f"scene {doc.get('scene', 0)}")
        elif nodes:
            children = {c for n in nodes if isinstance(n, dict)
                        for c in n.get("children", []) if isinstance(c, int)}
            roots = [i for i in range(len(nodes)) if i not in children]
        else:
            return [(m, np.eye(4)) for m in range(len(self._list(doc, "meshes", "the file")))]
        out, seen = [], set()
        stack = [(r, np.eye(4)) for r in reversed(roots)]
        while stack:
            i, parent = stack.pop()
            where = f"node {i}" if i in range(len(nodes)) else "the node hierarchy"
            node = self.item("nodes", i, where)
            if i in seen:
                raise self.bad(f"node {i} is reached twice (a cycle, or a second parent)")
            seen.add(i)
            world = parent @ self._local(node, i)
            if "mesh" in node:
                out.append((node["mesh"], world))
            stack += [(c, world) for c in reversed(self._list(node, "children", where))]
        return out

    def _local(self, node: dict, i: int) -> np.ndarray:
        where = f"node {i}"
        if "matrix" in node:
            return np.array(self.numbers(node, "matrix", 16, None, where)).reshape(4, 4).T
        rotation = self.numbers(node, "rotation", 4, [0, 0, 0, 1], where)
        if not np.linalg.norm(rotation) > 0:
            raise self.bad(f"{where}: rotation is the zero quaternion")
        return _trs_matrix(self.numbers(node, "translation", 3, [0, 0, 0], where), rotation,
                           self.numbers(node, "scale", 3, [1, 1, 1], where))

    def parts(self) -> list:
        parts = []
        for m, matrix in self.instances():
            mesh = self.item("meshes", m, "a node")
            for k, prim in enumerate(self._list(mesh, "primitives", f"mesh {m}")):
                where = f"mesh {m} primitive {k}"
                if not isinstance(prim, dict):
                    raise self.bad(f"{where} is not a JSON object")
                part = self.primitive(prim, where)
                if part is not None:
                    parts.append(self._placed(part, matrix))
        return parts

    @staticmethod
    def _placed(part: _Part, matrix: np.ndarray) -> _Part:
        part.positions, part.normals = _transformed(matrix, part.positions, part.normals)
        if np.linalg.det(matrix[:3, :3]) < 0:   # a mirroring node: the spec flips winding
            part.triangles = part.triangles[:, ::-1]
        return part

    def primitive(self, prim: dict, where: str) -> _Part | None:
        mode = prim.get("mode", 4)
        if mode in (0, 1, 2, 3):
            _warn(self.path, f"{where} draws points or lines (mode {mode}): skipped")
            return None
        if mode not in (4, 5, 6):
            raise self.bad(f"{where}: mode {mode!r} is not a glTF primitive mode")
        attrs = self._dict(prim, "attributes", where)
        if "POSITION" not in attrs:
            raise self.bad(f"{where} has no POSITION attribute")
        positions = self.accessor(attrs["POSITION"], f"{where} POSITION", (3,)).astype(float)
        n = len(positions)
        material, texcoord = self.material(prim.get("material"), where)

        def attribute(key, widths):
            if key not in attrs:
                return None
            values = self.accessor(attrs[key], f"{where} {key}", widths).astype(np.float64)
            if len(values) != n:
                raise self.bad(f"{where}: {key} has {len(values)} values for {n} vertices")
            return values

        uvs = attribute(f"TEXCOORD_{texcoord}", (2,))
        if uvs is not None:
            uvs[:, 1] = 1.0 - uvs[:, 1]        # glTF's v runs down the image
        colors = attribute("COLOR_0", (3, 4))
        if "indices" in prim:
            idx = self.accessor(prim["indices"], f"{where} indices", (1,), True)[:, 0]
            if len(idx) and idx.max() >= n:
                raise self.bad(f"{where}: index {int(idx.max())} is out of range [0, {n})")
        else:
            idx = np.arange(n)
        if mode == 4 and len(idx) % 3:
            raise self.bad(f"{where}: {len(idx)} vertex indices do not make whole triangles")
        return _Part(positions, _triangles(mode, idx.astype(np.int64)), material,
                     normals=attribute("NORMAL", (3,)), uvs=uvs,
                     colors=None if colors is None else _unit_colors(colors))


# -- the cheap check ----------------------------------------------------------------------

def own_texture_note(path: str | os.PathLike) -> str | None:
    """'NAME has its own texture (FILE)' (or '... material colours' / '... vertex
    colours') when the model file carries a surface of its own: an OBJ whose MTL has a
    map_Kd or a non-white Kd, a glTF material with a baseColorTexture or a non-white
    baseColorFactor or a COLOR_0 attribute, a PLY with a TextureFile comment or vertex
    colours. No image is decoded; None for anything else, a bad file included."""
    try:
        path = Path(path)
        check = {".obj": _obj_note, ".gltf": _gltf_note, ".glb": _gltf_note,
                 ".ply": _ply_note}.get(path.suffix.lower())
        found = check(path) if check else None
    except Exception:  # a note, never a failure: the loader reports bad files
        return None
    return f"{path.name} has its own {found}" if found else None


def _texture_note(names) -> str:
    names = list(dict.fromkeys(names))
    return "texture (" + ", ".join(names[:3]) + (", ..." if len(names) > 3 else "") + ")"


def _obj_note(path: Path) -> str | None:
    data = read_regular(path, "model file")      # searched as bytes: no decoded copy
    textures, coloured = [], False
    for line in re.findall(_MTLLIB.pattern.encode(), data):
        for name in line.decode("utf-8", "replace").split():
            file = _referenced(path, name)
            if file is None:
                continue
            for entry in _parse_mtl(read_regular(file).decode("utf-8", "replace")):
                if "map_kd" in entry:
                    textures.append(Path(_map_options(entry["map_kd"])[0].replace("\\", "/")).name)
                kd = _floats(entry.get("kd", ""), 3)
                coloured |= bool(kd) and min(kd) < 1
    if textures:
        return _texture_note(textures)
    if coloured:
        return "material colours"
    first = re.search(rb"(?m)^v[ \t]+(.*)$", data)
    return "vertex colours" if first and len(first.group(1).split()) >= 6 else None


def _gltf_note(path: Path) -> str | None:
    with open_regular(path) as f:    # the JSON only: a GLB's binary chunk is not read
        head = f.read(20)
        if head[:4] == b"glTF":
            text = f.read(struct.unpack_from("<I", head, 12)[0])
        else:
            text = head + f.read()
    doc = json.loads(text.decode("utf-8-sig"))
    images, textures = doc.get("images", []), doc.get("textures", [])
    names, coloured = [], False
    for mat in doc.get("materials", []):
        pbr = mat.get("pbrMetallicRoughness", {})
        if "baseColorTexture" in pbr:
            img = images[textures[pbr["baseColorTexture"]["index"]]["source"]]
            uri = img.get("uri", "")
            names.append(urllib.parse.unquote(uri).rsplit("/", 1)[-1]
                         if uri and not uri.startswith("data:")
                         else img.get("name") or "an embedded image")
        coloured |= list(pbr.get("baseColorFactor", [1, 1, 1, 1])) != [1, 1, 1, 1]
    if names:
        return _texture_note(names)
    if coloured:
        return "material colours"
    prims = [p for m in doc.get("meshes", []) for p in m.get("primitives", [])]
    return "vertex colours" if any("COLOR_0" in p.get("attributes", {}) for p in prims) else None


def _ply_note(path: Path) -> str | None:
    with open_regular(path) as f:
        header = _ply_header(f.read(1 << 16))
    named = _TEXTURE_FILE.search(header)
    if named:
        return _texture_note([named.group(1).decode("utf-8", "replace")])
    vertex = re.search(rb"(?ms)^element[ \t]+vertex\b(.*?)(?=^element|\Z)", header)
    props = re.findall(rb"(?m)^property[ \t]+\S+[ \t]+(\w+)", vertex.group(1) if vertex else b"")
    return "vertex colours" if {b"red", b"green", b"blue"} <= set(props) else None
