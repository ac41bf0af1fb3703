"""Numerical stress cases: each is a pure function that builds an adversarial input, runs it
(on the CPU, or through a :class:`~wgpu_tex.gpu.renderer.Renderer`) and returns a
:class:`CaseResult` with the worst error measured against float64, plus whether every
output was finite and every texture sample stayed inside the texture's domain.

``tests/test_stress.py`` asserts the bounds (and drives the parametric functions with
hypothesis); ``bench/stress.py`` prints the same cases as a table. No ``wgpu-tex`` command
runs them, so they live here beside the benchmark scripts, not in the wheel. Textures are built without
mipmaps (the float64 references sample level 0). GPU images are read back
from an ``rgba32float`` target (``Renderer.render(scene, FLOAT_FORMAT)``): the shaders'
unclamped output, so a NaN or Inf is seen as such, not hidden by the 8-bit conversion.

Ground truth per technique:
- carve: ``tc = (p - lo) / max extent`` in float64 against the float32 arithmetic the GPU
  does (``positions_rel * box_scale + box_offset``), and pixel colours against a float64
  ray cast of the same triangles sampling a ramp volume (colour = texture coordinate);
- mirror: the float64 lookup of ``techniques.mirror`` with a bilinear level-0 sample of a
  map whose disk is green (G = 1) and whose outside is magenta, so a tap from outside the
  disk shows as G < 1;
- torus: the compute shader's vertices against ``geometry.torus_grid`` and the implicit
  surface;
- textures and camera: the same ray casts under extreme sizes, zooms and fields of view;
  sizes over the device's limits must raise :class:`BadInputError` naming the limit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from wgpu_tex.scene.camera import look_at, pixel_ndc, rotation_matrix
from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.geometry import bounding_box, prepare_mesh, torus_grid, torus_implicit_error
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.truth.metrics import erode
from wgpu_tex.truth.reference import sample_texture
from wgpu_tex.scene.textures import Texture, Texture2D, Texture3D

BG = (1.0, 0.0, 1.0)          # carve/torus background: no ramp colour reaches it
BG_MIRROR = (0.0, 0.0, 0.0)   # mirror background: the map's disk is never black
F32_DOMAIN_SLACK = 2.0 ** -22  # float32 rounding a texture coordinate may carry past 0 / 1


@dataclass
class CaseResult:
    """One measured case. ``error`` is the worst error (``unit`` says of what), ``bound``
    what the tests require; ``mismatched`` counts pixels whose coverage differs from the
    reference away from silhouettes."""

    group: str
    name: str
    error: float
    bound: float
    unit: str
    finite: bool = True
    in_domain: bool = True
    mismatched: int = 0
    note: str = ""

    @property
    def ok(self) -> bool:
        return (self.finite and self.in_domain and self.mismatched == 0
                and self.error <= self.bound)


@dataclass
class Case:
    group: str
    name: str
    run: Callable            # run(renderer) -> CaseResult (renderer None for CPU cases)
    gpu: bool = True


# ----------------------------------------------------------------------------- inputs

def ramp_volume(n: int = 32) -> np.ndarray:
    """uint8 (n, n, n, 3): R grows with x, G with y, B with z, linearly (texel i = 8 i for
    n = 32), so a trilinear sample's colour is an affine function of tc inside the box."""
    step = 248 // (n - 1) if n > 1 else 0
    i = (np.arange(n) * step).astype(np.uint8)
    vol = np.empty((n, n, n, 3), np.uint8)
    vol[..., 0] = i[None, None, :]
    vol[..., 1] = i[None, :, None]
    vol[..., 2] = i[:, None, None]
    return vol


def disk_map(width: int = 64, height: int | None = None) -> np.ndarray:
    """uint8 (H, W, 3) sphere map: inside the disk R and B ramp with x and y and G = 255;
    texels whose centre lies outside the disk are magenta (G = 0)."""
    h = height or width
    x = (np.arange(width) + 0.5) / width * 2 - 1
    y = (np.arange(h) + 0.5) / h * 2 - 1
    X, Y = np.meshgrid(x, y)
    img = np.empty((h, width, 3), np.uint8)
    img[..., 0] = np.round((X + 1) * 0.5 * 250).astype(np.uint8)
    img[..., 1] = 255
    img[..., 2] = np.round((Y + 1) * 0.5 * 250).astype(np.uint8)
    img[X * X + Y * Y > 1.0] = (255, 0, 255)
    return img


def box_mesh(half=(1.0, 1.0, 1.0), center=(0.0, 0.0, 0.0)) -> Mesh:
    """Closed box, CCW outside; a zero half-extent makes it flat (faces coincide)."""
    h = np.asarray(half, dtype=np.float64)
    v = np.array([[x, y, z] for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)], float)
    v = v * h + np.asarray(center, dtype=np.float64)
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    tris = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return Mesh(v, np.array(tris), name="box")


def quad_mesh(normal=None) -> Mesh:
    """The square [-1, 1]^2 at z = 0 facing +z; with ``normal`` every vertex has it."""
    pos = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    n = None if normal is None else np.tile(np.asarray(normal, dtype=np.float64), (4, 1))
    return Mesh(pos, tris, normals=n, name="quad")


def knot_mesh() -> Mesh:
    """A small torus knot scaled into the unit box [0, 1]^3 (asymmetric, self-occluding)."""
    from wgpu_tex.scene.procedural import torus_knot_mesh
    pos, tri = torus_knot_mesh(segments=96, sides=8)
    lo, hi = pos.min(0), pos.max(0)
    return Mesh((pos - lo) / np.max(hi - lo), tri, name="knot")


def placed(mesh: Mesh, translation: float, extent: float) -> Mesh:
    """``mesh`` (in the unit box) scaled to ``extent`` and moved to distance ~``translation``
    along a fixed oblique direction, in float64."""
    direction = np.array([1.0, -0.5, 0.25]) / np.linalg.norm([1.0, -0.5, 0.25])
    return Mesh(mesh.positions * extent + translation * direction, mesh.triangles,
                normals=mesh.normals, name=mesh.name)


# ----------------------------------------------------------------------------- helpers

def _scene(objects, size=48, projection="ortho", zoom=1.0, fovy=40.0, background=BG):
    from wgpu_tex.api import make_scene
    return make_scene(objects, size=size, projection=projection, zoom=zoom, fovy=fovy,
                      light=False, background=background, msaa=1)


def _render(renderer, scene) -> np.ndarray:
    from wgpu_tex.gpu.renderer import FLOAT_FORMAT
    return renderer.render(scene, FLOAT_FORMAT)


def _covered(img, background) -> np.ndarray:
    return np.abs(img[..., :3] - np.asarray(background, np.float32)).max(-1) > 1e-6


def raycast(tri_pos: np.ndarray, o: np.ndarray, d: np.ndarray):
    """Nearest hit of rays o + t d (N, 3) with triangles (T, 3, 3), float64 Moller-Trumbore
    (edges inclusive, degenerate triangles never hit): (t (N,), hit (N,))."""
    a, e1, e2 = tri_pos[:, 0], tri_pos[:, 1] - tri_pos[:, 0], tri_pos[:, 2] - tri_pos[:, 0]
    pvec = np.cross(d[:, None], e2[None])
    det = np.einsum("ntk,tk->nt", pvec, e1)
    scale = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    ok = np.abs(det) > 1e-12 * scale[None]
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tvec = o[:, None] - a[None]
    u = np.einsum("ntk,ntk->nt", tvec, pvec) * inv
    qvec = np.cross(tvec, e1[None])
    v = np.einsum("nk,ntk->nt", d, qvec) * inv
    t = np.einsum("tk,ntk->nt", e2, qvec) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    t = np.where(hit, t, np.inf).min(axis=1)
    return t, np.isfinite(t)


def object_rays(cam, size, rotation):
    """Pixel-centre rays of ``cam`` in the object's (re-centred) frame: (o, d) (H*W, 3)."""
    w, h = size
    o, d = cam.ray(*pixel_ndc(w, h))
    R = rotation_matrix(*rotation)
    return (o @ R).reshape(-1, 3), (d @ R).reshape(-1, 3)   # R^T applied to row vectors


def _coverage_mismatch(gpu_hit, ref_hit) -> int:
    """Pixels covered in one image and not the other, away from the reference's silhouette."""
    solid = erode(ref_hit, 1) | erode(~ref_hit, 1)
    return int(((gpu_hit != ref_hit) & solid).sum())


# ----------------------------------------------------------------------------- carve

def carve_tc_error(mesh: Mesh, name: str = "", bound: float = 1e-5) -> CaseResult:
    """CPU: the float32 texture coordinates the GPU computes against float64
    ``(p - lo) / max extent`` over the referenced vertices (the box is [0, 1]^3, so the
    error is a fraction of the box)."""
    prep = prepare_mesh(mesh)
    f = np.float32
    tc32 = prep.positions_rel.astype(f) * f(prep.box_scale) + prep.box_offset.astype(f)
    lo, hi = bounding_box(mesh)
    ext = float(np.max(hi - lo))
    tc64 = (mesh.positions - lo) / (ext if ext > 0 else 1.0)
    used = np.zeros(mesh.n_vertices, bool)
    used[mesh.triangles.ravel()] = True
    err = float(np.abs(tc32[used].astype(np.float64) - tc64[used]).max())
    t = tc32[used]
    excess = float(max(0.0, -t.min(), t.max() - 1.0))
    return CaseResult("carve", name or f"tc {mesh.name}", err, bound, "tc (box = 1)",
                      finite=bool(np.isfinite(tc32).all()),
                      in_domain=excess <= F32_DOMAIN_SLACK,
                      note=f"max past [0,1]: {excess:.1e}")


def carve_image_error(renderer, mesh: Mesh, name: str, *, rotation=(20.0, -30.0, 0.0),
                      size=48, projection="ortho", zoom=1.0, fovy=40.0, volume=None,
                      bound: float = 2.0 / 255) -> CaseResult:
    """GPU: render ``mesh`` carved from a ramp volume (light off) into a float target and
    compare every pixel both cover with a float64 ray cast of the same triangles sampling
    the volume at the exact ``(p - lo) / max extent`` (colour units, 1 = the full ramp)."""
    from wgpu_tex.api import make_object
    tex = volume if volume is not None else Texture3D(ramp_volume(), wrap="clamp", mipmaps=False)
    obj = make_object("carve", mesh, tex, rotate=rotation)
    w, h = (size, size) if np.isscalar(size) else size
    img = _render(renderer, _scene([obj], (w, h), projection, zoom, fovy))
    cam = renderer.last_camera
    lo, hi = bounding_box(mesh)
    center = (lo + hi) * 0.5
    ext = float(np.max(hi - lo)) or 1.0
    o, d = object_rays(cam, (w, h), rotation)
    t, hit = raycast(mesh.positions[mesh.triangles] - center, o, d)
    p = o + np.where(hit, t, 0.0)[:, None] * d
    tc = (p + center - lo) / ext
    want = np.where(hit[:, None], sample_texture(tex, tc), np.asarray(BG)).reshape(h, w, 3)
    ref_hit = hit.reshape(h, w)
    gpu_hit = _covered(img, BG)
    both = ref_hit & gpu_hit
    err = float(np.abs(img[..., :3][both] - want[both]).max()) if both.any() else 0.0
    tc_case = carve_tc_error(mesh)
    return CaseResult("carve", name, err, bound, "colour (ramp = tc)",
                      finite=bool(np.isfinite(img).all()), in_domain=tc_case.in_domain,
                      mismatched=_coverage_mismatch(gpu_hit, ref_hit),
                      note=f"{int(both.sum())} px compared; tc err {tc_case.error:.1e}")


def carve_invariance(renderer, translation: float, extent: float, rotation=(15.0, 40.0, 5.0),
                     size=48, bound: float = 2.0 / 255) -> CaseResult:
    """GPU: the carved knot moved to ``translation`` and scaled to ``extent`` renders like
    the knot in the unit box at the origin (max colour difference where both cover)."""
    from wgpu_tex.api import make_object
    tex = Texture3D(ramp_volume(), wrap="clamp", mipmaps=False)
    base = knot_mesh()
    imgs = [_render(renderer, _scene([make_object("carve", m, tex, rotate=rotation)], size))
            for m in (base, placed(base, translation, extent))]
    hits = [_covered(i, BG) for i in imgs]
    both = hits[0] & hits[1]
    err = float(np.abs(imgs[0][..., :3][both] - imgs[1][..., :3][both]).max())
    return CaseResult("carve", f"invariance T={translation:g} E={extent:g}", err, bound,
                      "colour vs unit box", finite=all(np.isfinite(i).all() for i in imgs),
                      mismatched=_coverage_mismatch(hits[1], hits[0]),
                      note=f"{int(both.sum())} px; coverage differs on "
                           f"{int((hits[0] != hits[1]).sum())} px")


def adversarial_meshes() -> dict[str, tuple[Mesh, tuple]]:
    """Small meshes that break naive code, with a rotation that shows them."""
    cube = box_mesh()
    tri = Mesh([[0, 0, 0], [1, 0, 0], [0.2, 0.9, 0.3]], [[0, 1, 2]], name="triangle")
    # a zero-area triangle (collinear) and a point triangle share vertices with the cube
    extra = np.vstack([cube.positions, [[0.0, 0.0, 5.0], [3.0, 3.0, 3.0]]])
    degenerate = Mesh(extra, np.vstack([cube.triangles, [[0, 7, 7], [8, 8, 8], [0, 1, 0]]]),
                      name="zero-area")
    # the unreferenced vertices above (z = 5, (3,3,3)) must not enlarge the box
    unref = Mesh(extra, cube.triangles, name="unreferenced")
    dup = Mesh(cube.positions, np.vstack([cube.triangles, cube.triangles, cube.triangles[:3]]),
               name="duplicates")
    inverted = Mesh(cube.positions, cube.triangles[:, [0, 2, 1]], name="inverted")
    flat_z = box_mesh((1.0, 0.5, 0.0), (2.0, 3.0, 4.0))
    flat_x = box_mesh((0.0, 1.0, 0.7), (-1.0, 0.0, 1e3))
    sheet = Mesh(quad_mesh().positions, np.vstack([quad_mesh().triangles,
                                                   quad_mesh().triangles[:, ::-1]]),
                 name="two-sided sheet")
    return {"single triangle": (tri, (10.0, 20.0, 0.0)),
            "zero-area + point triangles": (degenerate, (20.0, -30.0, 0.0)),
            "unreferenced far vertices": (unref, (20.0, -30.0, 0.0)),
            "duplicate triangles": (dup, (20.0, -30.0, 0.0)),
            "inverted winding": (inverted, (20.0, -30.0, 0.0)),
            "flat (z extent 0)": (flat_z, (0.0, 0.0, 0.0)),
            "flat (x extent 0), rotated": (flat_x, (0.0, 60.0, 10.0)),
            "two-sided sheet (normals cancel)": (sheet, (0.0, 0.0, 0.0))}


def carve_same_image(renderer, a: Mesh, b: Mesh, name: str, rotation=(20.0, -30.0, 0.0)
                     ) -> CaseResult:
    """GPU: two meshes that must carve identically (winding, unreferenced vertices)."""
    from wgpu_tex.api import make_object
    tex = Texture3D(ramp_volume(), wrap="clamp", mipmaps=False)
    imgs = [_render(renderer, _scene([make_object("carve", m, tex, rotate=rotation)]))
            for m in (a, b)]
    err = float(np.abs(imgs[0] - imgs[1]).max())
    return CaseResult("carve", name, err, 0.0, "colour vs reference mesh",
                      finite=all(np.isfinite(i).all() for i in imgs))


# ----------------------------------------------------------------------------- mirror

def mirror_constant_normal(renderer, normal, name: str, lookup="reflect", projection="ortho",
                           env=None, bound: float = 1.5 / 255) -> CaseResult:
    """GPU: a square facing the camera whose vertices all carry ``normal`` (any length,
    zero, facing away, at the rim): every pixel must show the float64 lookup of that normal
    (bilinear at level 0: a constant normal has no screen derivative) and G = 1 (no tap
    from outside the disk)."""
    from wgpu_tex.api import make_object
    from wgpu_tex.techniques.mirror import sample_bilinear, sphere_map_tc
    env = disk_map(64) if env is None else env
    tex = Texture2D(env, wrap="clamp", mipmaps=False)
    mesh = quad_mesh(normal)
    obj = make_object("mirror", mesh, tex, lookup=lookup)
    size = 32
    img = _render(renderer, _scene([obj], size, projection, background=BG_MIRROR))
    cam = renderer.last_camera
    o, d = object_rays(cam, (size, size), (0.0, 0.0, 0.0))
    t = -o[:, 2] / d[:, 2]
    p = o + t[:, None] * d
    ref_hit = ((np.abs(p[:, 0]) <= 1) & (np.abs(p[:, 1]) <= 1) & (t > 0)).reshape(size, size)
    if cam.projection == "perspective":
        u = p - cam.eye
        u /= np.linalg.norm(u, axis=1, keepdims=True)
    else:
        u = np.broadcast_to(np.array([0.0, 0.0, -1.0]), p.shape)
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n) if np.any(n) else n     # the spec: the normal's direction
    n = np.broadcast_to(n, p.shape)
    tc = sphere_map_tc(n, u, lookup, texels=min(env.shape[:2]))
    want = (sample_bilinear(env, tc) / 255.0).reshape(size, size, 3)
    gpu_hit = img[..., 1] > 0.5           # G is 1 on the disk, 0 on the background
    both = ref_hit & gpu_hit
    err = float(np.abs(img[..., :3][both] - want[both]).max()) if both.any() else 0.0
    inside = bool((img[..., 1][ref_hit] >= 1.0 - 1e-6).all())
    return CaseResult("mirror", name, err, bound, "colour (level 0)",
                      finite=bool(np.isfinite(img).all()), in_domain=inside,
                      mismatched=_coverage_mismatch(gpu_hit, ref_hit),
                      note=f"{lookup}, {projection}")


def mirror_sphere_rotation(renderer, rotation, mipmaps: bool = False, size: int = 48,
                           bound: float = 6.0 / 255) -> CaseResult:
    """GPU: the icosphere rotated by ``rotation`` against the unrotated one (a sphere's
    image does not depend on its rotation; tessellation is the only difference), over the
    interior 2 px from the silhouette; and no pixel taps outside the disk (G = 1) even with
    mipmaps, where coarse levels blend the magenta outside into the rim."""
    from wgpu_tex.api import builtin_mesh, make_object
    sphere = builtin_mesh("sphere")
    tex = Texture2D(disk_map(64), wrap="clamp", mipmaps=mipmaps)
    imgs = [_render(renderer, _scene([make_object("mirror", sphere, tex, rotate=rot)], size,
                                     "perspective", zoom=1.6, background=BG_MIRROR))
            for rot in ((0.0, 0.0, 0.0), tuple(rotation))]
    hits = [i[..., 1] > 0.5 for i in imgs]
    interior = erode(hits[0], 2) & erode(hits[1], 2)
    err = float(np.abs(imgs[0][..., :3][interior] - imgs[1][..., :3][interior]).max())
    inside = all(bool((i[..., 1][h] >= 1.0 - 1e-6).all()) for i, h in zip(imgs, hits))
    rot = ",".join(f"{a:g}" for a in rotation)
    return CaseResult("mirror", f"sphere rotated ({rot}){' mip' if mipmaps else ''}", err,
                      bound, "colour vs unrotated", finite=all(np.isfinite(i).all() for i in imgs),
                      in_domain=inside, mismatched=_coverage_mismatch(hits[1], hits[0]),
                      note=f"{int(interior.sum())} px")


def mirror_normals_cases() -> list[tuple[str, tuple, str, str]]:
    """(name, normal, lookup, projection) for :func:`mirror_constant_normal`."""
    c, s = math.cos(0.7), math.sin(0.7)
    out = []
    for lookup in ("normal", "reflect"):
        out += [(f"facing the viewer ({lookup})", (0.0, 0.0, 1.0), lookup, "ortho"),
                (f"oblique ({lookup})", (0.3, -0.4, 0.866), lookup, "ortho"),
                (f"rim nz=1e-3 ({lookup})", (c, s, 1e-3), lookup, "ortho"),
                (f"rim nz=1e-7 ({lookup})", (c, s, 1e-7), lookup, "ortho"),
                (f"rim nz=0 ({lookup})", (c, s, 0.0), lookup, "ortho"),
                (f"facing away ({lookup})", (0.2, 0.1, -0.97), lookup, "ortho"),
                (f"straight away ({lookup})", (0.0, 0.0, -1.0), lookup, "ortho"),
                (f"zero length ({lookup})", (0.0, 0.0, 0.0), lookup, "ortho")]
    out += [("length 1e-12", (3e-13, -4e-13, 0.0), "reflect", "ortho"),
            ("length 1e6", (3e5, 4e5, 8e5), "reflect", "ortho"),
            ("length 1e20 (float32 dot overflows)", (3e19, -4e19, 8e19), "reflect", "ortho"),
            ("length 1e-30 (float32 dot underflows)", (3e-31, -4e-31, 8e-31), "reflect", "ortho"),
            ("oblique, perspective", (0.3, -0.4, 0.866), "reflect", "perspective"),
            ("rim, perspective", (c, s, 1e-4), "reflect", "perspective")]
    return out


# ----------------------------------------------------------------------------- torus

def torus_surface(renderer, R: float, r: float, n_psi: int, n_phi: int, name: str = "",
                  bound: float = 1e-5) -> CaseResult:
    """GPU: the compute shader's vertices against the float64 grid: the error is the worst
    distance from the exact vertex over the torus's size R + r (the note also gives the
    distance from the surface relative to r, which float32 storage bounds by about
    2^-24 (R + r) / r). Normals must be unit, uvs finite, indices in range."""
    from wgpu_tex.apps.export import generate_torus
    params = {"radii": (R, r), "segments": (n_psi, n_phi), "tiles": (1.0, 1.0)}
    mesh = generate_torus(params, renderer)
    ref = torus_grid(R, r, n_psi, n_phi)
    p = mesh.positions
    err = float(np.abs(p - ref.positions).max() / (R + r))
    # the implicit equation only holds on the near side of the axis (R + r cos psi >= 0)
    i = np.arange(mesh.n_vertices) % (n_psi + 1)
    near = R + r * np.cos(2 * np.pi * i / n_psi) >= 0
    surf = float(torus_implicit_error(p[near], R, r).max())
    nlen = np.linalg.norm(mesh.normals.astype(np.float64), axis=1)
    uv = mesh.uvs
    finite = bool(np.isfinite(p).all() and np.isfinite(mesh.normals).all()
                  and np.isfinite(uv).all())
    valid = bool(np.abs(nlen - 1).max() < 1e-6 and uv.min() >= 0 and uv.max() <= 1
                 and mesh.triangles.max() < mesh.n_vertices
                 and np.array_equal(mesh.triangles, ref.triangles.astype(np.int64)))
    return CaseResult("torus", name or f"R={R:g} r={r:g} {n_psi}x{n_phi}", err, bound,
                      "distance to p64 / (R + r)", finite=finite, in_domain=valid,
                      note=f"surface err / r {surf:.1e} (float32 limit ~{2**-24 * (R + r) / r:.0e})")


def torus_render(renderer, R: float, r: float, segments=(24, 48), size: int = 32) -> CaseResult:
    """GPU: a degenerate torus renders NaN-free, light on, into a float target, and every
    colour stays within what Phong can give, [0, ambient + diffuse + specular] (a bad
    normal or tc would leave it)."""
    from wgpu_tex.api import make_object, make_scene
    from wgpu_tex.gpu.renderer import FLOAT_FORMAT
    obj = make_object("torus", radii=(R, r), segments=segments, tiles=(1.0, 1.0))
    scene = make_scene([obj], size=size, light=True, background=BG, msaa=1)
    img = renderer.render(scene, FLOAT_FORMAT)
    hit = _covered(img, BG)
    top = scene.light.ambient + scene.light.diffuse + scene.light.specular + 1e-6
    over = float(max(0.0, img[..., :3][hit].max() - top)) if hit.any() else 0.0
    under = float(max(0.0, -img[..., :3][hit].min())) if hit.any() else 0.0
    return CaseResult("torus", f"render R={R:g} r={r:g}", over + under, 0.0,
                      "colour outside Phong's range", finite=bool(np.isfinite(img).all()),
                      note=f"{int(hit.sum())} px covered")


TORUS_SHAPES = [  # (name, R, r, n_psi, n_phi)
    ("regular", 1.0, 0.4, 48, 96),
    ("r -> 0 (1e-3)", 1.0, 1e-3, 16, 64),
    ("r -> 0 (1e-30)", 1.0, 1e-30, 8, 16),
    ("r = R (horn)", 1.0, 1.0, 32, 32),
    ("r > R (spindle 1.5)", 1.0, 1.5, 32, 32),
    ("r >> R (R/r = 1e-4)", 1e-4, 1.0, 32, 32),
    ("R/r = 1e4", 1.0, 1e-4, 16, 512),
    ("huge size (R = 1e20)", 1e20, 4e19, 16, 32),
    ("tiny size (R = 1e-20)", 1e-20, 4e-21, 16, 32),
    ("3x3", 1.0, 0.4, 3, 3),
    ("3 x 2^18", 1.0, 0.4, 3, 1 << 18),
    ("1000 x 1000", 1.0, 0.4, 1000, 1000),
]


def torus_over_limit(renderer) -> CaseResult:
    """A tessellation past the device's buffer limits fails with BadInputError naming it."""
    from wgpu_tex.techniques import torus
    try:
        torus.compute_plan({"segments": (1 << 14, 1 << 14)}, renderer.device.limits)
    except BadInputError as exc:
        ok = "limit" in str(exc) or "max-" in str(exc) or "uint32" in str(exc)
        return CaseResult("torus", "16384 x 16384 (over the limits)", 0.0 if ok else 1.0, 0.0,
                          "clear error", note=str(exc)[:70])
    return CaseResult("torus", "16384 x 16384 (over the limits)", 1.0, 0.0, "clear error",
                      note="accepted")


# ----------------------------------------------------------------------------- textures, camera

def constant_texture(renderer, technique: str, shape: tuple, name: str, zoom: float = 1.0
                     ) -> CaseResult:
    """GPU: a one-colour texture (one texel, or a non-power-of-two size mipmapped and seen
    minified, ``zoom`` < 1, so coarse levels are sampled) gives exactly its colour."""
    from wgpu_tex.api import make_object
    colour = np.array([200, 120, 40], np.uint8)
    data = np.broadcast_to(colour, shape + (3,)).copy()
    if technique == "carve":
        obj = make_object("carve", box_mesh(), Texture3D(data), rotate=(20, -30, 0))
    elif technique == "mirror":
        obj = make_object("mirror", None, Texture2D(data, wrap="clamp"))
    else:
        obj = make_object("torus", None, Texture2D(data, wrap="repeat"), tiles=(3.0, 7.0))
    img = _render(renderer, _scene([obj], 32, "perspective", zoom=zoom,
                                   background=(0.0, 0.0, 0.0)))
    hit = np.abs(img[..., :3]).max(-1) > 1e-6
    err = float(np.abs(img[..., :3][hit] - colour / 255.0).max()) if hit.any() else 1.0
    return CaseResult("textures", name, err, 1e-6, "colour", finite=bool(np.isfinite(img).all()),
                      note=f"{int(hit.sum())} px")


def over_device_limit(renderer, what: str) -> CaseResult:
    """Sizes over the device limit raise BadInputError naming the limit; the renderer keeps
    working afterwards."""
    from wgpu_tex.api import make_object
    lim = dict(renderer.device.limits)
    n3, n2 = lim["max-texture-dimension-3d"], lim["max-texture-dimension-2d"]
    try:
        if what == "volume":
            obj = make_object("carve", box_mesh(), Texture3D(np.zeros((1, 1, n3 + 1, 3), np.uint8)))
            scene = _scene([obj], 8)
        elif what == "texture":
            obj = make_object("torus", None, Texture2D(np.zeros((1, n2 + 1, 3), np.uint8)))
            scene = _scene([obj], 8)
        else:
            scene = _scene([make_object("carve", box_mesh())], (n2 + 1, 1))
        renderer.render(scene)
    except BadInputError as exc:
        msg = str(exc)
        ok = "limit" in msg and str(n3 if what == "volume" else n2) in msg
        after = renderer.render(_scene([make_object("carve", box_mesh())], 8))
        ok = ok and after.shape == (8, 8, 4)
        return CaseResult("textures", f"{what} over the device limit", 0.0 if ok else 1.0, 0.0,
                          "clear error", note=msg[:70])
    return CaseResult("textures", f"{what} over the device limit", 1.0, 0.0, "clear error",
                      note="accepted")


def npot_volume() -> Texture:
    rng = np.random.default_rng(7)
    return Texture3D(rng.integers(0, 249, size=(5, 3, 7, 3), dtype=np.uint8), wrap="clamp",
                     mipmaps=False)


_VIEW = np.array([1.0, 2.0, -3.0]) / np.sqrt(14.0)
_PERP = np.array([3.0, 0.0, 1.0]) / np.sqrt(10.0)       # perpendicular to _VIEW
LOOK_AT_CASES = [  # (name, view direction, up)
    ("look_at up = view", (0, 0, -1), (0, 0, -1)),
    ("look_at up = -view", (0, 1, 0), (0, -5, 0)),
    ("look_at up = 0", (0, 0, -1), (0, 0, 0)),
    ("look_at up = 1e-300 view", tuple(_VIEW), tuple(1e-300 * _VIEW)),
    ("look_at up = view (oblique)", tuple(_VIEW), tuple(2 * _VIEW)),
] + [(f"look_at up {eps:g} off view", tuple(_VIEW), tuple(_VIEW + eps * _PERP))
     for eps in (1e-12, 1e-10, 1e-9, 1e-8, 1e-6, 1e-3)]


def look_at_error(view_dir, up, name: str = "") -> CaseResult:
    """CPU: look_at with an up vector parallel (or nearly) to the view direction still gives
    an orthonormal, finite view matrix whose -z is the view direction."""
    eye = np.array([0.3, -2.0, 5.0])
    f = np.asarray(view_dir, dtype=np.float64)
    V = look_at(eye, eye + f, up)
    R = V[:3, :3]
    f = f / np.linalg.norm(f)
    err = float(max(np.abs(R @ R.T - np.eye(3)).max(), np.abs(R[2] + f).max(),
                    np.abs(V[:3, 3] + R @ eye).max() / np.linalg.norm(eye)))
    return CaseResult("camera", name or "look_at", err, 1e-12,
                      "orthonormality", finite=bool(np.isfinite(V).all()))


def camera_cases() -> list[tuple[str, dict]]:
    """(name, carve_image_error options) for the cube under extreme cameras and sizes."""
    return [("image 1x1", dict(size=1, rotation=(0, 0, 0))),
            ("image 64x1, zoom 20", dict(size=(64, 1), rotation=(0, 0, 0), zoom=20.0)),
            ("image 1x64, zoom 20", dict(size=(1, 64), rotation=(0, 0, 0), zoom=20.0)),
            ("zoom 1e-3 ortho", dict(zoom=1e-3)),
            ("zoom 1e3 ortho", dict(zoom=1e3)),
            ("zoom 1e-3 perspective", dict(zoom=1e-3, projection="perspective")),
            ("zoom 1e3 perspective (eye at the bound)", dict(zoom=1e3, projection="perspective")),
            ("fovy 0.1", dict(fovy=0.1, projection="perspective")),
            ("fovy 170", dict(fovy=170.0, projection="perspective")),
            ("non-power-of-two volume 7x3x5", dict(volume="npot"))]


# ----------------------------------------------------------------------------- the list

def cases() -> list[Case]:
    """Every fixed case, in report order."""
    out: list[Case] = []
    knot = knot_mesh()
    for T in (0.0, 1e3, 1e6, 1e7):
        for E in (1e-4, 1.0, 1e4):
            out.append(Case("carve", f"tc T={T:g} E={E:g}",
                            lambda _r, T=T, E=E: carve_tc_error(placed(knot, T, E),
                                                                f"tc T={T:g} E={E:g}"), gpu=False))
    for T, E in ((1e3, 1e-4), (1e6, 1e-4), (1e7, 1e-4), (1e7, 1.0), (1e7, 1e4), (1e3, 1e4)):
        out.append(Case("carve", f"cube T={T:g} E={E:g}", lambda r, T=T, E=E: carve_image_error(
            r, placed(box_mesh((0.5, 0.5, 0.5), (0.5, 0.5, 0.5)), T, E), f"cube T={T:g} E={E:g}")))
    for T, E in ((1e3, 1e-4), (1e7, 1e-4), (1e7, 1e4)):
        out.append(Case("carve", f"invariance T={T:g} E={E:g}",
                        lambda r, T=T, E=E: carve_invariance(r, T, E)))
    for name, (mesh, rot) in adversarial_meshes().items():
        out.append(Case("carve", name, lambda r, m=mesh, n=name, rot=rot: carve_image_error(
            r, m, n, rotation=rot)))
        out.append(Case("carve", f"tc {name}", lambda _r, m=mesh, n=name: carve_tc_error(
            m, f"tc {n}"), gpu=False))
    cube = box_mesh()
    meshes = adversarial_meshes()
    out.append(Case("carve", "inverted winding = original", lambda r: carve_same_image(
        r, cube, meshes["inverted winding"][0], "inverted winding = original")))
    out.append(Case("carve", "unreferenced vertices = none", lambda r: carve_same_image(
        r, cube, meshes["unreferenced far vertices"][0], "unreferenced vertices = none")))

    for name, n, lookup, proj in mirror_normals_cases():
        out.append(Case("mirror", name, lambda r, n=n, name=name, lookup=lookup, proj=proj:
                        mirror_constant_normal(r, n, name, lookup, proj)))
    out.append(Case("mirror", "non-power-of-two map 37x23", lambda r: mirror_constant_normal(
        r, (0.3, -0.4, 0.866), "non-power-of-two map 37x23", env=disk_map(37, 23))))
    for rot in ((90.0, 0.0, 0.0), (0.0, 90.0, 0.0), (180.0, 180.0, 180.0), (45.0, 90.0, 45.0),
                (1e6, -1e6, 3e5), (33.3, -71.0, 12.5)):
        out.append(Case("mirror", f"sphere {rot}", lambda r, rot=rot: mirror_sphere_rotation(r, rot)))
    out.append(Case("mirror", "sphere rotated, mipmapped", lambda r: mirror_sphere_rotation(
        r, (33.3, -71.0, 12.5), mipmaps=True)))

    for name, R, rr, n1, n2 in TORUS_SHAPES:
        out.append(Case("torus", name, lambda r, R=R, rr=rr, n1=n1, n2=n2, name=name:
                        torus_surface(r, R, rr, n1, n2, name)))
    for R, rr in ((1.0, 1e-3), (1.0, 1.0), (1.0, 1.5), (1e-4, 1.0), (1.0, 1e-4)):
        out.append(Case("torus", f"render R={R:g} r={rr:g}",
                        lambda r, R=R, rr=rr: torus_render(r, R, rr)))
    out.append(Case("torus", "over the limits", torus_over_limit))

    for tech, shape, name, zoom in (("carve", (1, 1, 1), "1x1x1 volume", 1.0),
                                    ("mirror", (1, 1), "1x1 sphere map", 1.0),
                                    ("torus", (1, 1), "1x1 tile", 1.0),
                                    ("carve", (5, 3, 7), "7x3x5 volume, mipmaps, minified", 0.2),
                                    ("torus", (23, 37), "37x23 tile, mipmaps, minified", 0.2)):
        out.append(Case("textures", name, lambda r, t=tech, s=shape, n=name, z=zoom:
                        constant_texture(r, t, s, n, z)))
    for what in ("volume", "texture", "image"):
        out.append(Case("textures", f"{what} over the device limit",
                        lambda r, w=what: over_device_limit(r, w)))
    for name, kw in camera_cases():
        def run(r, name=name, kw=kw):
            kw = dict(kw)
            if kw.get("volume") == "npot":
                kw["volume"] = npot_volume()
            res = carve_image_error(r, box_mesh(), name, **kw)
            res.group = "camera"
            return res
        out.append(Case("camera", name, run))
    for name, view, up in LOOK_AT_CASES:
        out.append(Case("camera", name, lambda _r, v=view, u=up, n=name: look_at_error(v, u, n),
                        gpu=False))
    return out


def run_all(renderer=None, groups=None, progress=None) -> list[CaseResult]:
    """Run every case (GPU ones on ``renderer``; skipped when it is None)."""
    results = []
    for case in cases():
        if groups and case.group not in groups:
            continue
        if case.gpu and renderer is None:
            continue
        res = case.run(renderer)
        results.append(res)
        if progress:
            progress(res)
    return results


def table(results: list[CaseResult]) -> str:
    """A Markdown table of results."""
    rows = ["| group | case | worst error | bound | of | finite | in domain | ok | note |",
            "|---|---|---:|---:|---|---|---|---|---|"]
    for r in results:
        rows.append(f"| {r.group} | {r.name} | {r.error:.3g} | {r.bound:.3g} | {r.unit} | "
                    f"{'yes' if r.finite else 'NO'} | {'yes' if r.in_domain else 'NO'} | "
                    f"{'yes' if r.ok else 'NO'} | {r.note}"
                    f"{f'; {r.mismatched} px coverage mismatch' if r.mismatched else ''} |")
    return "\n".join(rows)
