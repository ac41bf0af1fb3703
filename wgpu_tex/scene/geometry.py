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
    """Bool (V,): True for vertices used by at least one triangle."""
    _check_indices(mesh.triangles, mesh.n_vertices)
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


@dataclass
class PreparedMesh:
    """GPU-ready arrays, relative to the bbox centre (float32 keeps precision far away).
    tc = positions_rel * box_scale + box_offset equals (p - lo) / max extent."""

    center: np.ndarray          # float64 (3,)
    lo: np.ndarray              # float64 (3,)
    hi: np.ndarray              # float64 (3,)
    radius: float               # half the bbox diagonal, 1.0 for a single point
    positions_rel: np.ndarray   # float32 (V, 3)
    normals: np.ndarray         # float32 (V, 3)
    triangles: np.ndarray       # uint32 (T, 3)
    box_offset: np.ndarray    # float32 (3,)
    box_scale: float
    uvs: np.ndarray | None      # float32 (V, 2) or None
    name: str = "mesh"


def prepare_mesh(mesh: Mesh) -> PreparedMesh:
    """Validate, orient outward and centre a mesh. Normals supplied by the mesh are kept,
    made unit length by :func:`unit_normals` (triangles are still oriented); otherwise they
    come from vertex_normals."""
    if not np.all(np.isfinite(mesh.positions)):
        bad = int(np.argmax(~np.all(np.isfinite(mesh.positions), axis=1)))
        raise BadInputError(f"vertex {bad} has a non-finite position", position=f"vertex {bad}")
    for attr, width in (("normals", 3), ("uvs", 2)):
        arr = getattr(mesh, attr)
        if arr is not None and arr.shape != (mesh.n_vertices, width):
            raise BadInputError(f"{attr} have shape {arr.shape}, expected "
                                f"({mesh.n_vertices}, {width})")
    if mesh.n_vertices >= 2**32:
        raise BadInputError("too many vertices for uint32 indices")
    oriented = orient_outward(mesh)           # validates triangles, indices and bbox
    lo, hi = bounding_box(mesh)
    center = (lo + hi) * 0.5
    used = mesh.positions[referenced_mask(mesh)] - center
    # the framing radius: the bounding sphere about the box centre (tighter than the box's
    # half-diagonal, and still enclosing the model under any rotation about the centre)
    reach = float(np.sqrt(np.max(np.einsum("ij,ij->i", used, used))))
    offset, scale = unit_box_transform(lo, hi)
    normals = unit_normals(mesh.normals) if mesh.normals is not None else oriented.normals
    return PreparedMesh(
        center=center, lo=lo, hi=hi, radius=reach if reach > 0 else 1.0,
        positions_rel=(mesh.positions - center).astype(np.float32),
        normals=np.ascontiguousarray(normals, dtype=np.float32),
        triangles=oriented.triangles.astype(np.uint32),
        box_offset=((center - offset) * scale).astype(np.float32),
        box_scale=float(scale), uvs=mesh.uvs, name=mesh.name)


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
