"""The frame's extra outputs against formulas: depth and normals of a sphere against the
analytic ones, coverage along a known edge, transparent edges composited over another
background, the float image; the camera (orbit, distance, look-at, framing radius) by
equivalences and projection formulas; each output made only when asked for."""
import subprocess
import sys

import numpy as np
import pytest

import wgpu_tex
from helpers import cube_mesh
from test_reference import smooth_volume
from wgpu_tex import CameraSpec, Light, make_object, make_scene
from wgpu_tex.api import straight_alpha
from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.camera import pixel_ndc, rotation_matrix
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.scene.procedural import icosphere
from wgpu_tex.scene.textures import Texture3D
from wgpu_tex.scene.view import frame_view

pytestmark = pytest.mark.gpu


def sphere_object(**kw):
    return make_object("carve", Mesh(*icosphere(5)), Texture3D(smooth_volume()), **kw)


def sphere_hits(cam, w, h):
    """Analytic hits of the unit sphere at the origin through every pixel centre:
    (hit mask, hit points)."""
    nx, ny = pixel_ndc(w, h)
    o, d = cam.ray(nx, ny)
    b = np.einsum("...i,...i", o, d)
    c = np.einsum("...i,...i", o, o) - 1.0
    disc = b * b - c
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    return disc > 0, o + t[..., None] * d


def test_depth_and_normals_of_a_sphere_match_the_analytic_ones(renderer):
    scene = make_scene([sphere_object()], size=96, msaa=1)
    got = renderer.render_outputs(scene, ("depth", "normal"))
    cam = frame_view(scene).camera
    hit, p = sphere_hits(cam, 96, 96)
    interior = hit & (p[..., 2] > 0.3)               # away from the silhouette
    want_depth = cam.distance - p[..., 2]            # along the view axis (-z)
    assert interior.sum() > 3000
    # the mesh's flat facets lie inside the sphere by at most the sagitta s of its
    # longest edge; along a ray meeting the surface at incidence cos c that is s / c of
    # view-axis depth further (measured: 2e-4 at the centre, 5.6e-3 at p.z = 0.3)
    pos, tri = icosphere(5)
    edge = np.linalg.norm(pos[tri[:, 0]] - pos[tri[:, 1]], axis=1).max()
    sagitta = 1 - np.sqrt(1 - edge ** 2 / 3)
    nx, ny = pixel_ndc(96, 96)
    d = cam.ray(nx, ny)[1]
    incidence = -np.einsum("...i,...i", d, p)               # cos between ray and normal
    err = got["depth"] - want_depth
    assert np.all(err[interior] > -1e-5)                    # never in front of the sphere
    assert np.all(err[interior] < 1.1 * sagitta / incidence[interior] + 1e-5)
    clear_miss = ~hit
    far_out = clear_miss & (np.hypot(*pixel_ndc(96, 96)) > 0.95)
    assert np.all(np.isinf(got["depth"][far_out])) and far_out.sum() > 500
    n = got["normal"]
    assert np.abs(n[interior] - p[interior]).max() < 0.01
    assert np.all(n[far_out] == 0)


def test_depth_follows_the_camera_distance(renderer):
    near = renderer.render_outputs(make_scene([sphere_object()], size=48, msaa=1,
                                              camera=CameraSpec(distance=3.0)), ("depth",))
    far = renderer.render_outputs(make_scene([sphere_object()], size=48, msaa=1,
                                             camera=CameraSpec(distance=5.0)), ("depth",))
    # the nearest point of the unit sphere is 1 in front of the centre
    assert abs(near["depth"].min() - 2.0) < 2e-3 and abs(far["depth"].min() - 4.0) < 2e-3


@pytest.mark.parametrize("msaa", [1, 4])
def test_coverage_along_a_known_vertical_edge(renderer, msaa):
    # an orthographic cube seen face-on: its left edge at x = -1 crosses pixel columns at
    # known fractions; coverage is the fraction of the pixel's samples right of the edge
    obj = make_object("carve", cube_mesh(1.0), Texture3D(smooth_volume(8)))
    scene = make_scene([obj], size=64, projection="ortho", msaa=msaa, light=False)
    cov = renderer.render_outputs(scene, ("coverage",))["coverage"]
    cam = frame_view(scene).camera
    half = cam.frame_radius * cam.margin / cam.zoom        # the view's half-height
    edge_px = (-1.0 / half + 1) / 2 * 64                    # x = -1 in pixel units
    row = cov[32]
    col = int(np.floor(edge_px))
    f = edge_px - col                                       # where the edge cuts the pixel
    assert 0.05 < f < 0.95, f
    assert np.all(row[:col] == 0) and np.all(row[col + 1:32] == 1)
    if msaa == 1:
        assert row[col] == (1.0 if f < 0.5 else 0.0)        # the pixel centre decides
    else:  # WebGPU's standard 4x sample positions (x): 0.375, 0.875, 0.125, 0.625
        want = np.mean(np.array([0.375, 0.875, 0.125, 0.625]) > f)
        assert row[col] == pytest.approx(want, abs=1 / 255)


def test_transparent_edges_composite_like_an_opaque_render_over_that_background(renderer):
    under = (0.9, 0.3, 0.1)
    obj = make_object("carve", rotate=(20, -30, 0))
    straight = wgpu_tex.render("carve", rotate=(20, -30, 0), size=96, transparent=True,
                               renderer=renderer)
    a = straight[..., 3:4] / 255.0
    assert np.any((a > 0) & (a < 1))                       # anti-aliased edges exist
    assert np.all(straight[0, 0] == 0)                      # the background is clear
    comp = np.round((straight[..., :3] / 255.0 * a + np.array(under) * (1 - a)) * 255)
    # the opaque render over that background, resolved in half floats and rounded once:
    # within 1 level
    exact = renderer.render_outputs(make_scene([obj], size=96, background=under), ("color",),
                                    "rgba16float")["color"]
    assert np.abs(comp - np.round(np.clip(exact[..., :3].astype(np.float64), 0, 1) * 255)).max() <= 1
    # the 8-bit opaque render stores each MSAA sample in 8 bits before resolving: 2 levels
    opaque = renderer.render(make_scene([obj], size=96, background=under))
    assert np.abs(comp - opaque[..., :3]).max() <= 2
    assert straight_alpha(opaque, under)[..., 3].min() == 255   # opaque: alpha 255


def test_float_image_is_unclamped_and_rounds_to_the_uint8_one(renderer):
    scene = make_scene([sphere_object()], size=48, msaa=1, light=Light(specular=1.0))
    f = wgpu_tex.render("carve", Mesh(*icosphere(5)), Texture3D(smooth_volume()), size=48,
                        light=Light(specular=1.0), dtype=np.float32, renderer=renderer)
    u = renderer.render(scene)
    assert f.dtype == np.float32 and f[..., :3].max() > 1.05   # a highlight over 1
    assert np.abs(np.clip(np.round(f * 255), 0, 255) - u).max() <= 1
    with pytest.raises(BadInputError, match="msaa 1"):
        wgpu_tex.render("carve", size=8, dtype=np.float32, msaa=4)


def test_each_output_is_made_only_when_asked_for(renderer):
    scene = make_scene([sphere_object()], size=32, msaa=4)
    renderer.render_outputs(scene, ("depth",))
    plan = renderer.last_plan
    assert "draw:0:carve" in plan.culled and "make:marble" in plan.culled
    assert plan.kinds() == ["frame-uniforms", "upload-mesh", "draw-aux", "readback",
                            "linear-depth"]
    renderer.render(scene)
    assert not any(k in renderer.last_plan.kinds() for k in ("draw-aux", "coverage"))
    res = wgpu_tex.render("carve", size=16, outputs=("color", "normal"), renderer=renderer)
    assert sorted(res) == ["color", "normal"] and res.normal.shape == (16, 16, 3)
    with pytest.raises(AttributeError, match="not requested"):
        res.depth
    with pytest.raises(BadInputError, match="outputs must be"):
        renderer.render_outputs(scene, ("colour",))


def _coverage_radius(renderer, scene):
    cov = renderer.render_outputs(scene, ("coverage",))["coverage"]
    return np.sqrt(cov.sum() / np.pi)


def test_orbit_view_equals_rotating_the_object(renderer):
    for view, euler in (((35.0, 0.0), (0.0, -35.0, 0.0)), ((0.0, 25.0), (25.0, 0.0, 0.0))):
        R, t = CameraSpec(view=view).transform()
        assert np.allclose(R, rotation_matrix(*euler), atol=1e-12) and np.all(t == 0)
        orbit = renderer.render(make_scene([make_object("carve", rotate=(10, 20, 0))], size=64,
                                           camera=CameraSpec(view=view)))
        turned = make_object("carve")
        turned.rotation = tuple(np.degrees(_euler_of(R @ rotation_matrix(10, 20, 0))))
        still = renderer.render(make_scene([turned], size=64))
        assert np.abs(orbit.astype(int) - still).max() <= 1


def _euler_of(R):
    """(rx, ry, rz) radians with Rz @ Ry @ Rx = R (no gimbal lock in these tests)."""
    ry = np.arcsin(-R[2, 0])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), ry, np.arctan2(R[1, 0], R[0, 0])])


def test_look_at_and_distance_place_the_eye(renderer):
    d = 4.0
    a = renderer.render(make_scene([make_object("carve")], size=48,
                                   camera=CameraSpec(look_at=((0, 0, d), (0, 0, 0), (0, 1, 0)))))
    assert renderer.last_camera.distance == pytest.approx(d)
    b = renderer.render(make_scene([make_object("carve")], size=48, camera=CameraSpec(distance=d)))
    assert np.array_equal(a, b)
    side = renderer.render(make_scene([make_object("carve")], size=48,
                                      camera=CameraSpec(look_at=((d, 0, 0), (0, 0, 0), (0, 1, 0)))))
    orbit = renderer.render(make_scene([make_object("carve")], size=48,
                                       camera=CameraSpec(view=(90, 0), distance=d)))
    assert np.abs(side.astype(int) - orbit).max() <= 1
    # a unit sphere at distance d spans tan(asin(1 / d)) / tan(fov / 2) of the half-height
    for dist in (3.0, 6.0):
        scene = make_scene([sphere_object()], size=128, msaa=4, camera=CameraSpec(distance=dist))
        want = np.tan(np.arcsin(1 / dist)) / np.tan(np.radians(20)) * 64
        assert _coverage_radius(renderer, scene) == pytest.approx(want, rel=0.01)


def test_explicit_radius_frames_that_sphere(renderer):
    def radius(spec):
        return _coverage_radius(renderer, make_scene([sphere_object()], size=128,
                                                     projection="ortho", camera=spec))
    assert radius(CameraSpec(radius=2.0)) == pytest.approx(radius(None) / 2, rel=0.01)


def test_mirror_environment_stays_fixed_to_the_camera(renderer):
    from wgpu_tex.truth.metrics import compare
    still = renderer.render(make_scene([make_object("mirror")], size=96))
    orbit = renderer.render(make_scene([make_object("mirror")], size=96,
                                       camera=CameraSpec(view=(35, 20))))
    # a sphere looks the same from anywhere; only its tessellation turns
    c = compare(orbit, still[..., :3] / 255.0, np.ones(still.shape[:2]))
    assert c["rms"] < 3.0, c


def test_camera_and_light_refusals_name_the_field():
    for kw, word in (({"view": (np.nan, 0)}, "view"), ({"distance": -1}, "distance"),
                     ({"radius": 0}, "radius"), ({"look_at": ((1, 1, 1), (1, 1, 1), (0, 1, 0))}, "coincide"),
                     ({"view": (0, 0), "look_at": ((0, 0, 1), (0, 0, 0), (0, 1, 0))}, "not both")):
        with pytest.raises(BadInputError, match=word):
            CameraSpec(**kw)


CLI = [sys.executable, "-m", "wgpu_tex", "render", "carve", "--size", "16", "--msaa", "1"]


@pytest.mark.parametrize("flags, word", [
    (["--distance", "-1"], "distance"), (["--view", "nan,0"], "view"),
    (["--ambient", "-0.5"], "--ambient"), (["--light-dir=0,0,0"], "--light-dir"),
    (["--depth", "d.txt"], "--depth"), (["--float", "f.png"], "--float")])
def test_cli_refuses_bad_camera_light_and_output_flags(tmp_path, flags, word):
    res = subprocess.run(CLI + flags + ["-o", str(tmp_path / "x.png")], capture_output=True,
                         text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    assert word in res.stderr and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.png").exists()


def test_cli_writes_each_output_as_asked(tmp_path, renderer):
    out = tmp_path / "x.png"
    res = subprocess.run(CLI + ["--view", "30,10", "--transparent", "--depth", str(tmp_path / "d.npy"),
                                "--normals", str(tmp_path / "n.png"), "--coverage", str(tmp_path / "c.npy"),
                                "--float", str(tmp_path / "f.npy"), "-o", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    import imageio.v3 as iio
    img = iio.imread(out)
    want = wgpu_tex.render("carve", size=16, msaa=1, camera=CameraSpec(view=(30, 10)),
                           transparent=True, renderer=renderer)
    assert np.array_equal(img, want)
    cov = np.load(tmp_path / "c.npy")
    assert np.array_equal(np.round(cov * 255).astype(np.uint8), img[..., 3])
    depth = np.load(tmp_path / "d.npy")
    assert np.array_equal(np.isinf(depth), img[..., 3] == 0)
    assert iio.imread(tmp_path / "n.png").shape == (16, 16, 3)
    assert np.load(tmp_path / "f.npy").dtype == np.float32


def test_depth_and_camera_distance_are_in_the_models_units_at_any_scale(renderer):
    # the GPU draws in a world divided by a power of two near the camera's radius; the
    # camera's distance goes in and the depth comes out in the model's own units
    pos, tri = icosphere(5)
    for s in (1e-20, 1.0, 1e20):
        obj = make_object("carve", Mesh(pos * s, tri), Texture3D(smooth_volume()))
        got = renderer.render_outputs(make_scene([obj], size=48, msaa=1,
                                                 camera=CameraSpec(distance=3.0 * s)), ("depth",))
        assert got["depth"].min() == pytest.approx(2.0 * s, rel=2e-3)
