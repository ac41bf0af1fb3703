"""The CPU ground truth: analytic shapes ray cast in float64 numpy, shaded per pixel with
the GPU path's formulas, textures sampled with WebGPU's conventions.

It owns the analytic shapes (:class:`Sphere`, :class:`Torus` with its quartic ray
intersection, :class:`Box`; :class:`Clipped`, one of them cut by planes as carve's cuts),
triangle meshes as the GPU draws them (:class:`MeshShape`: candidate hits from trimesh's
ray interface, each re-intersected in float64, the normal interpolated from the vertex
normals with the hit's barycentrics), the Phong model of ``wgsl/common.wgsl`` and
:func:`render_reference`, which renders a :class:`~wgpu_tex.scene.Scene`'s first object
with k x k supersampling (box filter). Textures are sampled, and the mirror's sphere map
looked up, by :mod:`wgpu_tex.truth.sampling` (``sample_2d``, ``sample_3d``, ``sample_texture``
are re-exported here).

Conventions shared with the GPU path: the camera is :class:`~wgpu_tex.scene.camera.Camera` built
as ``Renderer.camera_for`` does, framing the radius the renderer would compute for the
equivalent mesh (its bounding sphere about the box centre; ``R + r`` for the torus);
the object sits at ``offset`` rotated by ``camera.rotation_matrix(*rotation)`` about its
centre; image row 0 is the top; texture row 0 (v = 0) is the first row of the data.
Textures are sampled at mip level 0 only: with supersampling that is the anti-aliased
truth a mipmapped GPU texture approximates. Error metrics live in :mod:`wgpu_tex.truth.metrics`.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from wgpu_tex import techniques
from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.camera import Camera, rotation_matrix
from wgpu_tex.techniques import default_texture
from wgpu_tex.truth.sampling import sample_2d, sample_3d, sample_texture  # noqa: F401 (re-exported)
from wgpu_tex.truth.sampling import sphere_map_tc  # noqa: F401 (re-exported)
from wgpu_tex.truth.shading import phong  # noqa: F401 (re-exported)


# -- analytic shapes -----------------------------------------------------------------------
@dataclass(frozen=True)
class Sphere:
    radius: float = 1.0

    def bbox(self):
        a = self.radius
        return np.full(3, -a), np.full(3, a)

    def crossings(self, o, d):
        """(t_in, t_out) along unit-direction rays o + t d; both inf where missed."""
        b = np.einsum("...i,...i", o, d)
        c = np.einsum("...i,...i", o, o) - self.radius ** 2
        disc = b * b - c
        s = np.sqrt(np.maximum(disc, 0.0))
        miss = disc < 0
        return np.where(miss, np.inf, -b - s), np.where(miss, np.inf, -b + s)

    def intersect(self, o, d):
        """Nearest t > 0 along unit-direction rays o + t d (inf where missed)."""
        t0, t1 = self.crossings(o, d)
        t = np.where(t0 > 0, t0, t1)
        return np.where(np.isfinite(t) & (t > 0), t, np.inf)

    def normal(self, p):
        return p / np.linalg.norm(p, axis=-1, keepdims=True)


@dataclass(frozen=True)
class Box:
    half: tuple = (1.0, 1.0, 1.0)

    def bbox(self):
        h = np.asarray(self.half, dtype=np.float64)
        return -h, h.copy()

    def crossings(self, o, d):
        """(t_in, t_out) along rays o + t d (slabs); both inf where missed."""
        h = np.asarray(self.half, dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
            ta, tb = (-h - o) * inv, (h - o) * inv
        ta = np.where(np.isnan(ta), -np.inf, ta)
        tb = np.where(np.isnan(tb), np.inf, tb)
        tn = np.max(np.minimum(ta, tb), axis=-1)
        tf = np.min(np.maximum(ta, tb), axis=-1)
        miss = tn > tf
        return np.where(miss, np.inf, tn), np.where(miss, np.inf, tf)

    def intersect(self, o, d):
        tn, tf = self.crossings(o, d)
        t = np.where(tn > 0, tn, tf)
        return np.where(np.isfinite(t) & (t > 0), t, np.inf)

    def normal(self, p):
        h = np.asarray(self.half, dtype=np.float64)
        q = p / h
        k = np.argmax(np.abs(q), axis=-1)
        n = np.zeros_like(p)
        np.put_along_axis(n, k[..., None], np.sign(np.take_along_axis(q, k[..., None], -1)), -1)
        return n


@dataclass(frozen=True)
class Torus:
    """P(psi, phi) = ((R + r cos psi) cos phi, (R + r cos psi) sin phi, r sin psi)."""

    R: float = 1.0      # the torus technique's default radii
    r: float = 0.4

    def bbox(self):
        e = self.R + self.r
        return np.array([-e, -e, -self.r]), np.array([e, e, self.r])

    def quartic(self, o, d):
        """Coefficients c4..c0 (..., 5) of f(t) = (|p|^2 + R^2 - r^2)^2 - 4 R^2 (x^2 + y^2)
        along p = o + t d, |d| = 1."""
        R2 = self.R ** 2
        b = 2.0 * np.einsum("...i,...i", o, d)
        c = np.einsum("...i,...i", o, o) + R2 - self.r ** 2
        dxy = d[..., 0] ** 2 + d[..., 1] ** 2
        odxy = o[..., 0] * d[..., 0] + o[..., 1] * d[..., 1]
        oxy = o[..., 0] ** 2 + o[..., 1] ** 2
        return np.stack([np.ones_like(b), 2 * b, b * b + 2 * c - 4 * R2 * dxy,
                         2 * b * c - 8 * R2 * odxy, c * c - 4 * R2 * oxy], axis=-1)

    def intersect(self, o, d, method: str = "trace"):
        """Nearest t > 0 where unit-direction rays o + t d meet the torus (inf: missed).

        The rays are moved to their entry into the bounding sphere and scaled by R + r
        (roots of order 1). ``method="eigen"``: all real roots of the quartic as
        companion-matrix eigenvalues, the smallest positive one kept. ``"trace"`` (the
        default, several times faster): sphere tracing with the exact distance function
        (it never steps past the first crossing) until within 1e-7, then Newton on the
        quartic; rays that do not settle (grazing, or starting inside the tube) fall back
        to the eigenvalues. Either way every root is Newton-polished in float64 and kept
        only if it lies on the surface to 1e-10 (R + r)."""
        o = np.asarray(o, dtype=np.float64)
        d = np.broadcast_to(np.asarray(d, dtype=np.float64), o.shape)
        shape = o.shape[:-1]
        o, d = o.reshape(-1, 3), d.reshape(-1, 3)
        s = self.R + self.r
        t_near, t_far = Sphere(s * (1 + 1e-9)).crossings(o, d)
        start = np.maximum(t_near, 0.0)
        t = np.full(len(o), np.inf)
        idx = np.nonzero(np.isfinite(t_near) & (t_far > 0))[0]
        if not idx.size:
            return t.reshape(shape)
        unit = Torus(self.R / s, self.r / s)
        oo, dd = (o[idx] + start[idx, None] * d[idx]) / s, d[idx]
        span = (t_far[idx] - start[idx]) / s
        tau = unit._eigen_roots(oo, dd) if method == "eigen" else unit._trace_roots(oo, dd, span)
        t[idx] = start[idx] + s * tau
        return t.reshape(shape)

    def _polish(self, oo, dd, tau):
        """Newton steps on the quartic for candidate roots tau (N, k); inf where a root
        does not land on the surface."""
        co = self.quartic(oo, dd)
        dco = co[:, :4] * np.array([4.0, 3.0, 2.0, 1.0])
        for _ in range(6):
            f, df = _polyval(co, tau), _polyval(dco, tau)
            ok = np.isfinite(tau) & (np.abs(df) > 1e-300)
            step = np.divide(f, df, out=np.zeros_like(f), where=ok)
            tau = tau - np.clip(step, -1e-3, 1e-3)
        p = oo[:, None, :] + np.where(np.isfinite(tau), tau, 0.0)[..., None] * dd[:, None, :]
        return np.where((self.distance(p) <= 1e-10) & (tau > 0), tau, np.inf)

    def _eigen_roots(self, oo, dd):
        co = self.quartic(oo, dd)
        comp = np.zeros((len(oo), 4, 4))
        comp[:, 0, :] = -co[:, 1:]
        comp[:, 1, 0] = comp[:, 2, 1] = comp[:, 3, 2] = 1.0
        roots = np.linalg.eigvals(comp)
        tau = np.where((np.abs(roots.imag) <= 1e-6) & (roots.real > -1e-6), roots.real, np.inf)
        return np.min(self._polish(oo, dd, tau), axis=1)

    def _trace_roots(self, oo, dd, span, iterations: int = 100):
        tau = np.zeros(len(oo))
        result = np.full(len(oo), np.inf)
        settled = np.zeros(len(oo), bool)
        fallback = np.hypot(np.hypot(oo[:, 0], oo[:, 1]) - self.R, oo[:, 2]) < self.r
        active = np.nonzero(~fallback)[0]
        for _ in range(iterations):
            if not active.size:
                break
            p = oo[active] + tau[active, None] * dd[active]
            dist = np.hypot(np.hypot(p[:, 0], p[:, 1]) - self.R, p[:, 2]) - self.r
            near = dist < 1e-7
            settled[active[near]] = True
            tau[active] += np.where(near, 0.0, dist)
            gone = tau[active] > span[active]
            active = active[~near & ~gone]
        fallback[active] = True                                # did not settle in time
        cand = np.nonzero(settled)[0]
        if cand.size:
            got = self._polish(oo[cand], dd[cand], tau[cand, None])[:, 0]
            moved = np.abs(got - tau[cand]) > 1e-5
            fallback[cand[~np.isfinite(got) | moved]] = True
            result[cand] = got
        back = np.nonzero(fallback)[0]
        if back.size:
            result[back] = self._eigen_roots(oo[back], dd[back])
        return result

    def distance(self, p):
        """Unsigned distance of points (..., 3) from the torus surface."""
        rho = np.hypot(p[..., 0], p[..., 1])
        return np.abs(np.hypot(rho - self.R, p[..., 2]) - self.r)

    def angles(self, p):
        """(psi, phi) in [0, 2 pi) of points on (or near) the torus."""
        rho = np.hypot(p[..., 0], p[..., 1])
        phi = np.mod(np.arctan2(p[..., 1], p[..., 0]), 2 * np.pi)
        psi = np.mod(np.arctan2(p[..., 2], rho - self.R), 2 * np.pi)
        return psi, phi

    def normal(self, p):
        psi, phi = self.angles(p)
        return np.stack([np.cos(psi) * np.cos(phi), np.cos(psi) * np.sin(phi), np.sin(psi)], -1)


# -- cut planes: a convex shape clipped by half-spaces --------------------------------------
@dataclass(frozen=True)
class Clipped:
    """``base`` (a convex shape with ``crossings``: Sphere, Box) with the part where
    n.p > d removed for each plane (nx, ny, nz, d), capped by the planes: carve's
    ``cuts``. ``bbox`` is the uncut base's (texture coordinates never move with a cut)."""

    base: object
    planes: tuple

    def bbox(self):
        return self.base.bbox()

    def _planes(self):
        from wgpu_tex.techniques.carve import unit_plane
        return np.array([unit_plane(pl) for pl in self.planes], dtype=np.float64).reshape(-1, 4)

    def intersect(self, o, d):
        """Nearest t > 0 on the clipped solid's surface (inf where missed)."""
        t_in, t_out = self.base.crossings(o, d)
        for nx, ny, nz, dist in self._planes():
            n = np.array([nx, ny, nz])
            rate, start = d @ n, o @ n
            with np.errstate(divide="ignore", invalid="ignore"):
                s = (dist - start) / rate
            t_out = np.where(rate > 0, np.minimum(t_out, s), t_out)
            t_in = np.where(rate < 0, np.maximum(t_in, s), t_in)
            t_in = np.where((rate == 0) & (start > dist), np.inf, t_in)
        t = np.where(t_in > 0, t_in, t_out)
        return np.where((t_in <= t_out) & np.isfinite(t) & (t > 0), t, np.inf)

    def on_plane(self, p):
        """Index (...) of the plane a surface point lies on (within 1e-9 of the base's
        size), -1 for the base's own surface."""
        lo, hi = self.base.bbox()
        tol = 1e-9 * float(np.max(hi - lo))
        which = np.full(p.shape[:-1], -1)
        for i, (nx, ny, nz, dist) in enumerate(self._planes()):
            which = np.where((which < 0) & (np.abs(p @ np.array([nx, ny, nz]) - dist) <= tol), i, which)
        return which

    def normal(self, p):
        planes = self._planes()
        which = self.on_plane(p)
        n = self.base.normal(p)
        return np.where((which >= 0)[..., None], planes[np.maximum(which, 0), :3], n)


@dataclass(frozen=True, eq=False)
class MeshShape:
    """A triangle mesh as the renderer uploads it (:func:`~wgpu_tex.scene.geometry.prepared`:
    the float32 positions about the bounding-box centre, in model units; outward-oriented
    triangles; the unit vertex normals), ray cast in float64.

    Candidate hits come from trimesh on the mesh mapped into ray space, where the rays
    of one camera are parallel to an axis so their box queries are thin: the
    perspective map (x/z, y/z, 1/z) about the rays' common point (the eye), a rotation
    for parallel (orthographic) rays. With embreex installed, its ray interface
    (``mesh.ray.intersects_id``); otherwise trimesh's triangle tree (rtree) queried once
    per bundle of neighbouring rays (:func:`_bundled_candidates`; rays with no common
    point or direction go through trimesh's numpy ray interface). Every candidate is re-intersected in float64 in object space
    (Moller-Trumbore on its triangle) and the nearest hit with t > 0 kept. The normal is
    ``b0 n0 + b1 n1 + b2 n2`` with the hit's barycentrics, which is what the GPU's
    perspective-correct interpolation gives at that point (the shaders normalise it)."""

    vertices: np.ndarray        # float64 (V, 3)
    triangles: np.ndarray       # int64 (T, 3)
    normals: np.ndarray         # float64 (V, 3)
    radius: float               # the renderer's framing radius (model units)
    lo: np.ndarray              # bounding box of the referenced vertices, about the centre
    hi: np.ndarray
    _cache: dict = field(default_factory=dict, repr=False)
    CHUNK = 1 << 20                                       # candidate pairs per step

    @classmethod
    def from_mesh(cls, mesh) -> "MeshShape":
        from wgpu_tex.scene.geometry import prepared
        prep = prepared(mesh)
        v = prep.positions_rel.astype(np.float64) * prep.unit
        tris = prep.triangles.astype(np.int64)
        used = v[np.unique(tris)]
        return cls(v, tris, prep.normals.astype(np.float64), float(prep.radius),
                   used.min(axis=0), used.max(axis=0))

    def bbox(self):
        return self.lo.copy(), self.hi.copy()

    def intersect(self, o, d):
        return self.surface(o, d)[0]

    def normal(self, p):
        raise BadInputError("a mesh's normal depends on the triangle hit: use surface()")

    def surface(self, o, d, barycentric: bool = False):
        """(t, n): the nearest t > 0 along unit rays o + t d (inf: missed) and the
        interpolated, unnormalised vertex normal there (0 where missed); with
        ``barycentric``, also the triangle hit (-1: missed) and the hit's barycentrics
        (..., 3), for the corners of ``self.triangles`` (the uploaded order)."""
        o = np.asarray(o, dtype=np.float64)
        d = np.broadcast_to(np.asarray(d, dtype=np.float64), o.shape)
        shape = o.shape[:-1]
        o, d = o.reshape(-1, 3), d.reshape(-1, 3)
        t = np.full(len(o), np.inf)
        best = np.zeros((len(o), 3))                      # triangle, b1, b2 of the nearest
        tri, ray = self._candidates(o, d)
        for c in range(0, tri.size, self.CHUNK):          # bounded memory per step
            ct, cr = tri[c:c + self.CHUNK], ray[c:c + self.CHUNK]
            tc, b1, b2 = _moller_trumbore(o[cr], d[cr], *(self.vertices[self.triangles[ct, k]]
                                                           for k in range(3)))
            ok = np.isfinite(tc)
            ct, cr, tc, b1, b2 = ct[ok], cr[ok], tc[ok], b1[ok], b2[ok]
            order = np.lexsort((tc, cr))
            first = order[np.r_[True, cr[order][1:] != cr[order][:-1]]] if order.size else order
            nearer = tc[first] < t[cr[first]]
            first = first[nearer]
            t[cr[first]] = tc[first]
            best[cr[first]] = np.column_stack([ct[first], b1[first], b2[first]])
        n = np.zeros((len(o), 3))
        hit = np.isfinite(t)
        if hit.any():
            nv = self.normals[self.triangles[best[hit, 0].astype(np.int64)]]
            b1, b2 = best[hit, 1:2], best[hit, 2:3]
            n[hit] = (1.0 - b1 - b2) * nv[:, 0] + b1 * nv[:, 1] + b2 * nv[:, 2]
        if not barycentric:
            return t.reshape(shape), n.reshape(shape + (3,))
        face = np.where(hit, best[:, 0], -1).astype(np.int64)
        bary = np.column_stack([1.0 - best[:, 1] - best[:, 2], best[:, 1], best[:, 2]])
        bary[~hit] = 0.0
        return (t.reshape(shape), n.reshape(shape + (3,)), face.reshape(shape),
                bary.reshape(shape + (3,)))

    def _candidates(self, o, d):
        """(triangle, ray) index pairs that may hit, from trimesh in ray space (the
        mapped mesh, with its search tree, is kept for the next call with the same
        camera: the sub-samples of one reference)."""
        import trimesh
        space = _ray_space(o, d, self.vertices)
        if space is None:                      # no common point or direction: as they are
            key, verts, ro, rd = None, self.vertices, o, d
        else:
            key, verts, to_rays = space
            ro, rd = to_rays(o, d)
        cache = self._cache
        if cache.get("key") != key or key is None:
            cache.clear()
            cache["key"] = key
            cache["mesh"] = trimesh.Trimesh(verts, self.triangles, process=False, validate=False)
        mesh = cache["mesh"]
        if space is None or trimesh.ray.has_embree:
            tri, ray = mesh.ray.intersects_id(ro, rd, multiple_hits=True)
            return np.asarray(tri, np.int64), np.asarray(ray, np.int64)
        return _bundled_candidates(mesh.triangles_tree, ro[:, :2])


def _bundled_candidates(tree, xy, per_cell: int = 4):
    """The numpy fallback's broad phase for rays along -z through the points ``xy``: the
    rays are binned into square cells of about ``per_cell`` rays (neighbouring
    sub-samples), the triangle tree (trimesh's rtree of the triangles' boxes) is queried
    once per cell with the cell's box, and every triangle found is a candidate for every
    ray in that cell: all the rays' own box queries would find, in 1/per_cell the calls."""
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    span = np.maximum(hi - lo, 1e-300)
    cells = max(1, int(np.sqrt(len(xy) / per_cell)))
    ij = np.minimum(((xy - lo) / span * cells).astype(np.int64), cells - 1)
    cell = ij[:, 0] * cells + ij[:, 1]
    order = np.argsort(cell, kind="stable")
    starts = np.r_[0, np.nonzero(np.diff(cell[order]))[0] + 1]
    ends = np.r_[starts[1:], len(order)]
    (zlo, zhi) = tree.bounds[2], tree.bounds[5]
    tris, rays = [], []
    pad = 1e-9 * float(np.max(np.abs(xy))) + 1e-300
    for s, e in zip(starts, ends):
        members = order[s:e]
        box_lo, box_hi = xy[members].min(axis=0) - pad, xy[members].max(axis=0) + pad
        found = np.fromiter(tree.intersection((box_lo[0], box_lo[1], zlo, box_hi[0], box_hi[1], zhi)),
                            np.int64)
        if found.size:
            tris.append(np.repeat(found, len(members)))
            rays.append(np.tile(members, found.size))
    if not tris:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(tris), np.concatenate(rays)


def _basis(w):
    w = w / np.linalg.norm(w)
    a = np.array([1.0, 0.0, 0.0]) if abs(w[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(w, a)
    u /= np.linalg.norm(u)
    return u, np.cross(w, u), w


def _down_z(n: int) -> np.ndarray:
    return np.tile([0.0, 0.0, -1.0], (n, 1))


def _ray_space(o, d, verts):
    """(key, vertices', rays') mapping the rays to lines along -z, or None when they share
    neither a point nor a direction (or a vertex lies behind their common point).
    Parallel rays: a rotation. Rays through one point (the eye): the projective map
    (x/z, y/z, 1/z) about it, z along their mean direction, which keeps triangles planar.
    ``rays'(o, d)`` maps the rays; ``key`` identifies the map (rounded)."""
    u, v, w = _basis(d.mean(axis=0))
    if np.allclose(d, d[0], rtol=0, atol=1e-12):
        rot = np.stack([u, v, -w])
        q = verts @ rot.T
        start = q[:, 2].max() + 1.0

        def ortho(o, d):
            p = o @ rot.T
            return np.column_stack([p[:, :2], np.full(len(p), start)]), _down_z(len(p))
        return ("ortho", *np.round(rot.ravel(), 12)), q, ortho
    # the point nearest all the lines: sum (I - d d^T) x = sum (I - d d^T) o
    m = len(d) * np.eye(3) - d.T @ d
    rhs = o.sum(axis=0) - d.T @ np.einsum("ij,ij->i", d, o)
    eye = np.linalg.lstsq(m, rhs, rcond=None)[0]
    rel = o - eye
    off = rel - np.einsum("ij,ij->i", rel, d)[:, None] * d
    if np.max(np.linalg.norm(off, axis=1)) > 1e-9 * max(1.0, float(np.abs(rel).max())):
        return None
    q = verts - eye
    z = q @ w
    if np.any(z <= 0) or np.any(d @ w <= 0):
        return None
    pv = np.column_stack([(q @ u) / z, (q @ v) / z, 1.0 / z])
    start = pv[:, 2].max() + 1.0

    def persp(o, d):
        dz = d @ w
        return np.column_stack([(d @ u) / dz, (d @ v) / dz, np.full(len(d), start)]), _down_z(len(d))
    return ("persp", *np.round(np.r_[eye, u, v, w], 12)), pv, persp


def _moller_trumbore(o, d, a, b, c, eps: float = 1e-9):
    """float64 ray-triangle intersection per row: (t, b1, b2), t inf where the ray misses
    the triangle (barycentrics within ``eps`` of the edges count: no cracks between
    neighbours) or the hit is not in front (t <= 0)."""
    e1, e2 = b - a, c - a
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-300
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
    s = o - a
    b1 = np.einsum("ij,ij->i", s, pv) * inv
    qv = np.cross(s, e1)
    b2 = np.einsum("ij,ij->i", d, qv) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    hit = ok & (b1 >= -eps) & (b2 >= -eps) & (b1 + b2 <= 1 + eps) & (t > 0)
    return np.where(hit, t, np.inf), np.clip(b1, 0.0, 1.0), np.clip(b2, 0.0, 1.0)


def _polyval(coeffs, x):
    """Horner per row: coeffs (N, k+1) highest first, x (N, m) -> (N, m)."""
    finite = np.isfinite(x)
    x = np.where(finite, x, 0.0)
    out = np.zeros_like(x)
    for j in range(coeffs.shape[1]):
        out = out * x + coeffs[:, j:j + 1]
    return np.where(finite, out, 0.0)


def framing_radius(shape) -> float:
    """The radius the renderer frames for the equivalent GPU object: the largest distance
    of a vertex from the bounding-box centre (a sphere's radius, a box's half-diagonal,
    ``R + r`` for a torus, generated or meshed)."""
    if isinstance(shape, Torus):
        return shape.R + shape.r
    if isinstance(shape, Clipped):       # the GPU draws the uncut mesh
        return framing_radius(shape.base)
    if isinstance(shape, Sphere):
        return float(shape.radius)
    if isinstance(shape, MeshShape):
        return shape.radius
    lo, hi = shape.bbox()
    return float(np.linalg.norm(hi - lo)) / 2


def camera_for(scene, shape, technique: str, offset=(0.0, 0.0, 0.0)) -> Camera:
    """The camera ``Renderer.camera_for`` builds for this scene and object (with
    ``fit="box"``: the renderer's own, :func:`wgpu_tex.scene.view.frame_view`'s, which
    fits the objects' rotated bounding boxes)."""
    if getattr(scene, "fit", "sphere") == "box":
        from wgpu_tex.scene.view import frame_view
        return frame_view(scene).camera
    w, h = scene.size
    radius = framing_radius(shape) + float(np.linalg.norm(offset))
    return Camera(radius=radius, projection=scene.projection, fovy=scene.fovy,
                  zoom=scene.zoom, aspect=w / h)


# -- tracing and shading ---------------------------------------------------------------------
@dataclass
class Hits:
    """Per-ray results (world space unless named _obj); arrays of shape (..., 3) or (...)."""

    hit: np.ndarray
    t: np.ndarray
    origin: np.ndarray
    direction: np.ndarray
    p: np.ndarray
    p_obj: np.ndarray
    n: np.ndarray
    n_obj: np.ndarray
    face: np.ndarray | None = None     # a mesh's triangle hit (-1: missed), else None
    bary: np.ndarray | None = None     # the hit's barycentrics on that triangle (..., 3)


def trace(shape, cam: Camera, ndc_x, ndc_y, rotation=(0.0, 0.0, 0.0), offset=(0.0, 0.0, 0.0)) -> Hits:
    """Cast the camera rays through NDC points at ``shape`` rotated and placed as the
    renderer's model matrix does (p_world = R p_obj + offset)."""
    R = rotation_matrix(*rotation)
    off = np.asarray(offset, dtype=np.float64)
    o, d = cam.ray(ndc_x, ndc_y)
    o_obj, d_obj = (o - off) @ R, d @ R          # R^T applied to row vectors
    face = bary = None
    if hasattr(shape, "surface"):                # a mesh: the normal of the triangle hit
        t, n_obj, face, bary = shape.surface(o_obj, d_obj, barycentric=True)
    else:
        t = shape.intersect(o_obj, d_obj)
    hit = np.isfinite(t)
    tt = np.where(hit, t, 0.0)[..., None]
    p_obj = o_obj + tt * d_obj
    if not hasattr(shape, "surface"):
        n_obj = np.where(hit[..., None], shape.normal(np.where(hit[..., None], p_obj, 1.0)), 0.0)
    return Hits(hit, t, o, d, p_obj @ R.T + off, p_obj, n_obj @ R.T, n_obj, face, bary)


def shade(technique: str, hits: Hits, shape, cam: Camera, light, texture, params=None,
          obj=None) -> np.ndarray:
    """Colour (..., 3) in [0, 1] of each hit, as the technique's shader computes it (its
    ``truth_shade`` hook)."""
    tech = techniques.get(technique)
    if tech.truth_shade is None:
        raise BadInputError(f"the reference has no ground truth for the {technique} technique")
    return tech.truth_shade(hits, shape, cam, light, texture, params or {}, obj)


@dataclass
class ReferenceImage:
    """rgb: float64 (H, W, 3) in [0, 1] over the background; coverage: (H, W) fraction of
    sub-samples that hit the shape (0 or 1 without supersampling); depth_span: (H, W)
    largest minus smallest hit distance among a pixel's sub-samples (0 where fewer than
    two hit): large at occlusion edges inside the outline."""

    rgb: np.ndarray
    coverage: np.ndarray
    camera: Camera
    depth_span: np.ndarray | None = None

    @property
    def mask(self) -> np.ndarray:
        return self.coverage >= 1.0


def subpixel_ndc(width: int, height: int, a: int, b: int, k: int, xs=None, ys=None):
    """NDC of sub-sample (a, b) of a k x k grid in every pixel, shape (H, W); for k = 1 the
    pixel centres of ``camera.pixel_ndc``. With pixel columns ``xs`` and rows ``ys``
    (equal-length integer arrays): the same points in just those pixels, shape (N,)."""
    if xs is not None:
        xs, ys = np.asarray(xs, np.float64), np.asarray(ys, np.float64)
        return (xs + (a + 0.5) / k) / width * 2.0 - 1.0, 1.0 - (ys + (b + 0.5) / k) / height * 2.0
    x = (np.arange(width) + (a + 0.5) / k) / width * 2.0 - 1.0
    y = 1.0 - (np.arange(height) + (b + 0.5) / k) / height * 2.0
    return np.meshgrid(x, y)


def resolve(scene, shape=None, texture=None):
    """What the truth of ``scene.objects[0]`` is rendered from: (object, shape, texture,
    camera), with :func:`render_reference`'s defaults for ``shape`` and ``texture``."""
    if not scene.objects:
        raise BadInputError("the scene has no object to render")
    obj = scene.objects[0]
    tech = techniques.get(obj.technique)
    if shape is None:
        if tech.truth_shape is not None:
            shape = tech.truth_shape(obj)
        elif obj.mesh is not None and getattr(obj.mesh, "analytic", None) == "sphere":
            shape = Sphere(1.0)   # the built-in sphere: the shape its icosphere approximates
        elif obj.mesh is not None:
            shape = MeshShape.from_mesh(obj.mesh)
        else:
            raise BadInputError(f"the reference needs a shape for {obj.technique}")
    tex = texture or obj.texture or default_texture(tech.texture.default)
    return obj, shape, tex, camera_for(scene, shape, obj.technique, obj.offset)


def shade_samples(scene, obj, shape, tex, cam, ndc) -> tuple[np.ndarray, Hits]:
    """Colour (..., 3) of the rays through the NDC points ``ndc`` (x, y arrays): the
    object's shading where they hit, the scene's background elsewhere; and the hits."""
    hits = trace(shape, cam, *ndc, obj.rotation, obj.offset)
    bg = np.asarray(scene.background, dtype=np.float64)
    col = np.broadcast_to(bg, (*hits.hit.shape, 3)).copy()
    if hits.hit.any():
        sub = Hits(*(None if getattr(hits, f.name) is None else getattr(hits, f.name)[hits.hit]
                     for f in fields(Hits)))
        col[hits.hit] = shade(obj.technique, sub, shape, cam, scene.light, tex, obj.params, obj)
    return col, hits


def render_reference(scene, shape=None, samples: int = 1, texture=None) -> ReferenceImage:
    """Ground truth for ``scene.objects[0]`` drawn as the analytic ``shape`` (None: the
    object's own radii for the torus technique, the unit sphere for a mesh marked
    ``analytic="sphere"`` (the built-in one), its mesh as a :class:`MeshShape`
    otherwise): samples x samples rays per
    pixel, box filtered; each sample clipped to [0, 1] as the unorm target does.
    ``texture`` overrides the object's (default: its texture or the technique's built-in
    one)."""
    k = int(samples)
    if k < 1:
        raise BadInputError(f"samples must be >= 1, got {samples}")
    obj, shape, tex, cam = resolve(scene, shape, texture)
    w, h = scene.size
    acc = np.zeros((h, w, 3))
    cov = np.zeros((h, w))
    t_lo, t_hi = np.full((h, w), np.inf), np.full((h, w), -np.inf)
    for b in range(k):
        for a in range(k):
            col, hits = shade_samples(scene, obj, shape, tex, cam, subpixel_ndc(w, h, a, b, k))
            acc += col
            cov += hits.hit
            t_lo = np.where(hits.hit, np.minimum(t_lo, hits.t), t_lo)
            t_hi = np.where(hits.hit, np.maximum(t_hi, hits.t), t_hi)
    span = np.where(np.isfinite(t_lo), t_hi - t_lo, 0.0)
    return ReferenceImage(acc / (k * k), cov / (k * k), cam, span)
