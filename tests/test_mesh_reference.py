"""The mesh ground truth (``reference.MeshShape``): its hits against a brute-force float64
intersection with every triangle, its normals against the barycentric blend, its images
against the analytic sphere where the mesh is the sphere, then the GPU against it on an
icosphere and on the course's bunny (errors in 0..255 levels; comments: lavapipe's)."""
import numpy as np
import pytest

from wgpu_tex import make_object, make_scene
from wgpu_tex.scene.camera import pixel_ndc, rotation_matrix
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.scene.procedural import icosphere, torus_knot_mesh
from wgpu_tex.truth.metrics import compare
from wgpu_tex.truth.reference import (MeshShape, Sphere, _moller_trumbore, camera_for,
                                      render_reference, trace)


def brute_force(shape, o, d):
    """Nearest float64 hit of every ray with every triangle (no broad phase)."""
    t = np.full(len(o), np.inf)
    a, b, c = (shape.vertices[shape.triangles[:, k]] for k in range(3))
    for i in range(len(o)):
        n = len(a)
        ti, _, _ = _moller_trumbore(np.repeat(o[i:i + 1], n, 0), np.repeat(d[i:i + 1], n, 0), a, b, c)
        t[i] = ti.min()
    return t


@pytest.fixture(params=["embree", "tree"])
def broad_phase(request, monkeypatch):
    """Each candidate search: embreex's ray interface (the test extra installs it) and the
    numpy fallback's triangle tree (what a machine without embreex uses)."""
    import trimesh
    if request.param == "embree":
        assert trimesh.ray.has_embree, "embreex is in the test extra: pip install -e '.[test]'"
    else:
        monkeypatch.setattr(trimesh.ray, "has_embree", False)
    return request.param


@pytest.mark.parametrize("projection", ["perspective", "ortho"])
@pytest.mark.parametrize("which", ["icosphere", "knot"])
def test_camera_rays_find_the_same_nearest_hit_as_brute_force(projection, which, broad_phase):
    mesh = Mesh(*icosphere(1)) if which == "icosphere" else Mesh(*torus_knot_mesh(segments=48, sides=6))
    shape = MeshShape.from_mesh(mesh)
    scene = make_scene([make_object("carve", mesh)], size=24, projection=projection)
    cam = camera_for(scene, shape, "carve")
    hits = trace(shape, cam, *pixel_ndc(24, 24), rotation=(20, 30, 40))
    assert 80 < hits.hit.sum() < 24 * 24
    R = rotation_matrix(20, 30, 40)
    o, d = (hits.origin @ R).reshape(-1, 3), (hits.direction @ R).reshape(-1, 3)
    want = brute_force(shape, o, d)
    got = hits.t.reshape(-1)
    assert np.array_equal(np.isfinite(got), np.isfinite(want))
    ok = np.isfinite(want)
    assert np.allclose(got[ok], want[ok], rtol=0, atol=1e-12)


def test_rays_without_a_common_point_use_the_plain_ray_interface():
    shape = MeshShape.from_mesh(Mesh(*icosphere(2)))
    rng = np.random.default_rng(3)
    o = rng.normal(size=(60, 3)) * 0.2 + [0, 0, 4]
    d = rng.normal(size=(60, 3)) * 0.1 + [0, 0, -1]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t, _ = shape.surface(o, d)
    want = brute_force(shape, o, d)
    assert np.isfinite(want).sum() > 30
    assert np.array_equal(np.isfinite(t), np.isfinite(want))
    assert np.allclose(t[np.isfinite(t)], want[np.isfinite(want)], atol=1e-12)


def test_normal_is_the_barycentric_blend_of_the_vertex_normals():
    pos = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, -1]])
    nrm = np.array([[0.0, 0, 1], [1, 0, 1], [0, 1, 1], [-1, -1, -1]])
    shape = MeshShape.from_mesh(Mesh(pos, [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]], normals=nrm))
    centre = (pos.min(0) + pos.max(0)) / 2
    b1, b2 = np.array([0.2, 0.5, 0.0]), np.array([0.3, 0.1, 0.0])
    target = pos[0] + b1[:, None] * (pos[1] - pos[0]) + b2[:, None] * (pos[2] - pos[0]) - centre
    o = target + [0.0, 0.0, 5.0]
    t, n = shape.surface(o, np.tile([0.0, 0.0, -1.0], (3, 1)))
    assert np.allclose(t, 5.0, atol=1e-12)
    unit = shape.normals                           # the renderer's unit normals
    want = (1 - b1 - b2)[:, None] * unit[0] + b1[:, None] * unit[1] + b2[:, None] * unit[2]
    assert np.allclose(n, want, atol=1e-12)
    assert np.allclose(n[2], unit[0], atol=1e-12)  # at a vertex: its own normal


def test_mesh_reference_converges_to_the_analytic_sphere():
    """Where the mesh is the sphere the two truths agree, ever closer with subdivision."""
    diffs = []
    for k in (1, 3, 5):
        obj = make_object("carve", Mesh(*icosphere(k)), rotate=(30, 40, 10))
        scene = make_scene([obj], size=64)
        mesh_ref = render_reference(scene, None)
        sphere_ref = render_reference(scene, Sphere(1.0))
        both = mesh_ref.mask & sphere_ref.mask
        diffs.append(float(np.sqrt(np.mean(((mesh_ref.rgb - sphere_ref.rgb)[both] * 255) ** 2))))
    assert diffs[0] > diffs[1] > diffs[2]
    assert diffs[2] < 0.2 * diffs[1] and diffs[2] < 0.5     # measured 18.5, 4.64, 0.25


@pytest.mark.parametrize("tech,mesh_bound,sphere_floor", [("carve", 1.6, 6.0), ("mirror", 2.5, 6.0)])
def test_gpu_matches_the_mesh_reference_far_better_than_the_sphere(renderer, tech, mesh_bound,
                                                                  sphere_floor):
    """icosphere(2) at 128 px: the mesh truth is what the GPU draws (carve 1.37, mirror
    2.15: the texture filter's share), the analytic sphere is not (7.98, 8.21)."""
    obj = make_object(tech, Mesh(*icosphere(2)), rotate=(30, 40, 10))
    scene = make_scene([obj], size=128)
    img = renderer.render(scene)
    mesh_ref = render_reference(scene, None, samples=2)
    sphere_ref = render_reference(scene, Sphere(1.0), samples=2)
    assert compare(img, mesh_ref.rgb, mesh_ref.coverage)["rms"] < mesh_bound
    assert compare(img, sphere_ref.rgb, sphere_ref.coverage)["rms"] > sphere_floor


def test_bunny_carve_against_the_mesh_reference(renderer, shared_data):
    """The course bunny at default quality, 128 px (2x2 truth): RMS 4.44, 2x2 supersampled
    1.72 (bench/TIME_VS_ERROR.md: occlusion edges and the minified marble; one sample
    per pixel cannot reach 2 levels here)."""
    obj = make_object("carve", str(shared_data / "models" / "bunny.t"), rotate=(30, 40, 10))
    scene = make_scene([obj], size=128)
    ref = render_reference(scene, None, samples=2)
    assert ref.mask.sum() > 3000
    rms = compare(renderer.render(scene), ref.rgb, ref.coverage)["rms"]
    big = renderer.render(make_scene([obj], size=256))[..., :3].astype(float)
    small = np.round(big.reshape(128, 2, 128, 2, 3).mean(axis=(1, 3))).astype(np.uint8)
    rms_ss = compare(small, ref.rgb, ref.coverage)["rms"]
    assert rms < 4.9
    assert rms_ss < 2.0 and rms_ss < 0.5 * rms


def test_bunny_mirror_error_is_shading_rate(renderer, shared_data):
    """The mirror on the course bunny at default quality, 128 px, against the 4x4 mesh
    truth: measured 9.49 levels, 4.53 with 2x2 and 2.35 with 4x4 supersampling. The error
    falls like 1/k with k x k shading samples, as an aliasing error does and a bias would
    not (bench/TIME_VS_ERROR.md, "the mirror's shading rate"); the outline agrees."""
    obj = make_object("mirror", str(shared_data / "models" / "bunny.t"), rotate=(30, 40, 10))
    scene = make_scene([obj], size=128)
    ref = render_reference(scene, None, samples=4)
    c = compare(renderer.render(scene), ref.rgb, ref.coverage)
    assert c["silhouette_mismatches"] < 30
    errs = [c["rms"]]
    for k in (2, 4):
        big = renderer.render(make_scene([obj], size=128 * k))[..., :3].astype(float)
        small = np.round(big.reshape(128, k, 128, k, 3).mean(axis=(1, 3))).astype(np.uint8)
        errs.append(compare(small, ref.rgb, ref.coverage)["rms"])
    assert errs[0] < 10.5, errs
    assert errs[1] < 0.6 * errs[0] and errs[2] < 0.6 * errs[1], errs
