"""``wgpu-tex export-cut``: carve's cut as an exact, capped mesh file.

The window and ``render`` cut on the GPU (no mesh is made: see techniques/carve.py). For a
file, the cut is computed exactly on the CPU with manifold3d (a robust mesh boolean:
``trim_by_plane`` once per plane keeps the part where n.p <= d and closes each opening with
its cross-section), and every vertex carries its solid texture coordinate tc = (p -
bbox_min) / max extent of the *uncut* model, the carve shader's, so the exported cap shows
the same marble as the rendered one. Only a closed (2-manifold) mesh can be cut exactly;
others are refused, naming their boundary edge count. Written as Wavefront OBJ, the format
with 3D texture coordinates (``vt u v w``), one flat normal per triangle, atomically.
manifold3d is an optional dependency (``pip install wgpu_tex[cut]``).
"""
from __future__ import annotations

import io
import warnings

import numpy as np

from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.mesh import Mesh

SUFFIXES = (".obj",)


def _manifold3d():
    try:
        import manifold3d
    except ImportError:
        raise BadInputError("export-cut needs manifold3d (an exact mesh cut): "
                            "pip install manifold3d") from None
    return manifold3d


def merged(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """(positions, triangles) with vertices at equal positions merged (split normals or
    uvs leave copies that would make a closed surface look open)."""
    pos, inverse = np.unique(np.asarray(mesh.positions, np.float64), axis=0, return_inverse=True)
    return pos, inverse.reshape(-1)[np.asarray(mesh.triangles, np.int64)]


def oriented_outward(pos: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """``tris`` wound counter-clockwise seen from outside: all flipped when the closed
    surface's signed volume (about the bounding-box centre, for precision) is negative.
    manifold3d takes a negative-volume mesh as given and caps its cut inside out."""
    from wgpu_tex.scene.geometry import signed_volume
    used = pos[np.unique(tris)] if len(tris) else pos
    centre = (used.min(axis=0) + used.max(axis=0)) * 0.5
    if signed_volume(pos - centre, tris) < 0:
        return np.ascontiguousarray(tris[:, [0, 2, 1]])
    return tris


def cut_mesh(mesh: Mesh, cuts) -> tuple[Mesh, np.ndarray]:
    """The part of ``mesh`` where n.p <= d for every (unit) plane in ``cuts``, capped, and
    the solid texture coordinate of each of its vertices (float64 (V, 3), from the uncut
    bounding box). BadInputError for a mesh that is not closed or a cut leaving nothing."""
    from wgpu_tex.scene.geometry import boundary_edge_count, bounding_box
    m3d = _manifold3d()
    pos, tris = merged(mesh)
    open_edges = boundary_edge_count(tris)
    if open_edges:
        raise BadInputError(f"mesh {mesh.name!r} is not closed ({open_edges} boundary edges): "
                            "an exact cut needs a closed mesh")
    tris = oriented_outward(pos, tris)
    try:
        solid = m3d.Manifold(m3d.Mesh64(vert_properties=np.ascontiguousarray(pos),
                                        tri_verts=np.ascontiguousarray(tris, np.uint64)))
    except Exception as exc:   # ManifoldError: not an oriented 2-manifold
        raise BadInputError(f"mesh {mesh.name!r} is not a closed 2-manifold ({exc})") from None
    for nx, ny, nz, d in cuts:
        solid = solid.trim_by_plane((-nx, -ny, -nz), -d)   # keeps the side -n.p >= -d
    if solid.is_empty():
        raise BadInputError("the cut removes the whole model")
    out = solid.to_mesh64()
    p = np.asarray(out.vert_properties, np.float64)[:, :3]
    t = np.asarray(out.tri_verts, np.int64).reshape(-1, 3)
    lo, hi = bounding_box(mesh)
    tc = (p - lo) / float(np.max(hi - lo))
    return Mesh(p, t, name=f"{mesh.name} (cut)"), tc


def obj_text(mesh: Mesh, tc: np.ndarray) -> str:
    """Wavefront OBJ: v, vt u v w (the solid texture coordinate), one vn per face, f."""
    from wgpu_tex.scene.geometry import face_normals
    n = face_normals(mesh.positions, mesh.triangles)
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    buf = io.StringIO()
    buf.write(f"# wgpu-tex export-cut: {mesh.name}; vt = carve's solid texture coordinates\n")
    np.savetxt(buf, mesh.positions, fmt="v %.9g %.9g %.9g")
    np.savetxt(buf, tc, fmt="vt %.9g %.9g %.9g")
    np.savetxt(buf, n, fmt="vn %.7g %.7g %.7g")
    t = mesh.triangles + 1
    k = np.arange(1, len(t) + 1)
    faces = np.column_stack([t[:, 0], t[:, 0], k, t[:, 1], t[:, 1], k, t[:, 2], t[:, 2], k])
    np.savetxt(buf, faces, fmt="f %d/%d/%d %d/%d/%d %d/%d/%d")
    return buf.getvalue()


def export_cut(path, mesh: Mesh, cuts) -> Mesh:
    """Cut ``mesh`` exactly and write it with its solid texture coordinates (.obj)."""
    from wgpu_tex.io.atomic import atomic_path
    cut, tc = cut_mesh(mesh, cuts)
    text = obj_text(cut, tc)
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return cut


def cmd_export_cut(args):
    from wgpu_tex.api import make_object
    from wgpu_tex.apps.options import check_output, say
    check_output(args.output, SUFFIXES, "output mesh")
    with warnings.catch_warnings():          # the open-mesh warning: refused below instead
        warnings.simplefilter("ignore", UserWarning)
        obj = make_object("carve", args.model, cuts=args.cut)
    cut = export_cut(args.output, obj.mesh, obj.params["cuts"])
    say(f"wrote {args.output} ({cut.n_vertices} vertices, {cut.n_triangles} triangles, "
        f"{len(args.cut)} plane{'s' * (len(args.cut) != 1)})")


def add_commands(sub, add_common, add_technique_options):
    from wgpu_tex.apps.options import numbers
    p = sub.add_parser("export-cut", help="write carve's cut model (exact, capped) as a mesh file",
                       description="Cut a closed mesh by planes exactly (manifold3d), cap the "
                                   "openings, and save it with carve's solid texture coordinates "
                                   "(those of the uncut model) as OBJ 'vt u v w'.")
    p.add_argument("-o", "--output", required=True, help="mesh file (.obj)")
    p.add_argument("--model", default=None,
                   help="closed mesh file (default: the built-in torus knot)")
    p.add_argument("--cut", type=numbers(4, "four comma-separated numbers NX,NY,NZ,D"),
                   action="append", required=True, metavar="NX,NY,NZ,D",
                   help="remove the part where n.p > d (repeatable, up to 4; required)")
    p.set_defaults(func=cmd_export_cut)
