"""CPU geometry: bounding boxes, solid-carving transform, normals, orientation, the
GPU-ready PreparedMesh, and the float64 reference torus the compute shader must match.

All arithmetic is vectorised float64 numpy; only PreparedMesh holds float32 arrays.
"""
from __future__ import annotations

import math
import weakref
import operator
from dataclasses import dataclass, field

import numpy as np

from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.mesh import Mesh


def column_box(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) of each column of ``p`` (V, 3): the same as ``p.min(axis=0)`` (min and
    max are exact in any order), a column at a time (~10x faster on a (V, 3) array)."""
    return (np.array([p[:, k].min() for k in range(p.shape[1])]),
            np.array([p[:, k].max() for k in range(p.shape[1])]))


def row_lengths(v: np.ndarray) -> np.ndarray:
    """float64 (V, 1) Euclidean length of each row of ``v`` (V, 3): the sum of squares in
    the order ``np.linalg.norm(v, axis=1)`` adds them (((x * x) + y * y) + z * z), so the
    same lengths bit for bit, without its ~10x slower reduction over a short axis."""
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    s = x * x
    s += y * y
    s += z * z
    return np.sqrt(s, out=s).reshape(-1, 1)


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
    return column_box(mesh.positions[referenced_mask(mesh)])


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


def vertex_normals(positions, triangles, face_n=None) -> np.ndarray:
    """float32 (V, 3): normalised area-weighted sum of adjacent face normals.
    Vertices whose sum is zero (unreferenced, or touching only degenerate faces) get
    (0, 0, 0); the shaders normalise with a safe fallback, so this is documented, not fixed.
    ``face_n``: the triangles' :func:`face_normals`, when already computed."""
    p = np.asarray(positions, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    fn = face_normals(p, t) if face_n is None else face_n
    idx = t.ravel()
    # one component at a time, each face's value at its three corners (as np.repeat, into
    # one buffer reused: a broadcast copy is ~5x faster than np.repeat here); the same
    # weights in the same order, so the same sums bit for bit
    w = np.empty(len(idx), np.float64)
    acc = np.empty((len(p), 3), np.float64)
    for k in range(3):
        w.reshape(-1, 3)[:] = fn[:, k:k + 1]
        acc[:, k] = np.bincount(idx, weights=w, minlength=len(p))
    del w
    length = row_lengths(acc)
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


def _undirected_keys(t: np.ndarray, n: int) -> np.ndarray:
    """int64 key min * n + max of each edge (a, b), (b, c), (c, a) of the triangles."""
    a, b = t.reshape(-1), t[:, [1, 2, 0]].reshape(-1)
    return np.minimum(a, b) * n + np.maximum(a, b)


def edge_use_counts(triangles) -> np.ndarray:
    """How many triangles use each undirected edge (one entry per distinct edge, in no
    particular order): one sort of packed int64 keys, not a row-wise unique."""
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if len(t) == 0:
        return np.zeros(0, np.int64)
    n = int(t.max()) + 1
    if n >= 2**31:     # the key would overflow: rows, as before
        edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
        return np.unique(edges, axis=0, return_counts=True)[1]
    keys = np.sort(_undirected_keys(t, n), kind="stable")   # see is_closed_oriented
    starts = np.flatnonzero(np.concatenate(([True], keys[1:] != keys[:-1])))
    return np.diff(np.append(starts, len(keys)))


def boundary_edge_count(triangles) -> int:
    """How many undirected edges are used by one triangle only (0 for a closed mesh)."""
    return int(np.count_nonzero(edge_use_counts(triangles) == 1))


def is_closed(triangles) -> bool:
    """True when every undirected edge is shared by exactly two triangles (False if empty)."""
    counts = edge_use_counts(triangles)
    return bool(len(counts) and np.all(counts == 2))


def is_closed_oriented(triangles) -> bool:
    """True when every directed edge (a, b) of the triangles' windings occurs exactly once
    and so does its reverse (b, a): closed, and every pair of neighbours wound alike
    (False if empty, or with a degenerate edge).

    A linear-time rejection first (as many edges running up in index as down), then one
    in-place sort of each half: the edges (a, b) with a < b, and the reversed (b, a) of
    those with a > b, must be the same strictly increasing keys a * n + b. Made column
    pair by column pair from the triangles as they are (no int64 copy of the whole array,
    no gathered copy of its edges): the memory is the two halves' keys."""
    t = np.asarray(triangles)
    if t.dtype.kind not in "iu":
        t = t.astype(np.int64)
    t = t.reshape(-1, 3)
    if len(t) == 0 or int(t.max()) >= 2**31 or int(t.min()) < 0:
        return False
    n = int(t.max()) + 1
    cols = [t[:, 0], t[:, 1], t[:, 2]]
    pairs = [(cols[0], cols[1]), (cols[1], cols[2]), (cols[2], cols[0])]
    ups = [x < y for x, y in pairs]
    n_up = sum(int(np.count_nonzero(u)) for u in ups)
    if 2 * n_up != 3 * len(t) or any(np.any(x == y) for x, y in pairs):
        return False

    def keys(lo_first: bool) -> np.ndarray:
        out = np.empty(n_up, np.int64)
        at = 0
        for (x, y), up in zip(pairs, ups):
            sel = up if lo_first else ~up
            lo, hi = (x[sel], y[sel]) if lo_first else (y[sel], x[sel])
            k = len(lo)
            seg = out[at:at + k]
            np.multiply(lo, n, out=seg, dtype=np.int64, casting="unsafe")
            seg += hi
            at += k
        # timsort: the same sorted keys as quicksort, as fast on shuffled faces (measured:
        # 0.91 s against 0.89 s for 6 M keys) and ~25x faster where the faces come in
        # vertex order (grids, subdivisions, marching cubes: long ascending runs)
        out.sort(kind="stable")
        return out

    forward = keys(True)
    if not np.all(forward[1:] != forward[:-1]):
        return False
    return bool(np.array_equal(forward, keys(False)))


_closed: "weakref.WeakKeyDictionary[Mesh, bool]" = weakref.WeakKeyDictionary()


def weld_by_position(positions, triangles) -> np.ndarray:
    """``triangles`` with each vertex index replaced by that of the first vertex with the
    same float32 position (x, y, z bit for bit, -0 as +0): vertices split at UV or normal
    seams become one; ``triangles`` itself when no two vertices share a position.

    Equal positions hash alike, so only the vertices whose hash bucket (of ~4 per vertex)
    holds more than one are sorted (one stable lexsort of their bits: a fifth of them, not
    all): the same result as sorting all, at a fraction of the cost."""
    p = np.asarray(positions, dtype=np.float32).reshape(-1, 3) + np.float32(0.0)  # -0 -> +0
    bits = p.view(np.uint32)
    n = len(p)
    if n < 2:
        return triangles
    shift = np.uint64(64 - max(2, int(n - 1).bit_length() + 2))     # 2**k >= 4 n buckets
    h = bits[:, 0].astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)
    h ^= bits[:, 1].astype(np.uint64) * np.uint64(0xC2B2AE3D27D4EB4F)
    h ^= bits[:, 2].astype(np.uint64) * np.uint64(0x165667B19E3779F9)
    h *= np.uint64(0xFF51AFD7ED558CCD)
    h >>= shift
    counts = np.bincount(h.astype(np.intp))
    cand = np.flatnonzero(counts[h] > 1)           # ascending: any shared position is here
    del h, counts
    if len(cand) == 0:
        return triangles
    cb = bits[cand]
    order = np.lexsort((cb[:, 2], cb[:, 1], cb[:, 0]))
    s = cb[order]
    new = np.empty(len(s), bool)
    new[:1] = True
    np.any(s[1:] != s[:-1], axis=1, out=new[1:])
    if new.all():
        return triangles
    first = cand[order[np.flatnonzero(new)]]      # stable: the lowest index of each run
    canon = np.arange(n, dtype=np.int64)
    canon[cand[order]] = first[np.cumsum(new) - 1]
    return canon[np.asarray(triangles)]


def closed_outward(mesh: Mesh) -> bool:
    """Whether ``mesh`` as drawn (:func:`prepared`: wound counter-clockwise from outside
    when its volume says so) is closed and consistently wound with a positive volume: from
    outside, then, no back face can show. Closed by position: where the indices leave
    edges open, the check is repeated on the triangles welded by exact float32 position
    (:func:`weld_by_position`), so a closed surface split at UV seams counts. Computed
    once per mesh."""
    found = _closed.get(mesh)
    if found is None:
        prep = prepared(mesh)
        found = is_closed_oriented(prep.triangles)
        if not found:
            welded = weld_by_position(prep.positions_rel, prep.triangles)
            found = welded is not prep.triangles and is_closed_oriented(welded)
        if found:
            found = prep.volume_positive()
        _closed[mesh] = found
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
    face_n: np.ndarray | None = None    # float64 (T, 3): face_normals(q, triangles)
    det: np.ndarray | None = None       # float64 (T,): det(a, b, c) of each triangle in q


FACE_CHUNK = 1 << 17   # triangles per step of the one pass over the faces


def _faces_pass(q: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(face_normals(q, tris), det(a, b, c) per triangle) in one pass over the triangles,
    chunk by chunk (the gathered corners stay small), component by component on contiguous
    columns: the products and differences of :func:`face_normals`' np.cross, so the
    same normals bit for bit; the det's three terms in the fixed order (x + z) + y (as
    :func:`signed_volume`'s einsum sums them here, to rounding wherever it does not)."""
    fn = np.empty((len(tris), 3), np.float64)
    det = np.empty(len(tris), np.float64)
    qx, qy, qz = (np.ascontiguousarray(q[:, k]) for k in range(3))
    for s in range(0, len(tris), FACE_CHUNK):
        t = tris[s:s + FACE_CHUNK]
        i0, i1, i2 = t[:, 0], t[:, 1], t[:, 2]
        a0, a1, a2 = qx[i0], qy[i0], qz[i0]
        b0, b1, b2 = qx[i1], qy[i1], qz[i1]
        c0, c1, c2 = qx[i2], qy[i2], qz[i2]
        d = a0 * (b1 * c2 - b2 * c1)            # a . (b x c): (x + z) + y
        d += a2 * (b0 * c1 - b1 * c0)
        d += a1 * (b2 * c0 - b0 * c2)
        det[s:s + FACE_CHUNK] = d
        u0, u1, u2 = b0 - a0, b1 - a1, b2 - a2
        v0, v1, v2 = c0 - a0, c1 - a1, c2 - a2
        f = fn[s:s + FACE_CHUNK]
        f[:, 0] = u1 * v2 - u2 * v1
        f[:, 1] = u2 * v0 - u0 * v2
        f[:, 2] = u0 * v1 - u1 * v0
    return fn, det


def normalise(mesh: Mesh, where=None, triangles=None) -> Normalised:
    """Normalise ``mesh`` in float64 before anything reaches float32: the positions are
    first scaled by a power of two into [-1, 1] (exact), centred on the bounding box of
    the referenced vertices and divided by ``unit``, the power of two nearest the framing
    radius (the bounding sphere about the box centre). Powers of two keep ordinary meshes
    bit for bit what they were (float32(q) == float32(p - centre) / unit), and any finite
    extent (1e-300 .. 1e300) reaches the GPU as numbers near 1. Refuses, naming ``where``
    (a path; default the mesh's name): no triangles, non-finite coordinates, a framing
    radius beyond float64, and meshes with no triangle of non-zero area. ``triangles``:
    the mesh's triangles in another order (the face pass's ``face_n`` and ``det`` follow
    it), default ``mesh.triangles``."""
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
    every = bool(used.all())            # the usual case: no copies of the used rows

    def sel(x):
        return x if every else x[used]

    used_pos = sel(pos)
    big = max(float(used_pos.max()), -float(used_pos.min()))   # max |p|, no |p| copy
    del used_pos
    e = math.frexp(big)[1]                      # p * 2**-e lies in [-1, 1], exactly
    p = np.ldexp(pos, -e)
    lo_s, hi_s = column_box(sel(p))
    centre_s = lo_s * 0.5 + hi_s * 0.5
    rel = p
    rel -= centre_s                              # in place: p is not needed any more
    del p
    r_used = sel(rel)
    d2 = np.einsum("ij,ij->i", r_used, r_used)
    del r_used
    reach_s = float(np.sqrt(np.max(d2)))
    del d2
    if reach_s == 0:
        raise BadInputError("all vertices are equal: nothing to draw", where)
    unit_s = pow2_near(reach_s)
    q = rel
    q /= unit_s
    del rel
    face_n, det = _faces_pass(q, mesh.triangles if triangles is None else triangles)
    if not face_n.any():
        raise BadInputError("no triangle has a non-zero area (all vertices collinear): "
                            "nothing to draw", where)
    unit = float(np.ldexp(unit_s, e))
    if not math.isfinite(unit * 2.0):
        raise BadInputError(f"coordinates up to {big:.3g} overflow float64 once framed",
                            where)
    def back(x):
        return np.ldexp(x, e)

    return Normalised(q=q, unit=unit, unit_s=unit_s, reach=reach_s / unit_s,
                      centre=back(centre_s), lo=back(lo_s), hi=back(hi_s), lo_s=lo_s, hi_s=hi_s,
                      face_n=face_n, det=det)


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
    # 6 x the signed volume of the oriented triangles in the float64 positions, and the
    # bound past which its sign is the float32 positions' (None: no bound known)
    volume6: float = 0.0
    volume6_bound: float | None = None
    source: object = field(default=None, repr=False, compare=False)  # weakref to the Mesh

    def volume_positive(self) -> bool:
        """signed_volume(positions_rel, triangles) > 0: the float64 volume's sign where it
        is far enough from 0 for float32 rounding of the positions not to change it
        (|det| changes by at most 3 * 2**-24 |a| |b| |c| per triangle, |q| < 1.5)."""
        if self.volume6_bound is not None and abs(self.volume6) > self.volume6_bound:
            return self.volume6 > 0
        return signed_volume(self.positions_rel, self.triangles) > 0

    def __getattr__(self, name):
        # the GPU arrays after release_arrays(): prepared again from the mesh, on demand
        if name in _RELEASABLE and self.__dict__.get("source") is not None:
            mesh = self.__dict__["source"]()
            if mesh is not None:
                again = prepare_mesh(mesh)
                for key in _RELEASABLE:
                    self.__dict__[key] = getattr(again, key)
                return self.__dict__[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


_RELEASABLE = ("positions_rel", "normals", "triangles")


def release_arrays(mesh: Mesh, prep: PreparedMesh) -> bool:
    """Drop ``prep``'s GPU arrays (positions, normals, triangles) once they are uploaded,
    when ``prep`` is ``mesh``'s cached :func:`prepared`: no second copy of the mesh stays
    alive beside the GPU buffers. Its scalars stay; the arrays are prepared again from the
    mesh if anything reads them later. True if they were dropped."""
    if _prepared.get(mesh) is not prep or prep.source is None:
        return False
    for key in _RELEASABLE:
        prep.__dict__.pop(key, None)
    return True


COHERENT_MIN_TRIANGLES = 1 << 16   # below this many faces, their order costs little


def coherent_order(triangles: np.ndarray, n_vertices: int) -> np.ndarray | None:
    """A new order of the faces, by their lowest vertex index (stable), when the given
    order jumps about; None when it does not (or the mesh is small), which is every mesh
    whose faces follow its vertices (grids, subdivisions, scans in scan order, most
    exporters; the Stanford bunny's scan order: 4 %; trimesh's icospheres: 5-20 %, where
    sorting measured no faster). "Jumps about": the median step between consecutive
    faces' lowest indices is over 25 % of the vertex count, on an even sample of 65,536
    steps (faces in random order: 1 - 1/sqrt(2), about 29 %). Faces in random order cost
    up to 2x in the passes over them (the gathers of the face pass and the normals, the
    closedness sorts, lavapipe's vertex fetch and binning; bench/README.md "Scale"), and
    one stable argsort restores the order the vertices have. Only the drawing order
    changes: the same triangles."""
    t = triangles
    if len(t) < COHERENT_MIN_TRIANGLES:
        return None
    lowest = np.minimum(np.minimum(t[:, 0], t[:, 1]), t[:, 2])
    step = np.abs(np.diff(lowest))
    # the median of an even sample of the steps (numpy's selection on millions of steps
    # that are mostly equal takes ~1 s; on 65,536 of them, ~1 ms)
    if float(np.median(step[::max(1, len(step) // 65536)])) <= 0.25 * n_vertices:
        return None
    return np.argsort(lowest, kind="stable")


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
    tris = mesh.triangles
    order = coherent_order(tris, mesh.n_vertices)
    if order is not None:
        tris = tris[order]
    nm = normalise(mesh, where, tris)
    det_sum = nm.det.sum()
    nm.det = None
    flip = float(det_sum / 6.0) < 0            # signed_volume(nm.q, tris) < 0
    face_n = nm.face_n
    nm.face_n = None
    if flip:
        tris = tris[:, [0, 2, 1]]
        face_n = np.subtract(0.0, face_n, out=face_n)   # face_normals of the flipped: exact
        det_sum = -det_sum
    if mesh.normals is not None:
        normals = unit_normals(mesh.normals)
    else:
        normals = vertex_normals(nm.q, tris, face_n=face_n)
    del face_n
    inv_ext = 1.0 / float(np.max(nm.hi_s - nm.lo_s))   # pre-scaled: finite
    centre_s = nm.lo_s * 0.5 + nm.hi_s * 0.5
    # per triangle float32 rounding moves det by <= 3 * 2**-24 * 1.5**3 (~6.1e-7): 1e-6
    # each, with room for float64 summation; only where every vertex is framed (|q| < 1.5)
    bound = 1e-6 * len(tris) if mesh.frame is None else None
    return PreparedMesh(
        center=nm.centre, lo=nm.lo, hi=nm.hi, radius=nm.reach * nm.unit,
        positions_rel=nm.q.astype(np.float32),
        normals=np.ascontiguousarray(normals, dtype=np.float32),
        triangles=np.ascontiguousarray(tris, dtype=np.uint32),
        box_offset=((centre_s - nm.lo_s) * inv_ext).astype(np.float32),
        box_scale=inv_ext * nm.unit_s,
        uvs=mesh.uvs, name=mesh.name, unit=nm.unit, colors=mesh.colors,
        volume6=float(det_sum), volume6_bound=bound, source=weakref.ref(mesh))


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


def prepared(mesh: Mesh, where=None) -> PreparedMesh:
    """:func:`prepare_mesh` of ``mesh`` (``where`` names it in errors), computed once per
    mesh and kept while the mesh lives (weakly keyed: dropping the mesh drops its prepared
    arrays; :func:`release_arrays` drops them once uploaded)."""
    prep = _prepared.get(mesh)
    if prep is None:
        prep = _prepared[mesh] = prepare_mesh(mesh, where)
    return prep
