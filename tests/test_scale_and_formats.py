"""Issue 30: PLY triangle strips and other face layouts load as triangles; export-cut
orients an inward-wound closed mesh before capping; mesh preparation normalises once, its
closedness test (no full sort of every edge) agrees with the old sort-based one, its
one-pass face work gives the old numbers bit for bit, and the uploaded arrays are not
kept beside the GPU buffers."""
import struct

import numpy as np
import pytest

from wgpu_tex.errors import BadInputError
from wgpu_tex.io.meshes import load_mesh
from wgpu_tex.scene import geometry
from wgpu_tex.scene.mesh import Mesh

from helpers import cube_mesh

# -- PLY triangle strips --------------------------------------------------------------

GRID = np.array([[x, y, 0.0] for y in range(3) for x in range(2)], float)   # v = x + 2y


def strip_ply(path, verts, rows, fmt="ascii", element="tristrips"):
    """A PLY of ``verts`` and one ``element`` row per strip in ``rows`` (-1 restarts)."""
    head = ["ply", f"format {fmt} 1.0", f"element vertex {len(verts)}", "property float x",
            "property float y", "property float z", f"element {element} {len(rows)}",
            "property list int int vertex_indices", "end_header"]
    if fmt == "ascii":
        body = [" ".join(f"{c:.9g}" for c in v) for v in verts]
        body += [" ".join(map(str, [len(r), *r])) for r in rows]
        data = ("\n".join(head + body) + "\n").encode()
    else:
        e = "<" if fmt == "binary_little_endian" else ">"
        data = ("\n".join(head) + "\n").encode()
        data += b"".join(struct.pack(e + "fff", *v) for v in verts)
        data += b"".join(struct.pack(e + "i", len(r)) + struct.pack(e + "i" * len(r), *r)
                         for r in rows)
    path.write_bytes(data)
    return path


# strip 0 1 2 3: (0 1 2), (2 1 3) (odd: wound back); restart; 2 3 4 5: (2 3 4), (4 3 5)
EXPECTED = [[0, 1, 2], [2, 1, 3], [2, 3, 4], [4, 3, 5]]
FORMATS = ["ascii", "binary_little_endian", "binary_big_endian"]


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("rows", [[[0, 1, 2, 3, -1, 2, 3, 4, 5]],        # one row, restart
                                  [[0, 1, 2, 3], [2, 3, 4, 5]],          # two rows
                                  [[0, 1, 2, 3, -1], [2, 3, 4, 5, -1]]], ids=["restart", "rows", "trailing"])
def test_tristrip_ply_loads_as_its_triangles(tmp_path, fmt, rows):
    mesh = load_mesh(strip_ply(tmp_path / "s.ply", GRID, rows, fmt))
    assert mesh.triangles.tolist() == EXPECTED
    np.testing.assert_array_equal(mesh.positions, GRID)
    # every triangle of the flat grid faces +z: the alternate winding was undone
    assert np.all(geometry.face_normals(mesh.positions, mesh.triangles)[:, 2] > 0)


@pytest.mark.parametrize("fmt", FORMATS)
def test_tristrip_degenerates_dropped_and_rows_of_differing_length(tmp_path, fmt):
    # a repeated index joins strips (its triangles have no area); the second row is shorter
    rows = [[0, 1, 2, 2, 3, 4, 5], [2, 3, 4]]
    mesh = load_mesh(strip_ply(tmp_path / "s.ply", GRID, rows, fmt))
    t = mesh.triangles
    assert t.tolist() == [[0, 1, 2], [3, 2, 4], [3, 4, 5], [2, 3, 4]]
    assert np.all((t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2]))


@pytest.mark.parametrize("fmt", FORMATS)
def test_tristrip_bad_index_names_file_element_and_index(tmp_path, fmt):
    path = strip_ply(tmp_path / "bad.ply", GRID, [[0, 1, 2], [0, 1, 2, 3, 9]], fmt)
    with pytest.raises(BadInputError) as err:
        load_mesh(path)
    text = str(err.value)
    assert "bad.ply" in text and "tristrips 1" in text and "index 9" in text


def _face_ply(path, verts, faces, fmt):
    head = ["ply", f"format {fmt} 1.0", f"element vertex {len(verts)}", "property float x",
            "property float y", "property float z", f"element face {len(faces)}",
            "property list uchar int vertex_indices", "end_header"]
    if fmt == "ascii":
        body = [" ".join(map(str, v)) for v in verts] + [" ".join(map(str, [len(f), *f]))
                                                          for f in faces]
        path.write_bytes(("\n".join(head + body) + "\n").encode())
    else:
        data = ("\n".join(head) + "\n").encode()
        data += b"".join(struct.pack("<fff", *v) for v in verts)
        data += b"".join(struct.pack("<B", len(f)) + struct.pack("<" + "i" * len(f), *f)
                         for f in faces)
        path.write_bytes(data)
    return path


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian"])
@pytest.mark.parametrize("faces,n_tris", [([[0, 1, 3, 5, 4]], 3),                 # pentagons
                                          ([[0, 1, 3, 5, 4, 2]] * 2, 8),          # hexagons
                                          ([[0, 1, 2], [2, 3, 5, 4]], 3),        # mixed sizes
                                          ([[0, 1, 2], [1, 3, 5, 4, 2]], 4)])
def test_polygon_faces_become_triangles(tmp_path, fmt, faces, n_tris):
    """Uniform polygons of five or more corners (trimesh keeps them as rows of five) and, in
    binary, rows of differing length (trimesh's binary reader refuses them) are fanned."""
    mesh = load_mesh(_face_ply(tmp_path / "p.ply", GRID, faces, fmt))
    assert mesh.n_triangles == n_tris
    area = np.linalg.norm(geometry.face_normals(mesh.positions, mesh.triangles), axis=1) / 2
    want = 0.0
    for f in faces:    # a polygon's area (the shoelace formula: these are flat, convex)
        xy = GRID[f][:, :2]
        want += 0.5 * abs(np.dot(xy[:, 0], np.roll(xy[:, 1], -1)) -
                          np.dot(xy[:, 1], np.roll(xy[:, 0], -1)))
    assert area.sum() == pytest.approx(want)
    # every triangle's corners are those of the polygon it came from
    used = {tuple(sorted(set(f))) for f in faces}
    assert all(any(set(t) <= set(u) for u in used) for t in mesh.triangles.tolist())


# -- export-cut on an inward-wound closed mesh ---------------------------------------

def test_export_cut_orients_an_inward_mesh_before_capping(tmp_path):
    pytest.importorskip("manifold3d")
    import trimesh
    from wgpu_tex.apps.export_cut import export_cut, merged
    for name, tm in (("box", trimesh.creation.box(extents=(2.0, 1.0, 1.5))),
                     ("torus", trimesh.creation.torus(1.0, 0.35))):
        inward = Mesh(tm.vertices, tm.faces[:, ::-1], name=name)
        whole = trimesh.Trimesh(inward.positions, inward.triangles, process=False)
        assert whole.volume < 0                                  # the case: faces inward
        n = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)
        halves = []
        for plane in ((*n, 0.1), (*-n, -0.1)):
            out = tmp_path / f"{name}_{len(halves)}.obj"
            export_cut(out, inward, [plane])
            half = trimesh.load(out, process=False, force="mesh")
            halves.append(half.volume)         # as written: outward means positive
            _, tris = merged(Mesh(half.vertices, half.faces))     # vt/vn split corners
            assert geometry.is_closed_oriented(tris)
        assert min(halves) > 0
        assert sum(halves) == pytest.approx(abs(whole.volume), rel=1e-6)


# -- preparation: normalise once, closedness, bit-identical one pass ------------------

def _old_is_closed_oriented(triangles) -> bool:
    """The sort-based implementation this replaces: the oracle."""
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if len(t) == 0 or int(t.max()) >= 2**31:
        return False
    a, b = t.reshape(-1), t[:, [1, 2, 0]].reshape(-1)
    if np.any(a == b):
        return False
    n = int(t.max()) + 1
    forward, backward = np.sort(a * n + b), np.sort(b * n + a)
    return bool(np.all(forward[1:] != forward[:-1]) and np.array_equal(forward, backward))


def _old_is_closed(triangles) -> bool:
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if len(t) == 0:
        return False
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def _old_boundary_edges(triangles) -> int:
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return int(np.count_nonzero(counts == 1))


def _variants(rng):
    import trimesh
    base = [trimesh.creation.icosphere(2).faces, trimesh.creation.torus(1, 0.3).faces,
            cube_mesh().triangles]
    for f in base:
        f = np.asarray(f, np.int64)
        yield "closed", f
        yield "inward", f[:, ::-1]
        yield "shuffled", rng.permuted(f[rng.permutation(len(f))], axis=1)   # mixed windings
        yield "open", np.delete(f, rng.integers(len(f)), axis=0)
        flip = f.copy()
        flip[: len(f) // 3] = flip[: len(f) // 3, ::-1]
        yield "mixed", flip
        yield "doubled", np.concatenate([f, f])                               # 4 per edge
        yield "doubled-inverse", np.concatenate([f, f[:, ::-1]])
        yield "degenerate", np.concatenate([f, [[0, 0, 1], [1, 0, 0]]])
        relabel = rng.permutation(int(f.max()) + 1)
        yield "relabelled", relabel[f]
    for _ in range(20):
        yield "random", rng.integers(0, 12, (rng.integers(1, 30), 3))


def test_closedness_matches_the_old_sort_based_oracle():
    rng = np.random.default_rng(30)
    seen = {True: 0, False: 0}
    for kind, t in _variants(rng):
        want = _old_is_closed_oriented(t)
        assert geometry.is_closed_oriented(t) == want, kind
        assert geometry.is_closed(t) == _old_is_closed(t), kind
        assert geometry.boundary_edge_count(t) == _old_boundary_edges(t), kind
        seen[want] += 1
    assert seen[True] >= 6 and seen[False] >= 20       # both answers exercised


def _old_prepare(mesh):
    """The old prepare_mesh arithmetic: positions, normals, triangles and the culling test."""
    old = geometry  # the parts unchanged in behaviour are called from the module itself
    nm = old.normalise(mesh)
    tris = mesh.triangles
    if old.signed_volume(nm.q, tris) < 0:
        tris = tris[:, [0, 2, 1]]
    fn = old.face_normals(nm.q, tris)
    idx = tris.ravel()
    w = np.repeat(fn, 3, axis=0)
    acc = np.stack([np.bincount(idx, weights=w[:, k], minlength=len(nm.q)) for k in range(3)],
                   axis=1)
    length = np.linalg.norm(acc, axis=1, keepdims=True)
    normals = np.divide(acc, length, out=np.zeros_like(acc), where=length > 0).astype(np.float32)
    pos = nm.q.astype(np.float32)
    t32 = tris.astype(np.uint32)
    closed = _old_is_closed_oriented(t32) and old.signed_volume(pos, t32) > 0
    return pos, normals, t32, closed


def test_one_pass_preparation_gives_the_old_arrays_bit_for_bit():
    import trimesh
    rng = np.random.default_rng(7)
    meshes = [Mesh(trimesh.creation.icosphere(3).vertices * 3 + 100,
                   trimesh.creation.icosphere(3).faces[:, ::-1]),          # inward, far off
              Mesh(trimesh.creation.torus(1, 0.3).vertices, trimesh.creation.torus(1, 0.3).faces),
              Mesh(rng.normal(size=(50, 3)), rng.integers(0, 50, (80, 3))),   # a jumble
              cube_mesh(1e-200), cube_mesh(1e200)]
    for mesh in meshes:
        prep = geometry.prepare_mesh(mesh)
        pos, normals, tris, closed = _old_prepare(mesh)
        assert prep.positions_rel.tobytes() == pos.tobytes()
        assert prep.normals.tobytes() == normals.tobytes()
        assert prep.triangles.tobytes() == tris.tobytes()
        assert prep.volume_positive() == (geometry.signed_volume(pos, tris) > 0)
        geometry._closed.pop(mesh, None)
        geometry._prepared[mesh] = prep
        assert geometry.closed_outward(mesh) == closed


def test_one_pass_face_work_equals_face_normals_and_signed_volume():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(1000, 3))
    t = rng.integers(0, 1000, (3 * geometry.FACE_CHUNK // 2 + 17, 3))   # spans chunks
    fn, det = geometry._faces_pass(q, t)
    assert fn.tobytes() == geometry.face_normals(q, t).tobytes()
    a, b, c = q[t[:, 0]], q[t[:, 1]], q[t[:, 2]]
    cr = np.cross(b, c)
    # a fixed order, (x + z) + y: einsum's order here, though einsum's own may vary with
    # the arrays' alignment, so against it only to rounding
    want = (a[:, 0] * cr[:, 0] + a[:, 2] * cr[:, 2]) + a[:, 1] * cr[:, 1]
    assert det.tobytes() == want.tobytes()
    ref = np.einsum("ij,ij->i", a, cr)
    assert np.all(np.abs(det - ref) <= 4 * np.spacing(np.abs(a * cr).sum(axis=1)))
    assert abs(float(det.sum() / 6.0) - geometry.signed_volume(q, t)) <= \
        1e-12 * float(np.abs(det).sum())


def test_loading_and_drawing_a_mesh_normalises_it_once(tmp_path, monkeypatch):
    import trimesh
    from wgpu_tex.io.meshes import save_mesh
    path = tmp_path / "ball.ply"
    ball = trimesh.creation.icosphere(3)
    save_mesh(path, Mesh(ball.vertices, ball.faces, name="ball"))
    calls = []
    real = geometry.normalise

    def counting(mesh, where=None, triangles=None):
        calls.append(where)
        return real(mesh, where, triangles)

    monkeypatch.setattr(geometry, "normalise", counting)
    mesh = load_mesh(path)                          # validated: prepared once, here
    assert len(calls) == 1 and str(path) in str(calls[0])
    prep = geometry.prepared(mesh)
    assert geometry.closed_outward(mesh)
    geometry.prepared(mesh)
    assert len(calls) == 1                          # drawing reuses it
    assert prep.positions_rel.shape == (len(ball.vertices), 3)


def test_uploaded_arrays_are_released_and_come_back_on_demand():
    import trimesh
    ball = trimesh.creation.icosphere(2)
    mesh = Mesh(ball.vertices, ball.faces)
    prep = geometry.prepared(mesh)
    want = prep.positions_rel.copy(), prep.normals.copy(), prep.triangles.copy()
    assert geometry.closed_outward(mesh)
    assert geometry.release_arrays(mesh, prep)
    assert not {"positions_rel", "normals", "triangles"} & set(vars(prep))   # dropped
    assert prep.unit > 0 and prep.radius > 0                                   # scalars kept
    assert geometry.closed_outward(mesh)                   # cached: no arrays needed
    assert not {"positions_rel", "normals", "triangles"} & set(vars(prep))
    for got, old in zip((prep.positions_rel, prep.normals, prep.triangles), want):
        assert got.tobytes() == old.tobytes()              # prepared again, the same
    # a prepared mesh that is not the cached one is left alone
    other = geometry.prepare_mesh(mesh)
    assert not geometry.release_arrays(mesh, other) and "positions_rel" in vars(other)


def test_renderer_keeps_no_prepared_copy_after_upload(renderer):
    import trimesh
    from wgpu_tex.api import make_object
    from wgpu_tex.scene.objects import Scene
    ball = trimesh.creation.icosphere(3)
    mesh = Mesh(ball.vertices, ball.faces, name="ball")
    obj = make_object("carve", mesh)
    scene = Scene(objects=[obj], size=(32, 32))
    renderer.render(scene)
    prep = geometry._prepared[obj.mesh]
    assert not {"positions_rel", "normals", "triangles"} & set(vars(prep))
    img = renderer.render(scene)                    # drawing again needs none of them
    assert not {"positions_rel", "normals", "triangles"} & set(vars(prep))
    assert img.shape[:2] == (32, 32)


def test_a_big_mesh_is_uploaded_in_its_own_submit(renderer, monkeypatch):
    from wgpu_tex.api import make_object
    from wgpu_tex.gpu import renderer as gpu_renderer
    from wgpu_tex.scene.objects import Scene
    flushed = []
    real = type(renderer).flush_uploads
    monkeypatch.setattr(type(renderer), "flush_uploads",
                        lambda self: (flushed.append(1), real(self))[1])
    for n, flushes in ((40, 0), (420, 1)):          # 3,200 and 352,800 faces
        mesh = _torus_grid_mesh(n)
        nbytes = 12 * (mesh.n_vertices * 2 + mesh.n_triangles)   # positions, normals, indices
        assert (nbytes >= gpu_renderer.FLUSH_UPLOAD_BYTES) == bool(flushes)
        renderer.render(Scene(objects=[make_object("carve", mesh)], size=(32, 32)))
        assert len(flushed) == flushes
        flushed.clear()


# -- closed by position: vertices split at seams welded before the edges are judged -------

def _seam_split(verts, faces, rng, share=0.5):
    """Each triangle's corners, for a random ``share`` of the triangles, moved to copies of
    their vertices appended at the end (the same positions: a UV-seam split)."""
    verts, faces = np.asarray(verts, np.float64), np.asarray(faces, np.int64).copy()
    pick = rng.random(len(faces)) < share
    n = len(verts)
    faces[pick] += n
    return np.concatenate([verts, verts]), faces


def _oracle_weld(verts, faces):
    """Welding by np.unique over rows of float32 positions (-0 as +0)."""
    p = np.asarray(verts, np.float32) + np.float32(0.0)
    _, first, inv = np.unique(p, axis=0, return_index=True, return_inverse=True)
    return first[inv.ravel()][np.asarray(faces)]


def test_weld_by_position_equals_the_unique_rows_oracle():
    import trimesh
    rng = np.random.default_rng(31)
    ball = trimesh.creation.icosphere(2)
    v, f = _seam_split(ball.vertices, ball.faces, rng)
    v[0] = [0.0, -0.0, 1.0]
    v[len(ball.vertices)] = [-0.0, 0.0, 1.0]          # -0 and +0: the same position
    lattice = np.stack(np.meshgrid(*[np.arange(6.0)] * 3), -1).reshape(-1, 3)
    lattice = np.concatenate([lattice, lattice[::-1], lattice[::5]])   # many equal x, y
    many = rng.normal(size=(20000, 3))
    many[rng.integers(0, 20000, 3000)] = many[rng.integers(0, 20000, 3000)]  # some shared
    cases = ((v, f), (lattice, rng.integers(0, len(lattice), (400, 3))),
             (many, rng.integers(0, 20000, (30000, 3))))
    for verts, faces in cases:
        got = geometry.weld_by_position(verts, faces)
        want = _oracle_weld(verts, faces)
        assert np.array_equal(got, want)
    # no two positions alike: the triangles themselves come back (nothing to judge again)
    assert geometry.weld_by_position(ball.vertices, ball.faces) is ball.faces


def test_seam_split_closed_mesh_is_closed_outward_and_open_stays_open():
    import trimesh
    rng = np.random.default_rng(32)
    ball = trimesh.creation.icosphere(3)
    v, f = _seam_split(ball.vertices, ball.faces, rng)
    assert not geometry.is_closed_oriented(f)                  # by index: open at seams
    assert geometry.closed_outward(Mesh(v, f))                 # by position: closed
    assert not geometry.closed_outward(Mesh(v, np.delete(f, 7, axis=0)))     # a hole
    mixed = f.copy()
    mixed[:5] = mixed[:5, ::-1]                                # windings disagree
    assert not geometry.closed_outward(Mesh(v, mixed))
    nudged = v.copy()
    nudged[len(ball.vertices):] += 1e-3                        # near, not equal: open
    assert not geometry.closed_outward(Mesh(nudged, f))


def test_builtin_crate_is_closed_by_position():
    from wgpu_tex.api import builtin_mesh
    crate = builtin_mesh("crate")
    prep = geometry.prepared(crate)
    assert not geometry.is_closed_oriented(prep.triangles)     # 24 vertices, split per face
    assert geometry.closed_outward(crate)


def _torus_grid_mesh(n=200):
    grid = geometry.torus_grid(1.0, 0.3, n, n)     # 2 n^2 faces, in their vertices' order
    return Mesh(grid.positions, grid.triangles.astype(np.int64), name="grid")


def _rows(t):
    t = np.asarray(t)
    return t[np.lexsort(t.T[::-1])]


def test_faces_in_random_order_are_prepared_in_their_vertices_order():
    ordered = _torus_grid_mesh()
    rng = np.random.default_rng(30)
    shuffled = Mesh(ordered.positions, ordered.triangles[rng.permutation(ordered.n_triangles)],
                    name="shuffled")
    assert geometry.coherent_order(ordered.triangles, ordered.n_vertices) is None
    order = geometry.coherent_order(shuffled.triangles, shuffled.n_vertices)
    assert sorted(order) == list(range(shuffled.n_triangles))
    assert np.all(np.diff(shuffled.triangles[order].min(axis=1)) >= 0)
    # a small mesh keeps the order given, however it jumps
    small = shuffled.triangles[:geometry.COHERENT_MIN_TRIANGLES - 1]
    assert geometry.coherent_order(small, shuffled.n_vertices) is None
    a, b = geometry.prepare_mesh(ordered), geometry.prepare_mesh(shuffled)
    assert np.array_equal(_rows(a.triangles), _rows(b.triangles))      # the same triangles
    assert not np.array_equal(b.triangles, shuffled.triangles.astype(np.uint32))
    assert np.all(np.diff(b.triangles.min(axis=1).astype(np.int64)) >= 0)
    assert np.abs(a.normals - b.normals).max() < 1e-6                  # summed in another order
    assert a.positions_rel.tobytes() == b.positions_rel.tobytes()
    assert abs(a.volume6 - b.volume6) <= 1e-9 * abs(a.volume6)
    assert geometry.closed_outward(ordered) and geometry.closed_outward(shuffled)


@pytest.mark.gpu
def test_a_mesh_with_faces_in_random_order_draws_as_in_order(renderer):
    import wgpu_tex
    ordered = _torus_grid_mesh()
    rng = np.random.default_rng(31)
    shuffled = Mesh(ordered.positions, ordered.triangles[rng.permutation(ordered.n_triangles)],
                    name="shuffled")
    imgs = [renderer.render(wgpu_tex.make_scene(
        wgpu_tex.make_objects("carve", m, rotate=(30, 40, 10)), size=128)) for m in (ordered, shuffled)]
    differ = (np.abs(imgs[0].astype(int) - imgs[1].astype(int)).max(-1) > 1).mean()
    background = imgs[0][0, 0]
    assert (np.abs(imgs[0].astype(int) - background).max(-1) > 8).mean() > 0.2   # drawn
    assert differ <= 0.001, differ
