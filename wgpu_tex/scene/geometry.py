"""CPU geometry: bounding boxes, solid-carving transform, normals, orientation, the
GPU-ready PreparedMesh, and the float64 reference torus the compute shader must match.

All arithmetic is vectorised float64 numpy; only PreparedMesh holds float32 arrays.
"""
from __future__ import annotations

import math
import weakref
import operator
from dataclasses import dataclass

import numpy as np

from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.mesh import Mesh


def _check_indices(triangles: np.ndarray, n_vertices: int) -> None:
    if triangles.size and (triangles.min() < 0 or triangles.max() >= n_vertices):
        bad = int(np.argmax(np.any((triangles < 0) | (triangles >= n_vertices), axis=1)))
        raise BadInputError(f"triangle {bad} has vertex index {triangles[bad].tolist()} "
                            f"outside 0..{n_vertices - 1}", position=f"triangle {bad}")


def referenced_mask(mesh: Mesh) -> np.ndarray:
    """Bool (V,): True for vertices used by at least one triangle (or, for a part of a
    larger model, ``mesh.frame``: the vertices of the whole model)."""
    _check_indices(mesh.triangles, mesh.n_vertices)
    if mesh.frame is not None:
        return np.asarray(mesh.frame, dtype=bool).reshape(mesh.n_vertices)
    mask = np.zeros(mesh.n_vertices, dtype=bool)
    mask[mesh.triangles.ravel()] = True
    return mask


def bounding_box(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) float64 (3,) over referenced vertices only; BadInputError without triangles."""
    if mesh.n_triangles == 0:
        raise BadInputError(f"mesh {mesh.name!r} has no triangles")
    used = mesh.positions[referenced_mask(mesh)]
    return used.min(axis=0), used.max(axis=0)


def unit_box_transform(lo, hi) -> tuple[np.ndarray, float]:
    """(offset, scale) with tc = (p - offset) * scale: offset = lo, scale = 1 / max extent
    (one scale for all axes, so carving does not stretch); 1.0 for a single point."""
    lo = np.asarray(lo, dtype=np.float64)
    ext = float(np.max(np.asarray(hi, dtype=np.float64) - lo))
    return lo.copy(), (1.0 / ext if ext > 0 else 1.0)


def unit_box_coords(positions, lo, hi) -> np.ndarray:
    """float64 (V, 3) solid-texture coordinates (p - lo) / max(hi - lo)."""
    offset, scale = unit_box_transform(lo, hi)
    return (np.asarray(positions, dtype=np.float64) - offset) * scale


def face_normals(positions, triangles, normalize: bool = False) -> np.ndarray:
    """float64 (T, 3) cross(b - a, c - a); unnormalised length is twice the area.
    With normalize=True degenerate (zero-area) faces get (0, 0, 0)."""
    p = np.asarray(positions, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    a = p[t[:, 0]]
    n = np.cross(p[t[:, 1]] - a, p[t[:, 2]] - a)
    if normalize:
        length = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
    return n


def vertex_normals(positions, triangles) -> np.ndarray:
    """float32 (V, 3): normalised area-weighted sum of adjacent face normals.
    Vertices whose sum is zero (unreferenced, or touching only degenerate faces) get
    (0, 0, 0); the shaders normalise with a safe fallback, so this is documented, not fixed."""
    p = np.asarray(positions, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    fn = face_normals(p, t)
    idx = t.ravel()
    w = np.repeat(fn, 3, axis=0)
    acc = np.stack([np.bincount(idx, weights=w[:, k], minlength=len(p)) for k in range(3)],
                   axis=1)
    length = np.linalg.norm(acc, axis=1, keepdims=True)
    acc = np.divide(acc, length, out=np.zeros_like(acc), where=length > 0)
    return acc.astype(np.float32)


def unit_normals(normals) -> np.ndarray:
    """float32 (V, 3) unit vectors from supplied normals of any length, normalised in
    float64 after scaling by the largest component (the shaders' float32 dot(n, n)
    overflows past |n| ~ 1.8e19 and loses tiny ones below ~1e-19). Zero, NaN or Inf
    normals become (0, 0, 0), which the shaders treat as facing the viewer."""
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    ok = np.isfinite(n).all(axis=1, keepdims=True)
    n = np.where(ok, n, 0.0)
    big = np.abs(n).max(axis=1, keepdims=True)
    n = np.divide(n, big, out=np.zeros_like(n), where=big > 0)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0).astype(np.float32)


def signed_volume(positions, triangles) -> float:
    """Sum over triangles of det(a, b, c) / 6 (positive for outward, CCW winding)."""
    p = np.asarray(positions, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def is_closed(triangles) -> bool:
    """True when every undirected edge is shared by exactly two triangles (False if empty)."""
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if len(t) == 0:
        return False
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def is_closed_oriented(triangles) -> bool:
    """True when every directed edge (a, b) of the triangles' windings occurs exactly once
    and so does its reverse (b, a): closed, and every pair of neighbours wound alike
    (False if empty, or with a degenerate edge)."""
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if len(t) == 0 or int(t.max()) >= 2**31:
        return False
    a, b = t.reshape(-1), t[:, [1, 2, 0]].reshape(-1)
    if np.any(a == b):
        return False
    n = int(t.max()) + 1
    forward, backward = np.sort(a * n + b), np.sort(b * n + a)
    return bool(np.all(forward[1:] != forward[:-1]) and np.array_equal(forward, backward))


_closed: "weakref.WeakKeyDictionary[Mesh, bool]" = weakref.WeakKeyDictionary()


def closed_outward(mesh: Mesh) -> bool:
    """Whether ``mesh`` as drawn (:func:`prepared`: wound counter-clockwise from outside
    when its volume says so) is closed and consistently wound with a positive volume: from
    outside, then, no back face can show. Computed once per mesh."""
    found = _closed.get(mesh)
    if found is None:
        prep = prepared(mesh)
        found = _closed[mesh] = (is_closed_oriented(prep.triangles)
                                 and signed_volume(prep.positions_rel, prep.triangles) > 0)
    return found


def orient_outward(mesh: Mesh) -> Mesh:
    """New Mesh whose winding is counter-clockwise seen from outside, normals recomputed.

    The signed volume is taken relative to the bbox centre (precision far from the origin).
    For a closed mesh that makes the test exact; for an open mesh it is only a heuristic
    (it assumes the open surface roughly encloses the bbox centre). Either way every
    triangle is flipped (columns 1 and 2 swapped) when the volume is negative. Per-face
    inconsistent windings are not repaired."""
    lo, hi = bounding_box(mesh)
    rel = mesh.positions - (lo + hi) * 0.5
    tris = mesh.triangles
    if signed_volume(rel, tris) < 0:
        tris = tris[:, [0, 2, 1]]
    return Mesh(positions=mesh.positions.copy(), triangles=np.array(tris),
                normals=vertex_normals(rel, tris), uvs=mesh.uvs, name=mesh.name)


def pow2_near(x: float) -> float:
    """The power of two nearest ``x`` (> 0, finite) in the log: scaling by it is exact."""
    m, e = math.frexp(x)
    return math.ldexp(1.0, e - 1 if m < math.sqrt(0.5) else e)


@dataclass
class Normalised:
    """A mesh's referenced geometry, scale-free (see :func:`normalise`): ``q = (p -
    centre) / unit``; ``lo_s``/``hi_s``/``centre_s`` are the box in the exactly
    pre-scaled space the arithmetic ran in (finite whatever the extent)."""

    q: np.ndarray           # float64 (V, 3)
    unit: float             # model units per q unit (a power of two)
    unit_s: float           # the same in the pre-scaled space
    reach: float            # the framing radius in q units, in [0.7, 1.5)
    centre: np.ndarray      # model units
    lo: np.ndarray
    hi: np.ndarray
    lo_s: np.ndarray
    hi_s: np.ndarray


def normalise(mesh: Mesh, where=None) -> Normalised:
    """Normalise ``mesh`` in float64 before anything reaches float32: the positions are
    first scaled by a power of two into [-1, 1] (exact), centred on the bounding box of
    the referenced vertices and divided by ``unit``, the power of two nearest the framing
    radius (the bounding sphere about the box centre). Powers of two keep ordinary meshes
    bit for bit what they were (float32(q) == float32(p - centre) / unit), and any finite
    extent (1e-300 .. 1e300) reaches the GPU as numbers near 1. Refuses, naming ``where``
    (a path; default the mesh's name): no triangles, non-finite coordinates, a framing
    radius beyond float64, and meshes with no triangle of non-zero area."""
    where = where if where is not None else f"mesh {mesh.name!r}"
    pos = mesh.positions
    finite = np.isfinite(pos).all(axis=1)
    if not finite.all():
        bad = int(np.argmin(finite))
        raise BadInputError(f"vertex {bad} has a non-finite coordinate {pos[bad].tolist()}",
                            where)
    if mesh.n_triangles == 0:
        raise BadInputError("the mesh has no triangles", where)
    used = referenced_mask(mesh)
    big = float(np.abs(pos[used]).max())
    e = math.frexp(big)[1]                      # p * 2**-e lies in [-1, 1], exactly
    p = np.ldexp(pos, -e)
    lo_s, hi_s = p[used].min(axis=0), p[used].max(axis=0)
    centre_s = lo_s * 0.5 + hi_s * 0.5
    rel = p - centre_s
    d2 = np.einsum("ij,ij->i", rel[used], rel[used])
    reach_s = float(np.sqrt(np.max(d2)))
    if reach_s == 0:
        raise BadInputError("all vertices are equal: nothing to draw", where)
    unit_s = pow2_near(reach_s)
    q = rel / unit_s
    if not (np.abs(face_normals(q, mesh.triangles)) > 0).any():
        raise BadInputError("no triangle has a non-zero area (all vertices collinear): "
                            "nothing to draw", where)
    unit = float(np.ldexp(unit_s, e))
    if not math.isfinite(unit * 2.0):
        raise BadInputError(f"coordinates up to {big:.3g} overflow float64 once framed",
                            where)
    def back(x):
        return np.ldexp(x, e)

    return Normalised(q=q, unit=unit, unit_s=unit_s, reach=reach_s / unit_s,
                      centre=back(centre_s), lo=back(lo_s), hi=back(hi_s), lo_s=lo_s, hi_s=hi_s)


@dataclass
class PreparedMesh:
    """GPU-ready arrays, scale-free: ``positions_rel`` are relative to the bbox centre and
    divided by ``unit`` (a power of two near the framing radius, so they lie within 1.5
    whatever the model's extent); the renderer's model matrix multiplies by ``unit``.
    tc = positions_rel * box_scale + box_offset equals (p - lo) / max extent."""

    center: np.ndarray          # float64 (3,), model units
    lo: np.ndarray              # float64 (3,), model units
    hi: np.ndarray              # float64 (3,), model units
    radius: float               # the framing radius, model units
    positions_rel: np.ndarray   # float32 (V, 3): (p - center) / unit
    normals: np.ndarray         # float32 (V, 3)
    triangles: np.ndarray       # uint32 (T, 3)
    box_offset: np.ndarray    # float32 (3,)
    box_scale: float
    uvs: np.ndarray | None      # float32 (V, 2) or None
    name: str = "mesh"
    colors: np.ndarray | None = None   # float32 (V, 4) or None
    unit: float = 1.0           # model units per uploaded unit (a power of two)


def prepare_mesh(mesh: Mesh, where=None) -> PreparedMesh:
    """Validate, orient outward (as :func:`orient_outward`), centre and normalise a mesh
    (:func:`normalise`; ``where`` names it in errors). Normals supplied by the mesh are
    kept, made unit length by :func:`unit_normals` (triangles are still oriented);
    otherwise they come from vertex_normals."""
    for attr, width in (("normals", 3), ("uvs", 2)):
        arr = getattr(mesh, attr)
        if arr is not None and arr.shape != (mesh.n_vertices, width):
            raise BadInputError(f"{attr} have shape {arr.shape}, expected "
                                f"({mesh.n_vertices}, {width})", where)
    if mesh.n_vertices >= 2**32:
        raise BadInputError("too many vertices for uint32 indices", where)
    nm = normalise(mesh, where)
    tris = mesh.triangles
    if signed_volume(nm.q, tris) < 0:
        tris = tris[:, [0, 2, 1]]
    normals = unit_normals(mesh.normals) if mesh.normals is not None else vertex_normals(nm.q, tris)
    inv_ext = 1.0 / float(np.max(nm.hi_s - nm.lo_s))   # pre-scaled: finite
    centre_s = nm.lo_s * 0.5 + nm.hi_s * 0.5
    return PreparedMesh(
        center=nm.centre, lo=nm.lo, hi=nm.hi, radius=nm.reach * nm.unit,
        positions_rel=nm.q.astype(np.float32),
        normals=np.ascontiguousarray(normals, dtype=np.float32),
        triangles=np.ascontiguousarray(tris, dtype=np.uint32),
        box_offset=((centre_s - nm.lo_s) * inv_ext).astype(np.float32),
        box_scale=inv_ext * nm.unit_s,
        uvs=mesh.uvs, name=mesh.name, unit=nm.unit, colors=mesh.colors)


@dataclass
class TorusGrid:
    """float64 reference torus: positions/normals (V, 3), uvs (V, 2), uint32 triangles."""

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    triangles: np.ndarray


def _positive_finite(name: str, value) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise BadInputError(f"torus {name} must be finite and > 0, got {value!r}")
    return v


def _segments(name: str, value) -> int:
    try:
        n = operator.index(value)
    except TypeError:
        raise BadInputError(f"torus {name} must be an integer, got {value!r}") from None
    if n < 3:
        raise BadInputError(f"torus {name} must be >= 3, got {n}")
    return n


def torus_grid(R, r, n_psi, n_phi, tiles=(1.0, 1.0)) -> TorusGrid:
    """The torus layout the GPU compute shader must reproduce exactly.

    Vertex v(i, j) = j*(n_psi+1) + i for i in 0..n_psi (tube angle psi = 2 pi i/n_psi) and
    j in 0..n_phi (ring angle phi = 2 pi j/n_phi). Trig uses i % n_psi and j % n_phi so the
    seam rings repeat angle 0 bit-exactly; uv = (tiles[0] i/n_psi, tiles[1] j/n_phi) uses
    the unwrapped indices. Cell (i, j) -> triangles (a, d, c), (a, c, b) with a=v(i,j),
    b=v(i+1,j), c=v(i+1,j+1), d=v(i,j+1): CCW seen from outside.
    r >= R (self-intersecting spindle torus) is allowed; normals stay the analytic unit
    normal (cos psi cos phi, cos psi sin phi, sin psi), finite even where dP vanishes."""
    R = _positive_finite("R", R)
    r = _positive_finite("r", r)
    n_psi = _segments("n_psi", n_psi)
    n_phi = _segments("n_phi", n_phi)
    tu, tv = (float(x) for x in tiles)
    if not (math.isfinite(tu) and math.isfinite(tv)):
        raise BadInputError(f"torus tiles must be finite, got {tiles!r}")
    if (n_psi + 1) * (n_phi + 1) >= 2**32:
        raise BadInputError("torus has too many vertices for uint32 indices")

    i = np.tile(np.arange(n_psi + 1), n_phi + 1)
    j = np.repeat(np.arange(n_phi + 1), n_psi + 1)
    psi = 2.0 * np.pi * (i % n_psi) / n_psi
    phi = 2.0 * np.pi * (j % n_phi) / n_phi
    cps, sps, cph, sph = np.cos(psi), np.sin(psi), np.cos(phi), np.sin(phi)
    ring = R + r * cps
    positions = np.stack([ring * cph, ring * sph, r * sps], axis=1)
    normals = np.stack([cps * cph, cps * sph, sps], axis=1)
    uvs = np.stack([tu * i / n_psi, tv * j / n_phi], axis=1)

    ci, cj = np.meshgrid(np.arange(n_psi), np.arange(n_phi), indexing="xy")
    a = (cj * (n_psi + 1) + ci).ravel()
    b, d = a + 1, a + (n_psi + 1)
    c = d + 1
    tris = np.stack([np.stack([a, d, c], 1), np.stack([a, c, b], 1)], axis=1).reshape(-1, 3)
    return TorusGrid(positions, normals, uvs, tris.astype(np.uint32))


def torus_implicit_error(p, R, r) -> np.ndarray:
    """|sqrt((sqrt(x^2 + y^2) - R)^2 + z^2) - r| / r for points p (..., 3)."""
    p = np.asarray(p, dtype=np.float64)
    rho = np.hypot(p[..., 0], p[..., 1])
    return np.abs(np.hypot(rho - R, p[..., 2]) - r) / r


_prepared: "weakref.WeakKeyDictionary[Mesh, PreparedMesh]" = weakref.WeakKeyDictionary()


def prepared(mesh: Mesh) -> PreparedMesh:
    """:func:`prepare_mesh` of ``mesh``, computed once per mesh and kept while the mesh
    lives (weakly keyed: dropping the mesh drops its prepared arrays)."""
    prep = _prepared.get(mesh)
    if prep is None:
        prep = _prepared[mesh] = prepare_mesh(mesh)
    return prep
