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
    non-finite or overflowing coordinates, no triangle of non-zero area."""
    from wgpu_tex.scene.geometry import normalise
    if mesh.n_triangles == 0:
        raise BadInputError("the mesh has no triangles", path)
    bad = (mesh.triangles < 0) | (mesh.triangles >= mesh.n_vertices)
    if bad.any():
        t = int(np.argmax(bad.any(axis=1)))
        raise BadInputError(f"triangle {t} has an index out of range [0, {mesh.n_vertices})",
                            path)
    normalise(mesh, path)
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


def mesh_from_trimesh(obj, where=None, name="mesh", supplied_normals=()) -> Mesh:
    """A Mesh from a ``trimesh.Trimesh`` or ``trimesh.Scene``: a scene's geometry is
    flattened with each node's transform (normals by the inverse transpose). Normals are
    taken only for the geometry names in ``supplied_normals`` (what a file supplied:
    trimesh otherwise computes them); uvs from a texture visual. BadInputError (naming
    ``where``) for point clouds, paths and meshes without faces."""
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
        mesh = mesh_from_trimesh(loaded, path, path.stem, supplied)
    except BadInputError as exc:
        raise BadInputError(f"read as {fmt}: {exc.detail}", path) from None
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
