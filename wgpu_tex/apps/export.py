"""Exporting generated geometry: ``generate_torus`` runs the torus compute shader and reads
its buffers back as a :class:`Mesh`; the ``wgpu-tex export-torus`` command saves it.

In files (.ply, .obj) the texture coordinate follows those formats' convention, v = 0 at
the image's bottom row: v_file = V - v, where v (0 = top row, as the renderer samples) is
what the shader wrote and V the tile count around the ring. Positions, normals and
triangles are the shader's output unchanged.
"""
from __future__ import annotations

import numpy as np

from wgpu_tex.apps.options import say
from wgpu_tex.scene.mesh import Mesh


def generate_torus(params: dict | None = None, renderer=None) -> Mesh:
    """The torus the compute shader makes for ``params`` (radii, segments, tiles as in
    SceneObject.params), read back from the GPU. uvs as the renderer uses them (v = 0 is
    the texture's top row)."""
    from wgpu_tex.gpu.renderer import default_renderer
    from wgpu_tex.scene import SceneObject
    r = renderer or default_renderer()
    st = r.generate_geometry(SceneObject("torus", params=dict(params or {})))
    f32 = np.float32
    return Mesh(positions=r.read_buffer(st.buffers["position"], f32).reshape(-1, 3),
                triangles=r.read_buffer(st.buffers["index"], np.uint32).reshape(-1, 3),
                normals=r.read_buffer(st.buffers["normal"], f32).reshape(-1, 3),
                uvs=r.read_buffer(st.buffers["uv"], f32).reshape(-1, 2),
                name="torus")


def file_uvs(mesh: Mesh, tiles_v: float) -> np.ndarray:
    """uvs in the file convention (v = 0 at the bottom row): (u, tiles_v - v)."""
    uv = mesh.uvs.astype(np.float64)
    return np.stack([uv[:, 0], tiles_v - uv[:, 1]], axis=1).astype(np.float32)


MESH_SUFFIXES = (".ply", ".obj", ".stl", ".off")


def export_torus(path, params: dict | None = None, renderer=None) -> Mesh:
    """Generate the torus on the GPU and save it (.ply, .obj, .stl, .off) with normals and
    uvs, atomically: written to a temporary file with the same suffix, then renamed."""
    from wgpu_tex.io import save_mesh
    from wgpu_tex.io.atomic import atomic_path
    from wgpu_tex.techniques import torus
    params = dict(params or {})
    mesh = generate_torus(params, renderer)
    out = Mesh(mesh.positions, mesh.triangles, normals=mesh.normals,
               uvs=file_uvs(mesh, torus.tiles(params)[1]), name="torus")
    with atomic_path(path) as tmp:
        save_mesh(tmp, out)
    return out


def cmd_export_torus(args):
    from wgpu_tex.api import make_object
    from wgpu_tex.apps.options import check_output
    check_output(args.output, MESH_SUFFIXES, "output mesh")
    obj = make_object("torus", texture=args.texture, radii=args.radii,
                      segments=args.segments, tiles=args.tiles)
    mesh = export_torus(args.output, obj.params)
    tu, tv = obj.params["tiles"]
    say(f"wrote {args.output} ({mesh.n_vertices} vertices, {mesh.n_triangles} triangles, "
          f"tiles {tu:g},{tv:g})")


def add_commands(sub, add_common, add_technique_options):
    p = sub.add_parser("export-torus", help="write the compute-generated torus as a mesh file",
                       description="Run the torus compute shader and save its geometry "
                                   "(positions, normals, uvs; v = 0 at the image bottom).")
    p.add_argument("-o", "--output", required=True, help="mesh file (.ply, .obj, .stl, .off)")
    p.add_argument("--radii", default=None, metavar="R,r", help="major and minor radius (default 1,0.4)")
    p.add_argument("--segments", default=None, metavar="N,M",
                   help="segments around the tube and around the ring (default 48,96)")
    p.add_argument("--tiles", default=None, metavar="U,V",
                   help="texture repeats around the tube and the ring (default: keeps the "
                        "aspect ratio of --texture, or of the built-in brick)")
    p.add_argument("--texture", default=None,
                   help="only chooses the default --tiles from this image's aspect ratio")
    p.set_defaults(func=cmd_export_torus)
