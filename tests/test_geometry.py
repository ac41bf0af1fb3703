"""Tests for wgpu_tex.scene.geometry: bbox, carving, normals, orientation, PreparedMesh, torus."""
import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.geometry import (
    bounding_box, unit_box_coords, unit_box_transform, face_normals, is_closed, orient_outward,
    prepare_mesh, referenced_mask, signed_volume, torus_grid, torus_implicit_error,
    vertex_normals,
)
from wgpu_tex.scene.mesh import Mesh

TETRA_POS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
TETRA_TRI = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])  # CCW from outside


def load_t(path):
    """Tiny local .t parser: 'T V', T index triples, V positions."""
    tok = open(path).read().split()
    nt, nv = int(tok[0]), int(tok[1])
    tri = np.array(tok[2:2 + 3 * nt], dtype=np.int64).reshape(nt, 3)
    pos = np.array(tok[2 + 3 * nt:2 + 3 * nt + 3 * nv], dtype=np.float64).reshape(nv, 3)
    return Mesh(pos, tri, name=path.stem)


def tetra(offset=(0.0, 0.0, 0.0)):
    return Mesh(TETRA_POS + np.asarray(offset), TETRA_TRI.copy(), name="tetra")


def angle_deg(u, v):
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(u * v, axis=1), -1, 1)))


def test_bbox_ignores_unreferenced_vertices():
    pos = np.vstack([TETRA_POS, [[100, -50, 7], [np.nan, 0, 0]]])
    m = Mesh(pos, TETRA_TRI)
    assert referenced_mask(m).tolist() == [True] * 4 + [False] * 2
    lo, hi = bounding_box(m)
    np.testing.assert_array_equal(lo, [0, 0, 0])
    np.testing.assert_array_equal(hi, [1, 1, 1])


def test_bbox_bunny_unreferenced(shared_data):
    m = load_t(shared_data / "models" / "bunny.t")
    used = m.positions[np.unique(m.triangles)]
    lo, hi = bounding_box(m)
    np.testing.assert_array_equal(lo, used.min(0))
    np.testing.assert_array_equal(hi, used.max(0))


def test_unit_box_coords_formula():
    rng = np.random.default_rng(1)
    p = rng.normal(size=(50, 3)) * [3, 1, 0.5] + [10, -4, 2]
    lo, hi = p.min(0), p.max(0)
    tc = unit_box_coords(p, lo, hi)
    np.testing.assert_allclose(tc, (p - lo) / np.max(hi - lo), rtol=0, atol=1e-15)
    assert tc.min() >= 0 and tc.max() <= 1
    assert np.isclose(tc.max(), 1.0, rtol=0, atol=1e-15)
    assert np.count_nonzero(np.isclose(tc.max(0), 1.0, atol=1e-15)) == 1
    offset, scale = unit_box_transform(lo, hi)
    np.testing.assert_array_equal(offset, lo)
    assert scale == 1.0 / np.max(hi - lo)


def test_carve_single_point():
    offset, scale = unit_box_transform([1, 2, 3], [1, 2, 3])
    assert scale == 1.0
    with pytest.raises(BadInputError, match="all vertices are equal"):
        prepare_mesh(Mesh(np.full((3, 3), 5.0), [[0, 1, 2]]))


def test_face_and_vertex_normals():
    fn = face_normals(TETRA_POS, TETRA_TRI)
    np.testing.assert_allclose(np.linalg.norm(fn, axis=1)[:3], [1, 1, 1])  # 2 * area 0.5
    fnu = face_normals(TETRA_POS, [[0, 1, 1]] + TETRA_TRI.tolist(), normalize=True)
    np.testing.assert_array_equal(fnu[0], [0, 0, 0])
    np.testing.assert_allclose(np.linalg.norm(fnu[1:], axis=1), 1)
    pos = np.vstack([TETRA_POS, [[9, 9, 9]]])
    vn = vertex_normals(pos, TETRA_TRI)
    assert vn.dtype == np.float32 and vn.shape == (5, 3)
    np.testing.assert_array_equal(vn[4], [0, 0, 0])
    np.testing.assert_allclose(vn[0], -np.ones(3) / np.sqrt(3), rtol=1e-6)


def test_sphere_normals_radial(shared_data):
    m = orient_outward(load_t(shared_data / "models" / "sphere.t"))
    assert np.max(angle_deg(m.normals.astype(float), m.positions)) < 2.0
    pm = prepare_mesh(load_t(shared_data / "models" / "sphere.t"))
    assert np.max(angle_deg(pm.normals.astype(float), pm.positions_rel.astype(float))) < 2.0


def test_orient_outward(shared_data):
    sphere = load_t(shared_data / "models" / "sphere.t")
    assert is_closed(sphere.triangles)
    assert signed_volume(sphere.positions, sphere.triangles) < 0
    fixed = orient_outward(sphere)
    assert signed_volume(fixed.positions, fixed.triangles) > 0
    np.testing.assert_array_equal(fixed.triangles, sphere.triangles[:, [0, 2, 1]])
    for name in ("shark.t", "galleon.t", "bunny.t"):
        m = orient_outward(load_t(shared_data / "models" / name))
        assert signed_volume(m.positions, m.triangles) > 0, name
    t = tetra()
    assert is_closed(t.triangles) and signed_volume(t.positions, t.triangles) > 0
    np.testing.assert_array_equal(orient_outward(t).triangles, TETRA_TRI)
    assert not is_closed(TETRA_TRI[:3])


@pytest.mark.parametrize("shift", [1e6, 1e7])
def test_translation_precision(shared_data, shift):
    base = load_t(shared_data / "models" / "shark.t")
    base.positions /= 75.0  # about unit size
    far = Mesh(base.positions + np.array([shift, -shift, 0.5 * shift]), base.triangles)
    a, b = prepare_mesh(base), prepare_mesh(far)
    assert np.max(np.abs(a.positions_rel - b.positions_rel)) < 1e-6
    tc_a = a.positions_rel * np.float32(a.box_scale) + a.box_offset
    tc_b = b.positions_rel * np.float32(b.box_scale) + b.box_offset
    assert tc_b.dtype == np.float32
    assert np.max(np.abs(tc_a - tc_b)) < 1e-6
    exact = unit_box_coords(base.positions, *bounding_box(base))
    assert np.max(np.abs(tc_b - exact)) < 1e-6
    np.testing.assert_allclose(a.normals, b.normals, rtol=0, atol=1e-5)  # input rounding


def test_prepare_mesh_fields():
    pm = prepare_mesh(Mesh(TETRA_POS * 2 + 3, TETRA_TRI[:, [0, 2, 1]],
                           uvs=np.zeros((4, 2))))
    assert pm.positions_rel.dtype == np.float32 and pm.triangles.dtype == np.uint32
    assert pm.box_offset.dtype == np.float32 and isinstance(pm.box_scale, float)
    np.testing.assert_array_equal(pm.center, [4, 4, 4])
    assert pm.radius == pytest.approx(np.sqrt(3))
    np.testing.assert_array_equal(pm.triangles, TETRA_TRI)  # flipped back to CCW
    assert pm.uvs.shape == (4, 2)
    given_n = np.tile(np.float32([0, 0, 1]), (4, 1))
    pm2 = prepare_mesh(Mesh(TETRA_POS, TETRA_TRI, normals=given_n))
    np.testing.assert_array_equal(pm2.normals, given_n)


def test_torus_grid():
    R, r, n_psi, n_phi = 3.0, 1.0, 24, 48
    g = torus_grid(R, r, n_psi, n_phi, tiles=(2.0, 3.0))
    nv = (n_psi + 1) * (n_phi + 1)
    assert g.positions.shape == (nv, 3) and g.uvs.shape == (nv, 2)
    assert g.triangles.shape == (2 * n_psi * n_phi, 3) and g.triangles.dtype == np.uint32
    assert torus_implicit_error(g.positions, R, r).max() < 1e-12
    np.testing.assert_allclose(np.linalg.norm(g.normals, axis=1), 1, rtol=0, atol=1e-15)
    # analytic normal: (P - ring centre) / r
    ring_c = g.positions.copy()
    ring_c[:, 2] = 0
    ring_c *= (R / np.linalg.norm(ring_c, axis=1))[:, None]
    np.testing.assert_allclose(g.normals, (g.positions - ring_c) / r, atol=1e-12)
    pos = g.positions.reshape(n_phi + 1, n_psi + 1, 3)
    nrm = g.normals.reshape(n_phi + 1, n_psi + 1, 3)
    for arr in (pos, nrm):
        np.testing.assert_array_equal(arr[:, n_psi], arr[:, 0])
        np.testing.assert_array_equal(arr[n_phi], arr[0])
    uv = g.uvs.reshape(n_phi + 1, n_psi + 1, 2)
    np.testing.assert_array_equal(uv[0, n_psi], [2.0, 0.0])
    np.testing.assert_array_equal(uv[n_phi, 0], [0.0, 3.0])
    # vertex id layout and first cell
    i, j = 5, 7
    assert np.allclose(g.positions[j * (n_psi + 1) + i],
                       [(R + r * np.cos(2 * np.pi * i / n_psi)) * np.cos(2 * np.pi * j / n_phi),
                        (R + r * np.cos(2 * np.pi * i / n_psi)) * np.sin(2 * np.pi * j / n_phi),
                        r * np.sin(2 * np.pi * i / n_psi)])
    s = n_psi + 1
    assert g.triangles[:2].tolist() == [[0, s, s + 1], [0, s + 1, 1]]
    # winding outward: face normals agree with the vertex normals, volume positive
    fn = face_normals(g.positions, g.triangles, normalize=True)
    mean_vn = g.normals[g.triangles.astype(np.int64)].sum(axis=1)
    assert np.min(np.sum(fn * mean_vn, axis=1)) > 0
    assert signed_volume(g.positions, g.triangles) == pytest.approx(
        2 * np.pi**2 * R * r**2, rel=0.05)
    assert is_closed(g.triangles[:, :]) is False  # seam vertices are duplicated


def test_spindle_torus_allowed():
    g = torus_grid(1.0, 2.0, 8, 8)
    assert np.all(np.isfinite(g.normals))
    np.testing.assert_allclose(np.linalg.norm(g.normals, axis=1), 1)


@pytest.mark.parametrize("args", [
    (0, 1, 8, 8), (1, 0, 8, 8), (-1, 1, 8, 8), (np.nan, 1, 8, 8), (1, np.inf, 8, 8),
    (3, 1, 2, 8), (3, 1, 8, 2), (3, 1, 8.5, 8), (3, 1, "8", 8),
])
def test_torus_bad_parameters(args):
    with pytest.raises(BadInputError):
        torus_grid(*args)
    with pytest.raises(BadInputError):
        torus_grid(3, 1, 8, 8, tiles=(np.nan, 1))


@pytest.mark.parametrize("mesh", [
    Mesh(TETRA_POS, np.zeros((0, 3))),
    Mesh(TETRA_POS, [[0, 1, 4]]),
    Mesh(TETRA_POS, [[0, -1, 2]]),
    Mesh(np.vstack([TETRA_POS[:3], [np.nan, 0, 0]]), TETRA_TRI),
    Mesh(np.vstack([TETRA_POS[:3], [0, np.inf, 0]]), TETRA_TRI),
    Mesh(TETRA_POS, TETRA_TRI, normals=np.zeros((3, 3))),
])
def test_degenerate_inputs_raise(mesh):
    with pytest.raises(BadInputError):
        prepare_mesh(mesh)


def test_bbox_without_triangles_raises():
    with pytest.raises(BadInputError):
        bounding_box(Mesh(TETRA_POS, np.zeros((0, 3))))
    with pytest.raises(BadInputError):
        orient_outward(Mesh(TETRA_POS, np.zeros((0, 3))))


points = hnp.arrays(np.float64, (6, 3), elements=st.floats(-100, 100))


@settings(max_examples=200, deadline=None)
@given(points, hnp.arrays(np.float64, 3, elements=st.floats(-1e4, 1e4)),
       st.floats(1e-2, 1e2))
def test_carve_invariant_under_translation_and_scaling(p, shift, k):
    lo, hi = p.min(0), p.max(0)
    assume(np.max(hi - lo) >= 1.0)
    tris = [[0, 1, 2], [3, 4, 5]]
    assume(np.abs(face_normals(p, tris)).max() > 1e-6)   # else refused: nothing to draw
    base = unit_box_coords(p, *bounding_box(Mesh(p, tris)))
    moved = p * k + shift
    tc = unit_box_coords(moved, *bounding_box(Mesh(moved, tris)))
    np.testing.assert_allclose(tc, base, rtol=0, atol=1e-9)
    pm = prepare_mesh(Mesh(moved, tris))
    tc32 = pm.positions_rel.astype(float) * pm.box_scale + pm.box_offset
    np.testing.assert_allclose(tc32, base, rtol=0, atol=1e-5)
