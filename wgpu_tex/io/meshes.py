"""Mesh files: the course's ``.t`` token format (own vectorised parser/writer) and every
mesh format trimesh reads (.obj .ply .stl .off .glb .gltf ...), through trimesh's public
loaders, all as `Mesh`; in-memory trimesh objects too (:func:`mesh_from_trimesh`). Every
loader failure reads 'FILE: cannot read as FORMAT ...: what failed'."""
from __future__ import annotations

import io
import os
import re
import stat
import struct
import warnings
from itertools import islice
from pathlib import Path

import numpy as np

from wgpu_tex.io.atomic import atomic_path, write_text
from wgpu_tex.errors import BadInputError
from wgpu_tex.io._checks import os_reason as _os_reason, require_file as _require_file, show_token as _show
from wgpu_tex.scene.mesh import Mesh

TRIMESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
LOAD_SUFFIXES = (".t",) + TRIMESH_SUFFIXES
SAVE_SUFFIXES = (".t", ".obj", ".ply", ".stl", ".off")

MAX_TOKEN = 64  # characters: longer than any sensible number
CHUNK = 1 << 16  # tokens converted per numpy call
_TOKEN = re.compile(rb"\S+")
_INT = re.compile(rb"[+-]?[0-9]+")
# an OBJ face referring to vertex (or uv/normal) 0: indices are 1-based, and trimesh would
# silently turn 0 into some other vertex
_OBJ_ZERO_INDEX = re.compile(rb"(?m)^[ \t]*f[ \t][^\n#]*?(?<=[ \t/])[+-]?0+(?=[/ \t\r\n#]|$)")


def _where(data: bytes, token_index: int) -> str:
    """'token N, line L' (both 1-based) for the token at 0-based `token_index`."""
    match = next(islice(_TOKEN.finditer(data), token_index, None), None)
    if match is None:
        return f"token {token_index + 1}, end of file"
    line = data.count(b"\n", 0, match.start()) + 1
    return f"token {token_index + 1}, line {line}"


def _check_text(path: Path, data: bytes) -> None:
    """The .t format is plain ASCII: reject control bytes, non-ASCII and '_' (which the
    number parsers would otherwise silently accept as a digit separator)."""
    raw = np.frombuffer(data, dtype=np.uint8)
    bad = (raw < 9) | ((raw > 13) & (raw < 32)) | (raw > 126) | (raw == ord("_"))
    if bad.any():
        off = int(np.argmax(bad))
        line = data.count(b"\n", 0, off) + 1
        raise BadInputError(f"unexpected byte 0x{raw[off]:02x} in a text file", path,
                            f"byte {off}, line {line}")


def _count(path: Path, data: bytes, tokens: list, i: int, what: str) -> int:
    if len(tokens) <= i:
        raise BadInputError(f"missing {what} count", path, _where(data, i))
    tok = tokens[i]
    if not _INT.fullmatch(tok):
        raise BadInputError(f"{what} count '{_show(tok)}' is not an integer", path,
                            _where(data, i))
    if len(tok) > 19:
        raise BadInputError(f"{what} count {_show(tok)}... is absurdly large", path,
                            _where(data, i))
    value = int(tok)
    if value < 0:
        raise BadInputError(f"{what} count {value} is negative", path, _where(data, i))
    return value


def _convert(tokens: list, dtype) -> np.ndarray:
    """Parse byte tokens to `dtype` chunk by chunk (temporary arrays stay small)."""
    out = np.empty(len(tokens), dtype=dtype)
    for start in range(0, len(tokens), CHUNK):
        out[start:start + CHUNK] = np.array(tokens[start:start + CHUNK], dtype=bytes).astype(
            dtype)
    return out


def _bad_index_token(tokens: list) -> int:
    for k, tok in enumerate(tokens):
        if not _INT.fullmatch(tok) or len(tok) > 18:
            return k
    return 0


def read_t(path) -> Mesh:
    """Read a ``.t`` file: tokens ``T V``, T triangles ``a b c`` (0-based), V vertices
    ``x y z``. Raises BadInputError (file, token and line) on any malformed content."""
    path = Path(path)
    _require_file(path)
    data = path.read_bytes()
    _check_text(path, data)
    tokens = data.split()
    if not tokens:
        raise BadInputError("empty file (expected 'T V' counts)", path)
    n_tri = _count(path, data, tokens, 0, "triangle")
    n_vert = _count(path, data, tokens, 1, "vertex")
    need = 2 + 3 * n_tri + 3 * n_vert  # Python ints: no overflow, nothing allocated yet
    if need > len(tokens):
        raise BadInputError(
            f"counts T={n_tri} V={n_vert} need {need} tokens but the file holds only "
            f"{len(tokens)}", path, _where(data, len(tokens)))
    if need < len(tokens):
        extra = len(tokens) - need
        raise BadInputError(f"{extra} extra token(s) after the {n_vert} vertices", path,
                            _where(data, need))
    longest = max(map(len, tokens))
    if longest > MAX_TOKEN:  # also bounds the fixed-width byte arrays used for parsing
        k = next(k for k, t in enumerate(tokens) if len(t) == longest)
        raise BadInputError(f"token of {longest} characters is too long for a number", path,
                            _where(data, k))
    idx_tokens = tokens[2:2 + 3 * n_tri]
    try:
        tris = _convert(idx_tokens, np.int64)
    except (ValueError, OverflowError):
        k = _bad_index_token(idx_tokens)
        what = "is out of range" if _INT.fullmatch(idx_tokens[k]) else "is not an integer"
        raise BadInputError(f"triangle {k // 3}: index '{_show(idx_tokens[k])}' {what}", path,
                            _where(data, 2 + k)) from None
    bad = (tris < 0) | (tris >= n_vert)
    if bad.any():
        k = int(np.argmax(bad))
        raise BadInputError(f"triangle {k // 3}: index {tris[k]} out of range [0, {n_vert})",
                            path, _where(data, 2 + k))
    coord_tokens = tokens[2 + 3 * n_tri:]
    try:
        pos = _convert(coord_tokens, np.float64)
    except ValueError:
        pos = None
    if pos is None:
        k = next((k for k, t in enumerate(coord_tokens) if not _is_float(t)), 0)
        raise BadInputError(f"vertex {k // 3}: coordinate '{_show(coord_tokens[k])}' is not a "
                            "number", path, _where(data, 2 + 3 * n_tri + k))
    finite = np.isfinite(pos)
    if not finite.all():
        k = int(np.argmin(finite))
        raise BadInputError(f"vertex {k // 3}: coordinate '{_show(coord_tokens[k])}' is not "
                            "finite", path, _where(data, 2 + 3 * n_tri + k))
    return Mesh(pos.reshape(-1, 3), tris.reshape(-1, 3), name=path.stem)


def _is_float(tok: bytes) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return True


def write_t(path, mesh: Mesh) -> None:
    """Write `mesh` as a ``.t`` file (shortest round-trip float representation)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tris = np.asarray(mesh.triangles, dtype=np.int64).reshape(-1, 3)
    pos = np.asarray(mesh.positions, dtype=np.float64).reshape(-1, 3)
    lines = [f"{len(tris)} {len(pos)}"]
    lines += [f"{a} {b} {c}" for a, b, c in tris.tolist()]
    lines += [f"{x!r} {y!r} {z!r}" for x, y, z in pos.tolist()]
    write_text(path, "\n".join(lines) + "\n", encoding="ascii")


def validate_mesh(mesh: Mesh, path) -> Mesh:
    """Refuse what cannot be drawn, naming ``path``: no triangles, indices out of range,
    non-finite or overflowing coordinates, no triangle of non-zero area. The checks are
    those of normalising the mesh for the GPU, so the mesh is prepared here, once
    (:func:`~wgpu_tex.scene.geometry.prepared` keeps the result for drawing it)."""
    from wgpu_tex.scene.geometry import prepared
    if mesh.n_triangles == 0:
        raise BadInputError("the mesh has no triangles", path)
    bad = (mesh.triangles < 0) | (mesh.triangles >= mesh.n_vertices)
    if bad.any():
        t = int(np.argmax(bad.any(axis=1)))
        raise BadInputError(f"triangle {t} has an index out of range [0, {mesh.n_vertices})",
                            path)
    prepared(mesh, path)
    return mesh


def _transformed(matrix, verts, normals):
    """``verts`` (and normals, by the inverse transpose, renormalised) under a 4x4."""
    matrix = np.asarray(matrix, dtype=np.float64)
    if np.array_equal(matrix, np.eye(4)):
        return verts, normals
    with np.errstate(all="ignore"):     # a singular node matrix: normals dropped below
        verts = verts @ matrix[:3, :3].T + matrix[:3, 3]
        if normals is not None:
            normals = normals @ np.linalg.inv(matrix[:3, :3])
            normals /= np.linalg.norm(normals, axis=1, keepdims=True)
            if not np.isfinite(normals).all():
                normals = None
    return verts, normals


def _uvs_of(geom, n_vertices):
    uvs = getattr(getattr(geom, "visual", None), "uv", None)
    return None if uvs is None or np.shape(uvs) != (n_vertices, 2) else np.asarray(uvs)


def _describe(obj) -> str:
    import trimesh
    if isinstance(obj, trimesh.PointCloud):
        return f"a point cloud ({len(obj.vertices)} points)"
    if isinstance(obj, trimesh.Trimesh):
        return f"a mesh with {len(obj.vertices)} vertices and no faces"
    return f"a {type(obj).__name__}"


def mesh_from_trimesh(obj, where=None, name="mesh", supplied_normals=(),
                      copy: bool = True) -> Mesh:
    """A Mesh from a ``trimesh.Trimesh`` or ``trimesh.Scene``: a scene's geometry is
    flattened with each node's transform (normals by the inverse transpose). Normals are
    taken only for the geometry names in ``supplied_normals`` (what a file supplied:
    trimesh otherwise computes them); uvs from a texture visual. BadInputError (naming
    ``where``) for point clouds, paths and meshes without faces. ``copy=False`` (the
    loader, which owns ``obj``): a single untransformed geometry's arrays are used as
    they are, not copied."""
    import trimesh
    if isinstance(obj, trimesh.Trimesh):
        scene = trimesh.Scene()
        scene.add_geometry(obj, geom_name="mesh")
        supplied_normals = {"mesh"} if supplied_normals else ()
    elif isinstance(obj, trimesh.Scene):
        scene = obj
    else:
        raise BadInputError(f"{_describe(obj)}, not a triangle mesh", where)
    parts, skipped = [], []
    for node in scene.graph.nodes_geometry:
        matrix, geom_name = scene.graph[node]
        geom = scene.geometry.get(geom_name)
        if not (isinstance(geom, trimesh.Trimesh) and len(geom.faces)):
            skipped.append(geom)
            continue
        verts = np.asarray(geom.vertices, dtype=np.float64)
        normals = (np.asarray(geom.vertex_normals, dtype=np.float64)
                   if geom_name in supplied_normals else None)
        verts, normals = _transformed(matrix, verts, normals)
        parts.append((verts, np.asarray(geom.faces, dtype=np.int64).reshape(-1, 3), normals,
                      _uvs_of(geom, len(verts))))
    if not parts:
        found = ", ".join(sorted({_describe(g) for g in skipped})) or "no geometry"
        raise BadInputError(f"no triangles to draw: found {found}", where)
    if len(parts) == 1 and not copy:
        verts, faces, normals, uvs = parts[0]
        return Mesh(verts, faces, normals=normals, uvs=uvs, name=name)
    offsets = np.cumsum([0] + [len(p[0]) for p in parts])
    normals = uvs = None
    if all(p[2] is not None for p in parts):
        normals = np.concatenate([p[2] for p in parts])
    if all(p[3] is not None for p in parts):
        uvs = np.concatenate([p[3] for p in parts])
    return Mesh(np.concatenate([p[0] for p in parts]),
                np.concatenate([p[1] + off for p, off in zip(parts, offsets)]),
                normals=normals, uvs=uvs, name=name)


def _check_obj_indices(path: Path, data: bytes) -> None:
    bad = _OBJ_ZERO_INDEX.search(data)
    if bad:
        line = data.count(b"\n", 0, bad.start()) + 1
        raise BadInputError("face index 0 (OBJ indices start at 1)", path, f"line {line}")


def read_regular(path, what="file") -> bytes:
    """The bytes of ``path`` if it is a regular file (opened without blocking, checked on
    the open descriptor: a FIFO or device is never read); BadInputError otherwise."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise BadInputError(f"cannot open the {what}: {_os_reason(exc)}", path) from None
    with os.fdopen(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise BadInputError(f"the {what} is not a regular file", path)
        return f.read()


def _regular_resolver(path: Path):
    """trimesh's resolver for files a model refers to (materials, textures, buffers),
    refusing anything but regular files: a FIFO named by ``mtllib`` or ``map_Kd`` is
    skipped with a warning instead of blocking the read forever."""
    import trimesh

    class RegularFiles(trimesh.resolvers.FilePathResolver):
        def get(self, name):
            for cand in (name.strip(), name.strip().lstrip("/"), os.path.split(name)[-1]):
                try:
                    ref = self.absolute(cand)
                except ValueError:
                    continue
                if os.path.lexists(ref):
                    try:
                        return read_regular(ref, "referenced file")
                    except BadInputError as exc:
                        warnings.warn(f"{path}: skipped {name!r}: {exc}", stacklevel=2)
                        raise FileNotFoundError(name) from None
            raise FileNotFoundError(name)

    return RegularFiles(os.fspath(path))


def _trimesh_type(path: Path) -> str | None:
    from trimesh.exchange.load import mesh_loaders
    ftype = path.suffix.lower().lstrip(".")
    return ftype if ftype in mesh_loaders else None


def _failure(exc: BaseException, fmt: str) -> str:
    """What failed, in words: trimesh's own exceptions often name an internal detail."""
    if isinstance(exc, ImportError):      # e.g. charset detection of undecodable text
        return f"the bytes are not {fmt} data trimesh can decode"
    if isinstance(exc, (IndexError, KeyError, struct.error, EOFError)):
        return f"the {fmt} data is truncated or malformed ({type(exc).__name__}: {exc})"
    return f"{type(exc).__name__}: {exc}"


# -- PLY face layouts trimesh does not make triangles of --------------------------------
_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2",
              "int16": "i2", "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4",
              "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4", "double": "f8",
              "float64": "f8"}
_INDEX_NAMES = ("vertex_indices", "vertex_index")
_STRIP_ELEMENTS = ("tristrips", "tristrip", "triangle_strips", "strips")


def _ply_kwargs(path: Path, data: bytes, loader, resolver) -> dict:
    """trimesh's PLY reader, then what it leaves out: triangle strips (``element
    tristrips`` with a ``vertex_indices`` list, -1 restarting a strip) decoded into
    triangles, polygons of five or more corners fanned into triangles, and binary lists of
    differing lengths (a mix of triangles and quads, several strips), which trimesh's
    binary reader refuses, read row by row here."""
    from trimesh.exchange.ply import _elements_to_kwargs
    try:
        kw = loader(file_obj=io.BytesIO(data), file_type="ply", resolver=resolver,
                    metadata={}, fix_texture=False)
    except ValueError as exc:
        if "unexpected length" not in str(exc):
            raise
        elements = _ply_binary_lists(path, data)
        if elements is None:
            raise
        kw = _elements_to_kwargs(elements, fix_texture=False, image=None)
    elements = kw.get("metadata", {}).get("_ply_raw") or {}
    faces = kw.get("faces")
    if faces is None or not len(faces):
        strips = next((name for name in elements if name.lower() in _STRIP_ELEMENTS), None)
        if strips is not None:
            kw["faces"] = _strip_triangles(path, strips, _list_rows(elements[strips]),
                                           len(kw.get("vertices", ())))
            kw.pop("face_colors", None)
    elif np.ndim(faces) == 2 and np.shape(faces)[1] > 4:
        kw["faces"] = _fan(np.asarray(faces, np.int64))
        kw.pop("face_colors", None)
    return kw


def _fan(polys: np.ndarray) -> np.ndarray:
    """(F, k) polygons as (F (k - 2), 3) triangles (p0, pi, pi+1), polygon by polygon."""
    k = polys.shape[1]
    i = np.arange(1, k - 1)
    return np.stack([np.broadcast_to(polys[:, :1], (len(polys), k - 2)), polys[:, i],
                     polys[:, i + 1]], axis=2).reshape(-1, 3)


def _list_rows(element) -> list:
    """The rows of an element's vertex index list, as 1-D int64 arrays."""
    d = element.get("data")
    if isinstance(d, dict):
        rows = next((d[n] for n in _INDEX_NAMES if n in d), None)
    elif isinstance(d, np.ndarray) and d.dtype.names:
        name = next((n for n in _INDEX_NAMES if n in d.dtype.names), d.dtype.names[0])
        rows = d[name]["f1"] if d[name].dtype.names else d[name]
    else:
        rows = None
    if rows is None:
        return []
    if isinstance(rows, np.ndarray) and rows.dtype != object:
        return list(np.asarray(rows, np.int64).reshape(len(rows), -1))
    return [np.asarray(r, np.int64).reshape(-1) for r in rows]


def _strip_triangles(path: Path, element: str, rows: list, n_vertices: int) -> np.ndarray:
    """Triangles of triangle strips: each row a strip, -1 restarting it; triangle i of a
    strip is (s[i], s[i+1], s[i+2]), its odd ones wound back (s[i+1], s[i], s[i+2]);
    degenerate triangles (a repeated index: strips' joins) dropped. BadInputError naming
    ``path``, the element row and the index for an index other than -1 out of range."""
    for r, row in enumerate(rows):
        bad = (row < -1) | (row >= n_vertices)
        if bad.any():
            j = int(np.argmax(bad))
            raise BadInputError(f"{element} {r}: index {row[j]} (entry {j}) out of range "
                                f"[0, {n_vertices}) (-1 restarts a strip)", path)
    if not rows:
        return np.zeros((0, 3), np.int64)
    # rows joined with -1 between them: one restart-separated sequence
    x = np.concatenate([np.append(row, -1) for row in rows])
    n = len(x)
    if n < 3:
        return np.zeros((0, 3), np.int64)
    pos = np.arange(n)
    start = np.maximum.accumulate(np.where(x < 0, pos, -1)) + 1    # first of each strip
    i = pos[:-2]
    ok = (x[:-2] >= 0) & (x[1:-1] >= 0) & (x[2:] >= 0)
    odd = ((i - start[:-2]) % 2).astype(bool)
    a = np.where(odd, x[1:-1], x[:-2])
    b = np.where(odd, x[:-2], x[1:-1])
    tris = np.stack([a, b, x[2:]], axis=1)[ok]
    keep = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
    return tris[keep]


def _ply_binary_lists(path: Path, data: bytes):
    """The elements of a binary PLY (trimesh's structure: ``{name: {"length", "data"}}``,
    scalar rows as a structured array, list properties as a dict of per-row arrays),
    read row by row where lists differ in length; None for what this does not handle
    (ASCII, no header end). BadInputError naming ``path`` and the element for a file
    shorter than its header says."""
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        return None
    nl = data.find(b"\n", end)
    body = nl + 1 if nl >= 0 else len(data)
    head = data[:end].decode("ascii", "replace").splitlines()
    fmt = next((ln.split()[1] for ln in head if ln.startswith("format ")), "")
    if fmt not in ("binary_little_endian", "binary_big_endian"):
        return None
    order = "<" if fmt == "binary_little_endian" else ">"
    elements = {}
    for ln in head:
        w = ln.split()
        if not w:
            continue
        if w[0] == "element" and len(w) >= 3:
            elements[w[1]] = {"length": int(w[2]), "properties": {}, "props": []}
        elif w[0] == "property" and elements:
            el = next(reversed(elements.values()))
            try:
                if w[1] == "list":
                    el["props"].append((w[4], np.dtype(order + _PLY_TYPES[w[2]]),
                                        np.dtype(order + _PLY_TYPES[w[3]])))
                else:
                    el["props"].append((w[2], np.dtype(order + _PLY_TYPES[w[1]]), None))
            except (KeyError, IndexError):
                return None
    off = body
    for name, el in elements.items():
        props, count = el.pop("props"), el["length"]
        if all(item is None for _, _, item in props):
            dtype = np.dtype([(p, t) for p, t, _ in props])
            if off + count * dtype.itemsize > len(data):
                raise BadInputError(f"element {name!r}: the file ends before its {count} rows",
                                    path)
            el["data"] = np.frombuffer(data, dtype, count, off)
            off += count * dtype.itemsize
            continue
        cols = {p: [] for p, _, _ in props}
        for r in range(count):
            for p, t, item in props:
                try:
                    if item is None:
                        cols[p].append(np.frombuffer(data, t, 1, off)[0])
                        off += t.itemsize
                    else:
                        k = int(np.frombuffer(data, t, 1, off)[0])
                        if k < 0:
                            raise BadInputError(f"element {name!r} row {r}: list length {k} "
                                                "is negative", path)
                        cols[p].append(np.frombuffer(data, item, k, off + t.itemsize))
                        off += t.itemsize + k * item.itemsize
                except ValueError:
                    raise BadInputError(f"element {name!r} row {r}: the file ends inside "
                                        f"property {p!r}", path) from None
        el["data"] = {p: (np.array(v) if all(t2 is None for q, _, t2 in props if q == p)
                          else _object_rows(v)) for p, v in cols.items()}
    return elements


def _object_rows(rows: list) -> np.ndarray:
    out = np.empty(len(rows), dtype=object)
    for k, row in enumerate(rows):
        out[k] = row.astype(row.dtype.newbyteorder("=")) if row.dtype.byteorder == ">" else row
    return out


def _load_trimesh(path: Path) -> Mesh:
    import trimesh
    from trimesh.exchange.load import mesh_loaders

    ftype = _trimesh_type(path)
    fmt = ftype.upper()
    data = read_regular(path, "mesh file")
    if not data:
        raise BadInputError(f"cannot read as {fmt}: the file is empty (no triangles)", path)
    if ftype == "obj":
        _check_obj_indices(path, data)
    # keep the file's vertex order: trimesh otherwise splits/drops vertices around uvs
    opts = {"obj": {"maintain_order": True}, "ply": {"fix_texture": False}}.get(ftype, {})
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)   # numpy, inside trimesh
            if ftype == "ply":
                kw = _ply_kwargs(path, data, mesh_loaders[ftype], _regular_resolver(path))
            else:
                kw = mesh_loaders[ftype](file_obj=io.BytesIO(data), file_type=ftype,
                                         resolver=_regular_resolver(path), metadata={}, **opts)
            if not isinstance(kw, dict):
                raise ValueError(f"unexpected {type(kw).__name__} from the {fmt} reader")
            parts = kw["geometry"] if isinstance(kw.get("geometry"), dict) else {"mesh": kw}
            supplied = set()
            for name, g in parts.items():
                if isinstance(g, dict):
                    g["process"] = False    # keep the file's vertices as they are
                    if g.get("vertex_normals") is not None:
                        supplied.add(name)
            loaded = trimesh.load(kw, force="scene")
            if supplied and "geometry" not in kw:
                supplied = set(loaded.geometry)
    except BadInputError:
        raise
    except Exception as exc:  # trimesh raises many unrelated types on bad files
        raise BadInputError(f"cannot read as {fmt} (the format its suffix names): "
                            f"{_failure(exc, fmt)}", path) from None
    try:
        mesh = mesh_from_trimesh(loaded, path, path.stem, supplied, copy=False)
    except BadInputError as exc:
        raise BadInputError(f"read as {fmt}: {exc.detail}", path) from None
    # the file's bytes and trimesh's own arrays go before the mesh is prepared (its peak)
    data = kw = parts = loaded = g = None   # noqa: F841
    return validate_mesh(mesh, path)


def load_mesh(path) -> Mesh:
    """Load a mesh by suffix (.t, or any mesh format trimesh reads: .obj .ply .stl .off
    .glb .gltf ...; scenes flattened with their node transforms); Mesh.name is the file
    stem. Only regular files are read, the model's and any it refers to."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix != ".t" and _trimesh_type(path) is None:
        from trimesh.exchange.load import mesh_loaders
        others = sorted(set("." + k for k in mesh_loaders) - set(LOAD_SUFFIXES) - {".stl_ascii"})
        raise BadInputError(f"unknown mesh suffix {path.suffix!r}; supported: "
                            + " ".join(LOAD_SUFFIXES + tuple(others)), path)
    _require_file(path)
    if suffix == ".t":
        return validate_mesh(read_t(path), path)
    return _load_trimesh(path)


def save_mesh(path, mesh: Mesh) -> None:
    """Save by suffix: .t via write_t; .ply .obj .stl .off via trimesh (vertex order kept,
    normals and uvs included when present)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SAVE_SUFFIXES:
        raise BadInputError(f"cannot save mesh as {path.suffix!r}; supported: "
                            + " ".join(SAVE_SUFFIXES), path)
    if suffix == ".t":
        write_t(path, mesh)
        return
    import trimesh

    kwargs = {}
    if mesh.normals is not None:
        kwargs["vertex_normals"] = mesh.normals
    if mesh.uvs is not None:
        kwargs["visual"] = trimesh.visual.TextureVisuals(uv=mesh.uvs)
    tm = trimesh.Trimesh(mesh.positions, mesh.triangles, process=False, **kwargs)
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".obj":  # own write: trimesh would reference a material file it never writes
        text = trimesh.exchange.obj.export_obj(
            tm, include_normals=mesh.normals is not None, include_texture=mesh.uvs is not None,
            write_texture=False, digits=12)
        lines = [ln for ln in text.splitlines() if not ln.startswith(("mtllib ", "usemtl "))]
        write_text(path, "\n".join(lines) + "\n", encoding="ascii")
        return
    with atomic_path(path) as tmp:
        tm.export(os.fspath(tmp), file_type=suffix.lstrip("."))
