"""carve on the GPU: texture coordinates and samples at known pixels against numpy, the
planar-cut seam with repeat (and not with clamp), translation invariance, real models."""
import numpy as np
import pytest

from wgpu_tex.scene.view import frame_view
from wgpu_tex import make_object, make_scene
from wgpu_tex.scene.camera import pixel_ndc
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.scene.textures import Texture3D

from helpers import cube_mesh, sample_clamp_linear

pytestmark = pytest.mark.gpu


def smooth_volume(n=16, seed=1):
    """A volume whose colours vary along all three axes."""
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, size=(n, n, n, 3), dtype=np.uint8)


def test_carve_samples_volume_at_known_pixels(renderer):
    vol = smooth_volume(8)
    h = 1.0
    obj = make_object("carve", cube_mesh(h), Texture3D(vol, wrap="clamp", filter="linear"))
    scene = make_scene([obj], size=96, projection="ortho", light=False, msaa=1)
    img = renderer.render(scene)
    cam = frame_view(scene).camera
    X, Y = pixel_ndc(96, 96)
    o, d = cam.ray(X, Y)
    t = (h - o[..., 2]) / d[..., 2]            # hit the front face z = +h
    p = o + t[..., None] * d
    inside = (np.abs(p[..., 0]) < h * 0.97) & (np.abs(p[..., 1]) < h * 0.97)
    assert inside.sum() > 1000
    tc = (p - (-h)) / (2 * h)                   # (p - lo) / max extent, float64
    expected = sample_clamp_linear(vol[..., :3], tc)[inside]
    got = img[..., :3][inside].astype(float)
    err = np.abs(got - expected)
    # 8-bit texels blended in lavapipe's fixed-point filter: within two levels
    assert err.max() <= 2.5, err.max()
    assert np.sqrt((err ** 2).mean()) < 1.0


def test_background_and_alpha(renderer):
    obj = make_object("carve", cube_mesh(), Texture3D(smooth_volume(4)))
    scene = make_scene([obj], size=64, light=False, msaa=1, background=(0.2, 0.4, 0.6))
    img = renderer.render(scene)
    assert tuple(img[0, 0]) == (51, 102, 153, 255)
    assert (img[..., 3] == 255).all()


def _seam_scene(wrap):
    n = 16
    ramp = np.zeros((n, n, n, 3), np.uint8)
    ramp[..., 0] = np.round(np.linspace(0, 255, n))[None, None, :]  # red grows with x
    tex = Texture3D(ramp, wrap=wrap, filter="linear")
    return make_object("carve", cube_mesh(), tex, rotate=(0.0, -35.0, 0.0))


def test_planar_cut_seam_with_repeat_not_with_clamp(renderer):
    """The cube's x = max face has tc.x = 1 exactly: repeat wraps it to tc.x = 0 and blends
    the last texel with the first (a seam along the planar cut); clamp does not."""
    results = {}
    for wrap in ("clamp", "repeat"):
        obj = _seam_scene(wrap)
        scene = make_scene([obj], size=128, projection="ortho", light=False, msaa=1)
        img = renderer.render(scene).astype(float)
        cam = frame_view(scene).camera
        # the right face (x = +1 in object space) is rotated toward the viewer
        from wgpu_tex.scene.camera import rotation_matrix
        R = rotation_matrix(0, -35, 0)
        X, Y = pixel_ndc(128, 128)
        o, d = cam.ray(X, Y)
        ol, dl = o @ R, d @ R                  # rays in object space (R orthonormal)
        hits = {}
        for axis, name in ((0, "side"), (2, "front")):
            t = (1.0 - ol[..., axis]) / dl[..., axis]
            p = ol + t[..., None] * dl
            others = [a for a in range(3) if a != axis]
            ok = np.all(np.abs(p[..., others]) < 0.9, axis=-1) & (t > 0)
            hits[name] = ok
        side = img[..., 0][hits["side"]].mean()
        results[wrap] = side
    # clamp: the face shows the last texel (255); repeat: halfway to the first (about 128)
    assert results["clamp"] > 240, results
    assert abs(results["repeat"] - 127.5) < 10, results


def test_translation_invariance_far_from_origin(renderer, shared_data):
    from wgpu_tex.io import read_t
    bunny = read_t(shared_data / "models" / "bunny.t")
    far = Mesh(bunny.positions + np.array([1e6, -3e6, 1e7]), bunny.triangles)
    imgs = []
    for mesh in (bunny, far):
        obj = make_object("carve", mesh, rotate=(10, 20, 0))
        imgs.append(renderer.render(make_scene([obj], size=96, msaa=1)).astype(int))
    assert np.abs(imgs[0] - imgs[1]).max() <= 1


def test_unreferenced_vertices_do_not_move_the_texture(renderer):
    cube = cube_mesh()
    extra = Mesh(np.vstack([cube.positions, [[50.0, 50.0, 50.0]]]), cube.triangles)
    tex = Texture3D(smooth_volume(8))
    imgs = [renderer.render(make_scene([make_object("carve", m, tex)], size=64, msaa=1))
            for m in (cube, extra)]
    assert np.array_equal(imgs[0], imgs[1])


@pytest.mark.parametrize("name", ["bunny.t", "sphere.t", "teapot.obj"])
def test_course_models_render(renderer, shared_data, name, tmp_path):
    """Each course model renders: covers a sensible share of the image, and the covered
    pixels take many colours (the marble shows, not one flat colour)."""
    obj = make_object("carve", str(shared_data / "models" / name), rotate=(0, 30, 0))
    img = renderer.render(make_scene([obj], size=128, msaa=1, light=False))
    bg = np.all(img[..., :3] == np.round(np.array([0.1, 0.1, 0.12]) * 255), axis=-1)
    cover = 1 - bg.mean()
    assert 0.1 < cover < 0.9, cover
    colours = np.unique(img[~bg][:, :3], axis=0)
    assert len(colours) > 50


@pytest.mark.gpu
def test_footprint_taps_cut_the_texture_error_on_oblique_surfaces(renderer):
    """taps=2 (two trilinear taps along the footprint's major axis) against one hardware
    tap, the texture alone (unlit) on the knot at 128 px, against the mesh ground truth;
    measured: 3.57 for one tap, 2.12 with two; the default stays one tap."""
    from wgpu_tex.truth.metrics import compare
    from wgpu_tex.truth.reference import render_reference
    from wgpu_tex import techniques
    one = make_object("carve", rotate=(30, 40, 10))
    two = make_object("carve", rotate=(30, 40, 10), taps=2)
    assert techniques.get("carve").constants_for(one.params)["TAPS"] == 0
    ref = render_reference(make_scene([one], size=128, light=False), None, samples=4)
    errs = [compare(renderer.render(make_scene([o], size=128, light=False)), ref.rgb,
                    ref.coverage)["rms"] for o in (one, two)]
    assert errs[1] < 0.75 * errs[0], errs
