"""The CPU reference renderer and the error metrics: first against closed forms (ray hits,
normals, Phong at known pixels, torus roots, hand-computed texel blends, wrap modes, the
area a supersampled disk covers), then the GPU against the reference per technique, with
the measured errors bounded (0..255 units; numbers in the comments are lavapipe's)."""
import numpy as np
import pytest

from wgpu_tex.scene.view import frame_view
from wgpu_tex import make_object, make_scene
from wgpu_tex.scene.camera import pixel_ndc, rotation_matrix
from wgpu_tex.scene.geometry import torus_implicit_error
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.truth.metrics import compare, erode, error_image, heat_ramp
from wgpu_tex.truth.reference import (Box, Sphere, Torus, camera_for, render_reference, sample_2d,
                                sample_3d, sample_texture, subpixel_ndc, trace)
from wgpu_tex.scene.procedural import icosphere
from wgpu_tex.scene import Light
from wgpu_tex.scene.textures import Texture, Texture2D, Texture3D

from helpers import sample_clamp_linear


def ramp_volume(n=16):
    """Texel (i, j, k) = 16 (i, j, k) + 8: trilinear sampling returns 256 tc / 255 exactly
    for tc in [0.5/n, 1 - 0.5/n] (a linear function is reproduced by linear blending)."""
    i = np.arange(n) * 16 + 8
    vol = np.zeros((n, n, n, 3), np.uint8)
    vol[..., 0] = i[None, None, :]
    vol[..., 1] = i[None, :, None]
    vol[..., 2] = i[:, None, None]
    return vol


def phong_closed_form(base, n, l, v, light):
    ndl = n @ l
    r = 2 * ndl * n - l
    spec = max(r @ v, 0.0) ** light.shininess if ndl > 0 else 0.0
    return np.clip(base * (light.ambient + light.diffuse * max(ndl, 0.0)) + light.specular * spec, 0, 1)


# -- the reference against closed forms ----------------------------------------------------
@pytest.mark.parametrize("projection", ["perspective", "ortho"])
@pytest.mark.parametrize("radius,zoom,fovy", [(1.0, 1.0, 40.0), (3e6, 2.5, 12.0), (1e-4, 0.3, 150.0)])
def test_camera_view_is_look_at_toward_the_origin(projection, radius, zoom, fovy):
    from wgpu_tex.scene.camera import Camera, look_at
    cam = Camera(radius=radius, projection=projection, zoom=zoom, fovy=fovy)
    assert np.array_equal(cam.view(), look_at(cam.eye, (0.0, 0.0, 0.0)))


def test_subpixel_grid_of_one_is_the_pixel_centres():
    for got, want in zip(subpixel_ndc(7, 5, 0, 0, 1), pixel_ndc(7, 5)):
        assert np.array_equal(got, want)


def test_sphere_centre_pixel_normal_hit_and_phong():
    a = 0.7
    obj = make_object("carve", Mesh(*icosphere(1)), Texture3D(ramp_volume()), rotate=(20, 30, 40))
    scene = make_scene([obj], size=65, projection="perspective")
    cam = camera_for(scene, Sphere(a), "carve")
    assert cam.radius == pytest.approx(a)          # the bounding sphere about the box centre
    hits = trace(Sphere(a), cam, np.array([0.0]), np.array([0.0]), obj.rotation)
    assert hits.hit[0]
    assert np.allclose(hits.p[0], [0, 0, a], atol=1e-12)
    assert np.allclose(hits.n[0], [0, 0, 1], atol=1e-12)
    q = rotation_matrix(*obj.rotation).T @ np.array([0, 0, a])   # object-space hit point
    tc = (q + a) / (2 * a)
    assert np.all((tc > 1 / 32) & (tc < 31 / 32))
    base = 256 * tc / 255
    want = phong_closed_form(base, np.array([0, 0, 1.0]), scene.light.unit_direction(),
                             np.array([0, 0, 1.0]), scene.light)
    ref = render_reference(scene, Sphere(a))
    assert ref.mask[32, 32]
    assert np.allclose(ref.rgb[32, 32], want, atol=1e-12)


def test_sphere_ortho_hits_match_closed_form():
    a = 0.8
    scene = make_scene([make_object("carve", Mesh(*icosphere(1)))], size=(80, 60), projection="ortho")
    cam = camera_for(scene, Sphere(a), "carve")
    X, Y = pixel_ndc(80, 60)
    hh = cam.radius * cam.margin / cam.zoom
    x, y = X * hh * 80 / 60, Y * hh
    inside = x ** 2 + y ** 2 < a ** 2
    hits = trace(Sphere(a), cam, X, Y, rotation=(10, 20, 30))
    assert np.array_equal(hits.hit, inside) and inside.sum() > 500
    z = np.sqrt((a ** 2 - x ** 2 - y ** 2)[inside])
    p = np.stack([x[inside], y[inside], z], -1)
    assert np.allclose(hits.p[inside], p, atol=1e-12)
    assert np.allclose(hits.n[inside], p / a, atol=1e-12)


def test_sphere_perspective_hits_lie_on_ray_and_front_surface():
    scene = make_scene([make_object("carve", Mesh(*icosphere(1)))], size=48)
    cam = camera_for(scene, Sphere(1.3), "carve")
    hits = trace(Sphere(1.3), cam, *pixel_ndc(48, 48), rotation=(5, 6, 7), offset=(0.2, -0.1, 0.3))
    h = hits.hit
    assert h.sum() > 300
    rel = hits.p[h] - np.array([0.2, -0.1, 0.3])
    assert np.allclose(np.linalg.norm(rel, axis=-1), 1.3, atol=1e-12)
    assert np.allclose(hits.p[h], hits.origin[h] + hits.t[h][:, None] * hits.direction[h], atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", hits.n[h], hits.direction[h]) < 0)   # the near side


def test_box_hits_and_normals_closed_form():
    h = (0.5, 0.3, 0.2)
    scene = make_scene([make_object("carve", Mesh(*icosphere(1)))], size=64, projection="ortho")
    cam = camera_for(scene, Box(h), "carve")
    assert cam.radius == pytest.approx(np.linalg.norm(h))
    X, Y = pixel_ndc(64, 64)
    hh = cam.radius * cam.margin
    x, y = X * hh, Y * hh
    plain = trace(Box(h), cam, X, Y)
    assert np.array_equal(plain.hit, (np.abs(x) < 0.5) & (np.abs(y) < 0.3))
    assert np.allclose(plain.p[plain.hit][:, 2], 0.2) and np.allclose(plain.n[plain.hit], [0, 0, 1])
    turned = trace(Box(h), cam, X, Y, rotation=(0, 90, 0))   # object +x now faces world -z
    assert np.array_equal(turned.hit, (np.abs(x) < 0.2) & (np.abs(y) < 0.3))
    assert np.allclose(turned.p[turned.hit][:, 2], 0.5)
    assert np.allclose(turned.n[turned.hit], [0, 0, 1], atol=1e-12)
    assert np.allclose(turned.n_obj[turned.hit], [-1, 0, 0], atol=1e-12)


def test_torus_axis_rays_closed_form():
    T = Torus(1.0, 0.4)
    o = np.array([[1.0, 0, 10], [10, 0, 0], [0, 0, 10], [1.0, 0, 0], [0, 10, 0.39]])
    d = np.array([[0, 0, -1.0], [-1, 0, 0], [0, 0, -1], [1, 0, 0], [0, -1, 0]])
    t = T.intersect(o, d)
    assert t[0] == pytest.approx(10 - 0.4, abs=1e-12)     # top of the tube
    assert t[1] == pytest.approx(10 - 1.4, abs=1e-12)     # outer equator
    assert np.isinf(t[2])                                  # through the hole
    assert t[3] == pytest.approx(0.4, abs=1e-12)           # from inside the tube
    assert t[4] == pytest.approx(10 - 1 - np.sqrt(0.4 ** 2 - 0.39 ** 2), abs=1e-9)


@pytest.mark.parametrize("R,r", [(1.0, 0.4), (1.0, 0.05), (0.5, 0.7)])  # thin and spindle too
def test_torus_hits_satisfy_the_implicit_equation(R, r):
    T = Torus(R, r)
    scene = make_scene([make_object("torus", radii=(R, r))], size=96)
    cam = camera_for(scene, T, "torus")
    assert cam.radius == pytest.approx(R + r)
    for rot in [(0, 0, 0), (70, 10, 0), (35, 50, 20)]:
        hits = trace(T, cam, *pixel_ndc(96, 96), rotation=rot)
        assert hits.hit.sum() > 200
        assert torus_implicit_error(hits.p_obj[hits.hit], R, r).max() < 1e-9
        p = hits.p_obj[hits.hit]
        grad = 4 * ((p ** 2).sum(-1) + R * R - r * r)[:, None] * p
        grad[:, :2] -= 8 * R * R * p[:, :2]                 # gradient of the implicit F
        grad /= np.linalg.norm(grad, axis=-1, keepdims=True)
        assert np.allclose(hits.n_obj[hits.hit], grad, atol=1e-7)


def test_torus_root_is_the_nearest_crossing():
    rng = np.random.default_rng(3)
    T = Torus(1.0, 0.4)
    o = rng.normal(size=(400, 3))
    o = 4.0 * o / np.linalg.norm(o, axis=1, keepdims=True)
    aim = rng.uniform(-1.3, 1.3, size=(400, 3)) * [1, 1, 0.4]
    d = aim - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t = T.intersect(o, d)
    assert 100 < np.isfinite(t).sum() < 400
    steps = np.linspace(0.0, 8.0, 8001)
    pts = o[:, None, :] + steps[None, :, None] * d[:, None, :]
    signed = np.hypot(np.hypot(pts[..., 0], pts[..., 1]) - 1.0, pts[..., 2]) - 0.4
    before = steps[None, :] < np.where(np.isfinite(t), t, np.inf)[:, None] - 1e-9
    assert np.all(np.where(before, signed, 1.0) > -1e-9)   # nothing inside before the hit
    hit = np.isfinite(t)
    after = (steps[None, :] > t[:, None] + 2e-3) & (steps[None, :] < t[:, None] + 1e-2)
    entered = np.any(after & (signed < 0), axis=1)
    assert entered[hit].mean() > 0.95                       # (the rest graze the surface)


@pytest.mark.parametrize("R,r", [(1.0, 0.4), (0.5, 0.7)])
def test_torus_tracing_agrees_with_the_eigenvalue_roots(R, r):
    rng = np.random.default_rng(5)
    T = Torus(R, r)
    o = rng.normal(size=(3000, 3))
    o = 3.0 * o / np.linalg.norm(o, axis=1, keepdims=True)
    o[:100] *= 0.1                                          # some start inside the bound
    d = rng.uniform(-1, 1, size=(3000, 3)) * (R + r) - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    z = np.linspace(-1, 1, 200) * 1e-5 + r                  # and some graze the top
    o = np.concatenate([o, np.stack([np.full(200, -5.0), np.zeros(200), z], 1)])
    d = np.concatenate([d, np.tile([1.0, 0, 0], (200, 1))])
    a, b = T.intersect(o, d, method="eigen"), T.intersect(o, d)
    assert np.array_equal(np.isfinite(a), np.isfinite(b)) and np.isfinite(a).sum() > 1000
    hit = np.isfinite(a)
    assert np.allclose(a[hit], b[hit], rtol=0, atol=1e-9)


def test_torus_grazing_rays():
    T = Torus(1.0, 0.4)
    for eps, hits in ((-1e-6, True), (1e-6, False)):
        o = np.array([[-10.0, 0.0, 0.4 * (1 + eps)]])
        t = T.intersect(o, np.array([[1.0, 0, 0]]))
        assert np.isfinite(t[0]) == hits
        if hits:
            assert torus_implicit_error(o + t[:, None] * [1, 0, 0], 1.0, 0.4)[0] < 1e-9


# -- texture sampling ------------------------------------------------------------------------
def test_sample_2d_hand_computed_blends():
    img = np.array([[[0.0], [100.0]], [[200.0], [40.0]]])      # (H=2, W=2, 1)
    f = lambda u, v, **kw: sample_2d(img, np.array([u, v]), **kw)[0]
    assert f(0.5, 0.5, wrap="clamp") == pytest.approx(85.0)
    assert f(0.25, 0.25) == pytest.approx(0.0)
    assert f(0.75, 0.25) == pytest.approx(100.0)
    assert f(0.25, 0.75) == pytest.approx(200.0)               # v runs down the rows
    # x = 0.65 * 2 - 0.5 = 0.8, y = 0.35 * 2 - 0.5 = 0.2
    # weights: columns (0.2, 0.8), rows (0.8, 0.2)
    assert f(0.65, 0.35, wrap="clamp") == pytest.approx(0.8 * 80 + 0.2 * (40 + 32))
    assert f(0.6, 0.4, filter="nearest") == 100.0


ROW = np.array([[[10.0], [20.0], [30.0], [40.0]]])              # (1, 4, 1)


@pytest.mark.parametrize("u,filter,wrap,want", [
    (0.0, "linear", "clamp", 10), (0.0, "linear", "repeat", 25), (0.0, "linear", "mirror", 10),
    (0.0, "linear", "border", 5), (1.0, "linear", "clamp", 40), (1.0, "linear", "repeat", 25),
    (1.0, "linear", "mirror", 40), (1.0, "linear", "border", 20),
    (1.0, "nearest", "clamp", 40), (1.0, "nearest", "repeat", 10), (1.0, "nearest", "mirror", 40),
    (0.999, "nearest", "repeat", 40), (-0.1, "nearest", "clamp", 10),
    (-0.1, "nearest", "repeat", 40), (-0.1, "nearest", "mirror", 10),
    (1.1, "nearest", "repeat", 10), (1.1, "nearest", "mirror", 40),
    (1.1, "linear", "repeat", 13), (1.2, "linear", "mirror", 37), (1.2, "linear", "border", 0),
])
def test_wrap_modes_at_the_edges(u, filter, wrap, want):
    got = sample_2d(ROW, np.array([u, 0.5]), filter=filter, wrap=wrap, border=(0.0,))[0]
    assert got == pytest.approx(want)


def test_sample_3d_hand_computed_trilinear():
    vol = np.arange(8, dtype=float).reshape(2, 2, 2, 1) ** 2    # v[k, j, i] = (4k + 2j + i)^2
    fx, fy, fz = 0.3, 0.6, 0.1
    uvw = (np.array([fx, fy, fz]) + 0.5) / 2
    want = sum(((fx if i else 1 - fx) * (fy if j else 1 - fy) * (fz if k else 1 - fz))
               * (4 * k + 2 * j + i) ** 2 for i in (0, 1) for j in (0, 1) for k in (0, 1))
    assert sample_3d(vol, uvw)[0] == pytest.approx(want)
    assert sample_3d(vol, uvw, filter="nearest")[0] == 4.0      # uvw*2 = (0.8, 1.1, 0.6): (0, 1, 0)
    assert sample_3d(vol, np.array([0.9, 0.1, 0.9]), filter="nearest")[0] == 25.0  # (1, 0, 1)


def test_sample_3d_clamp_is_the_eight_texel_blend_of_its_definition():
    # an independent, point-by-point trilinear clamp-to-edge blend (texel centres at
    # (i + 0.5) / n; tc x addresses the fastest axis)
    rng = np.random.default_rng(0)
    vol = rng.integers(0, 256, size=(5, 6, 7, 3), dtype=np.uint8)
    tc = rng.uniform(-0.2, 1.2, size=(200, 3))
    want = []
    for p in tc:
        acc = np.zeros(3)
        pos = [p[k] * vol.shape[2 - k] - 0.5 for k in range(3)]     # x, y, z
        base = [int(np.floor(c)) for c in pos]
        for corner in np.ndindex(2, 2, 2):
            w, idx = 1.0, []
            for k in range(3):
                f = pos[k] - base[k]
                w *= f if corner[k] else 1.0 - f
                idx.append(min(max(base[k] + corner[k], 0), vol.shape[2 - k] - 1))
            acc += w * vol[idx[2], idx[1], idx[0]]
        want.append(acc)
    assert np.allclose(sample_3d(vol, tc, wrap="clamp") * 255, np.array(want), atol=1e-9)
    assert np.allclose(sample_clamp_linear(vol, tc), np.array(want), atol=1e-9)


@pytest.mark.parametrize("filter", ["nearest", "linear"])
def test_border_equals_the_gpu_padding_emulation(filter):
    rng = np.random.default_rng(1)
    for data, d in ((rng.integers(0, 256, size=(4, 5, 6, 3), dtype=np.uint8), 3),
                    (rng.integers(0, 256, size=(6, 5, 3), dtype=np.uint8), 2)):
        tex = Texture(data, filter=filter, wrap="border", border_color=(0.2, 0.6, 1.0))
        tc = rng.uniform(-0.3, 1.3, size=(400, d))
        scale, offset = tex.coord_transform()
        emulated = (sample_3d if d == 3 else sample_2d)(
            tex.texels()[..., :3], tc * scale[:d] + offset[:d], filter=filter, wrap="clamp")
        assert np.allclose(sample_texture(tex, tc), emulated, atol=1e-12)


# -- supersampling and shading ------------------------------------------------------------------
def test_supersampled_coverage_measures_the_disk_area():
    a = 0.9
    scene = make_scene([make_object("carve", Mesh(*icosphere(1)))], size=64, projection="ortho",
                       light=False)
    ref1 = render_reference(scene, Sphere(a), samples=1)
    ref4 = render_reference(scene, Sphere(a), samples=4)
    assert set(np.unique(ref1.coverage)) == {0.0, 1.0}
    assert np.allclose(ref4.coverage * 16, np.round(ref4.coverage * 16))
    hh = ref4.camera.radius * ref4.camera.margin
    pixel_area = (2 * hh / 64) ** 2
    assert ref4.coverage.sum() * pixel_area == pytest.approx(np.pi * a * a, rel=3e-3)
    edge = (ref4.coverage > 0) & (ref4.coverage < 1)
    assert edge.sum() > 50
    bg = np.array(scene.background)
    mix = ref4.rgb[edge]
    assert np.all(np.abs(mix - bg).max(-1) > 0)                 # blended with the object


def test_light_off_carve_is_the_plain_texture_lookup():
    a = 1.0
    obj = make_object("carve", Mesh(*icosphere(1)), Texture3D(ramp_volume()), rotate=(15, -25, 5))
    scene = make_scene([obj], size=48, light=False)
    ref = render_reference(scene, Sphere(a))
    hits = trace(Sphere(a), ref.camera, *pixel_ndc(48, 48), obj.rotation)
    tc = (hits.p_obj + a) / (2 * a)
    ok = hits.hit & np.all((tc > 1 / 32) & (tc < 31 / 32), axis=-1)
    assert ok.sum() > 300
    assert np.allclose(ref.rgb[ok], 256 * tc[ok] / 255, atol=1e-12)
    assert np.allclose(ref.rgb[~hits.hit], scene.background)


def test_phong_matches_closed_form_at_every_pixel_of_an_ortho_box():
    light = Light(direction=(0.2, 0.5, 1.0))
    obj = make_object("carve", Mesh(*icosphere(1)), Texture3D(ramp_volume()))
    scene = make_scene([obj], size=40, projection="ortho")
    scene.light = light
    ref = render_reference(scene, Box((0.5, 0.5, 0.5)))
    hits = trace(Box((0.5, 0.5, 0.5)), ref.camera, *pixel_ndc(40, 40))
    tc = hits.p_obj + 0.5                    # the front face z = 0.5 samples the last slice
    ok = hits.hit & np.all((tc[..., :2] > 1 / 32) & (tc[..., :2] < 31 / 32), axis=-1)
    assert ok.sum() > 300 and np.allclose(tc[ok][:, 2], 1.0)
    v = np.array([0, 0, 1.0])
    want = np.array([phong_closed_form(np.array([256 * c[0], 256 * c[1], 248]) / 255, v,
                                       light.unit_direction(), v, light) for c in tc[ok]])
    assert np.allclose(ref.rgb[ok], want, atol=1e-12)


# -- metrics ------------------------------------------------------------------------------------
def _disk_case():
    yy, xx = np.mgrid[0:40, 0:40]
    cov = ((xx - 19.5) ** 2 + (yy - 19.5) ** 2 < 14 ** 2).astype(float)
    rng = np.random.default_rng(2)
    bg = np.array([26, 26, 31]) / 255
    ref = np.where(cov[..., None] > 0, rng.integers(60, 200, size=(40, 40, 3)) / 255, bg)
    return ref, cov, bg


def test_erode_by_hand():
    m = np.zeros((10, 10), bool)
    m[2:8, 1:10] = True
    e = erode(m, 2)
    want = np.zeros_like(m)
    want[4:6, 3:10] = True                  # the image border does not erode
    assert np.array_equal(e, want)
    assert np.array_equal(erode(m, 0), m)


def test_compare_counts_known_errors():
    ref, cov, bg = _disk_case()
    gpu = np.round(ref * 255).astype(np.uint8)
    interior = np.zeros((40, 40), bool)
    for y in range(40):
        for x in range(40):
            interior[y, x] = all(0 <= y + dy < 40 and 0 <= x + dx < 40 and cov[y + dy, x + dx] >= 1
                                 or not (0 <= y + dy < 40 and 0 <= x + dx < 40)
                                 for dy in (-1, 0, 1) for dx in (-1, 0, 1))
    ys, xs = np.nonzero(interior)
    gpu[ys[:5], xs[:5], 0] += 6
    gpu[0, 0] = (255, 0, 0)                                     # covered where it should not be
    gpu[1, 3] = (200, 0, 0)
    gpu[ys[10], xs[10]] = np.round(bg * 255)                    # a hole in the object
    c = compare(gpu, ref, cov)
    n = int(interior.sum())
    assert c["covered"] == n
    assert c["max"] == pytest.approx(np.abs(ref[ys[10], xs[10]] * 255 - np.round(bg * 255)).max())
    err2 = 5 * 36 + np.sum((ref[ys[10], xs[10]] * 255 - np.round(bg * 255)) ** 2)
    assert c["rms"] == pytest.approx(np.sqrt(err2 / (3 * n)))
    assert c["psnr"] == pytest.approx(20 * np.log10(255 / c["rms"]))
    assert c["silhouette_mismatches"] == 3
    perfect = compare(np.round(ref * 255).astype(np.uint8), ref, cov)
    assert perfect["rms"] == 0 and perfect["psnr"] == float("inf")
    assert perfect["silhouette_mismatches"] == 0


def test_error_image_marks_the_worst_pixel_white(tmp_path):
    import imageio.v3 as iio
    ref, cov, _ = _disk_case()
    gpu = np.round(ref * 255).astype(np.uint8)
    gpu[20, 20, 1] += 10
    gpu[21, 20, 1] += 5
    path = tmp_path / "err.png"
    img = error_image(gpu, ref, path)
    assert tuple(img[20, 20]) == (255, 255, 255)
    assert tuple(img[21, 20]) == tuple(heat_ramp(0.5))
    assert img.sum() == 3 * 255 + heat_ramp(0.5).astype(int).sum()
    assert np.array_equal(iio.imread(path), img)
    assert tuple(heat_ramp(0.0)) == (0, 0, 0) and tuple(heat_ramp(1 / 3)) == (255, 0, 0)


# -- the GPU against the reference --------------------------------------------------------------
def smooth_volume(n=32):
    """Low-frequency sinusoids along x and y and a ramp along z (uint8 RGB)."""
    z, y, x = np.meshgrid(*(3 * [(np.arange(n) + 0.5) / n]), indexing="ij")
    vol = np.stack([0.5 + 0.4 * np.sin(2 * np.pi * x + 1), 0.5 + 0.4 * np.cos(2 * np.pi * y),
                    0.3 + 0.6 * z], -1)
    return np.round(vol * 255).astype(np.uint8)


def smooth_tile(n=64):
    """A seamlessly tileable low-frequency image (one period each way)."""
    v, u = np.meshgrid((np.arange(n) + 0.5) / n, (np.arange(n) + 0.5) / n, indexing="ij")
    img = np.stack([0.5 + 0.35 * np.sin(2 * np.pi * u), 0.5 + 0.35 * np.cos(2 * np.pi * v),
                    0.45 + 0.2 * np.sin(2 * np.pi * (u + v))], -1)
    return np.round(img * 255).astype(np.uint8)


def smooth_probe(n=128):
    """A smooth sphere map: colours ramp with s and t (no mipmaps: sampled at level 0)."""
    t, s = np.meshgrid(1 - (np.arange(n) + 0.5) / n, (np.arange(n) + 0.5) / n, indexing="ij")
    img = np.stack([0.15 + 0.7 * s, 0.15 + 0.7 * t, 0.5 + 0.3 * np.sin(2 * np.pi * s)], -1)
    return np.round(img * 255).astype(np.uint8)


def gpu_vs_reference(renderer, obj, shape, size=128, msaa=4, samples=4, **scene_kw):
    scene = make_scene([obj], size=size, msaa=msaa, **scene_kw)
    img = renderer.render(scene)
    ref = render_reference(scene, shape, samples=samples)
    cam = frame_view(scene).camera
    assert np.allclose(cam.view_proj(), ref.camera.view_proj(), rtol=1e-12, atol=1e-12)
    return compare(img, ref.rgb, ref.coverage)


@pytest.mark.gpu
@pytest.mark.parametrize("projection", ["perspective", "ortho"])
@pytest.mark.parametrize("msaa", [1, 4])
def test_gpu_carve_sphere_matches_reference(renderer, projection, msaa):
    # measured (icosphere(4), 128 px, the sphere framed by its bounding sphere so about
    # 115 px across): RMS 0.38-0.41, max 2.6-3.7, 0-5 mismatches along a ~360 px outline
    # (8-bit rounding alone gives RMS 0.29)
    obj = make_object("carve", Mesh(*icosphere(4)), Texture3D(smooth_volume()), rotate=(30, 40, 10))
    c = gpu_vs_reference(renderer, obj, Sphere(1.0), msaa=msaa, samples=msaa,
                         projection=projection)
    assert c["covered"] > 3000
    assert c["rms"] < 0.55, c
    assert c["max"] < 5.0, c
    assert c["silhouette_mismatches"] <= 8, c


@pytest.mark.gpu
def test_gpu_carve_error_falls_with_tessellation(renderer):
    errs = []                                   # measured RMS 10.7 and 0.40
    for k in (1, 4):
        obj = make_object("carve", Mesh(*icosphere(k)), Texture3D(smooth_volume()), rotate=(30, 40, 10))
        errs.append(gpu_vs_reference(renderer, obj, Sphere(1.0), msaa=1, samples=1)["rms"])
    assert errs[1] < 0.5 * errs[0], errs


@pytest.mark.gpu
def test_gpu_carve_default_marble(renderer):
    # default quality (built-in sphere, marble with 3D mipmaps, LOD bias -0.75, MSAA 4):
    # RMS 1.60, max 28 measured with the sphere framed by its bounding sphere (2.46 when
    # it was framed by the box's half-diagonal, 3.68 without mipmaps). The 128^3 marble is minified
    # about 2x at this size and the GPU samples one quadrilinear tap per pixel where the
    # supersampled reference averages 16 taps of level 0 (bench/TIME_VS_ERROR.md).
    obj = make_object("carve", "builtin:sphere", rotate=(30, 40, 10))
    c = gpu_vs_reference(renderer, obj, Sphere(1.0))
    assert c["rms"] < 1.8, c
    assert c["silhouette_mismatches"] <= 4, c


@pytest.mark.gpu
@pytest.mark.parametrize("lookup,projection", [("normal", "ortho"), ("reflect", "perspective"),
                                               ("reflect", "ortho")])
def test_gpu_mirror_formulas_match_reference(renderer, lookup, projection):
    probe = Texture2D(smooth_probe(), wrap="clamp", mipmaps=False)
    obj = make_object("mirror", Mesh(*icosphere(4)), probe, rotate=(30, 40, 10), lookup=lookup)
    c = gpu_vs_reference(renderer, obj, Sphere(1.0), msaa=1, samples=1, projection=projection)
    assert c["rms"] < 0.5, c                    # measured 0.34-0.35, max 1.4-1.7
    assert c["max"] < 3.0, c


@pytest.mark.gpu
def test_gpu_mirror_reflect_lookup_is_what_the_reference_calls_reflect(renderer):
    """Under a wide perspective the two lookups differ; the GPU's reflect render is near the
    reference's reflect image and far from its normal one."""
    probe = Texture2D(smooth_probe(), wrap="clamp", mipmaps=False)
    errs = {}
    for ref_lookup in ("reflect", "normal"):
        obj = make_object("mirror", Mesh(*icosphere(4)), probe, lookup="reflect")
        scene = make_scene([obj], size=96, msaa=1, fovy=70.0)
        img = renderer.render(scene)
        ref_obj = make_object("mirror", Mesh(*icosphere(1)), probe, lookup=ref_lookup)
        ref = render_reference(make_scene([ref_obj], size=96, fovy=70.0), Sphere(1.0))
        errs[ref_lookup] = compare(img, ref.rgb, ref.coverage)["rms"]
    # measured RMS 0.36 against reflect, 5.75 against normal
    assert errs["reflect"] < 0.5 and errs["normal"] > 4 * errs["reflect"], errs


@pytest.mark.gpu
def test_gpu_mirror_per_vertex_lookup_matches_reference(renderer):
    """evaluate="vertex": tc computed per vertex and interpolated. Measured at 128 px,
    fovy 70: icosphere(4) RMS 0.32 (per fragment 0.32), icosphere(2) 0.80 (per fragment
    1.12: the vertices lie on the sphere, the fragments on the flat triangles)."""
    probe = Texture2D(smooth_probe(), wrap="clamp", mipmaps=False)
    err, imgs = {}, {}
    for k in (2, 4):
        for ev in ("fragment", "vertex"):
            obj = make_object("mirror", Mesh(*icosphere(k)), probe, rotate=(30, 40, 10))
            obj.params["evaluate"] = ev
            scene = make_scene([obj], size=128, msaa=1, fovy=70.0)
            imgs[k, ev] = renderer.render(scene)
            ref = render_reference(scene, Sphere(1.0))
            err[k, ev] = compare(imgs[k, ev], ref.rgb, ref.coverage)["rms"]
    assert err[4, "vertex"] < 0.5 and err[2, "vertex"] < err[2, "fragment"], err
    assert np.abs(imgs[2, "vertex"].astype(int) - imgs[2, "fragment"]).max() >= 2   # it is used


@pytest.mark.gpu
def test_gpu_mirror_default_quality(renderer):
    # built-in sphere (framed by its bounding sphere, ~115 px across; shaded with the
    # sphere's normal, surface="sphere"), hills probe with mipmaps, reflect lookup, LOD bias
    # -0.25, MSAA 4 vs 4x4 reference: RMS 1.17 measured (1.98 with the interpolated normals of
    # icosphere(4); test_accuracy_mirror.py has the rest)
    obj = make_object("mirror", "builtin:sphere", rotate=(30, 40, 10))
    c = gpu_vs_reference(renderer, obj, Sphere(1.0))
    assert c["rms"] < 1.4, c
    assert c["silhouette_mismatches"] <= 4, c


@pytest.mark.gpu
def test_gpu_torus_matches_reference_with_a_smooth_tile(renderer):
    # the formulas, on a fine fixed grid: RMS 0.36, max 2.9 (40x80, the former auto grid: 0.40, 3.2)
    tile = Texture2D(smooth_tile(), wrap="repeat", mipmaps=False)
    obj = make_object("torus", texture=tile, tiles=(1, 2), rotate=(30, 40, 10), segments=(64, 128))
    c = gpu_vs_reference(renderer, obj, None, msaa=4, samples=4)
    assert c["covered"] > 6000
    assert c["rms"] < 0.5, c
    assert c["max"] < 4.5, c
    assert c["silhouette_mismatches"] <= 4, c


@pytest.mark.gpu
def test_gpu_torus_default_quality(renderer):
    # default torus (automatic segments at 0.25 px: 24x48 here, brick tiled 2x10 with
    # Lanczos-2 mip levels, two taps along the footprint at LOD bias -1, the shaded point
    # moved onto the true surface, MSAA 4): RMS 1.60 measured at 128 px (3.06 with one
    # hardware tap, box mips, the flat triangle's uv and 40x80; bench/TIME_VS_ERROR.md).
    obj = make_object("torus", rotate=(30, 40, 10))
    c = gpu_vs_reference(renderer, obj, None)
    assert c["rms"] < 1.8, c
    assert c["silhouette_mismatches"] <= 4, c


def torus_errors(renderer, variants: dict) -> dict:
    """Interior RMS of default tori (128 px, MSAA 4) with ``variants`` {name: params}
    against one 4x4 reference (the truth does not depend on these knobs)."""
    scene = make_scene([make_object("torus", rotate=(30, 40, 10))], size=128)
    ref = render_reference(scene, None, samples=4)
    out = {}
    for name, params in variants.items():
        obj = make_object("torus", rotate=(30, 40, 10))
        obj.params.update(params)
        out[name] = compare(renderer.render(make_scene([obj], size=128)), ref.rgb, ref.coverage)["rms"]
    return out


@pytest.mark.gpu
def test_gpu_torus_on_surface_and_footprint_taps(renderer):
    # measured at 128 px: on the surface, 24x48 1.60 and 128x256 1.57; on the flat
    # triangles 24x48 3.28; one hardware tap 2.79, four taps 1.52
    err = torus_errors(renderer, {
        "on 24": {"segments": (24, 48)}, "on 128": {"segments": (128, 256)},
        "off 24": {"segments": (24, 48), "on_surface": False},
        "taps 0": {"taps": 0}, "taps 2": {}, "taps 4": {"taps": 4}})
    assert abs(err["on 24"] - err["on 128"]) < 0.1, err      # the interior is free of the grid
    assert err["off 24"] > err["on 24"] + 0.3, err
    assert err["taps 2"] < 0.7 * err["taps 0"] and err["taps 4"] < err["taps 2"], err
    assert err["taps 2"] < 2.0, err


# -- texture filter options (the knobs bench/time_vs_error.py sweeps) -----------------------------
def test_mip_chain_has_webgpu_level_sizes_and_preserves_the_mean():
    from wgpu_tex.scene.textures import mip_chain
    rng = np.random.default_rng(4)
    img = rng.integers(0, 256, size=(5, 7, 4), dtype=np.uint8)
    levels = mip_chain(img)
    assert [lv.shape[:2] for lv in levels] == [(5, 7), (2, 3), (1, 1)]   # max(1, n // 2)
    # odd axes: each new texel averages the n / m source texels under it, by area
    rows = np.array([[0.4, 0.4, 0.2, 0, 0], [0, 0, 0.2, 0.4, 0.4]])          # 5 -> 2
    cols = np.array([[1, 1, 1 / 3, 0, 0, 0, 0], [0, 0, 2 / 3, 1, 2 / 3, 0, 0],
                     [0, 0, 0, 0, 1 / 3, 1, 1]]) * 3 / 7                     # 7 -> 3
    want = np.einsum("ai,bj,ijc->abc", rows, cols, img.astype(float))
    assert np.abs(levels[1].astype(float) - want).max() <= 0.5 + 1e-6
    assert abs(levels[-1][0, 0].astype(float) - img.reshape(-1, 4).mean(0)).max() <= 1.5
    vol = rng.integers(0, 256, size=(4, 4, 4, 4), dtype=np.uint8)
    v = mip_chain(vol)
    assert [lv.shape[:3] for lv in v] == [(4, 4, 4), (2, 2, 2), (1, 1, 1)]
    box = vol.astype(float).reshape(2, 2, 2, 2, 2, 2, 4).mean(axis=(1, 3, 5))
    assert np.abs(v[1].astype(float) - box).max() <= 0.5


def test_anisotropy_option_follows_the_webgpu_rule():
    data = np.zeros((8, 8, 3), np.uint8)
    d = Texture2D(data, anisotropy=4).sampler_descriptor()
    assert d["max_anisotropy"] == 4
    assert d["mag_filter"] == d["min_filter"] == d["mipmap_filter"] == "linear"
    d = Texture2D(data, anisotropy=4, mipmaps=False).sampler_descriptor()
    assert d["max_anisotropy"] == 4 and d["mipmap_filter"] == "linear"   # one level: no effect
    d = Texture2D(data, anisotropy=4, filter="nearest").sampler_descriptor()
    assert "max_anisotropy" not in d                                      # nearest: not allowed
    assert "max_anisotropy" not in Texture2D(data).sampler_descriptor()   # default 1
    assert Texture2D(data, anisotropy=4).sampler_key() != Texture2D(data).sampler_key()
    for bad in (0, 17, 2.5, True):
        with pytest.raises(Exception, match="anisotropy"):
            Texture2D(data, anisotropy=bad)


@pytest.mark.gpu
def test_gpu_odd_sized_mipmapped_texture_uploads_and_samples(renderer):
    tex = Texture2D(np.full((5, 7, 3), (200, 100, 50), np.uint8), wrap="repeat")
    obj = make_object("torus", texture=tex, tiles=(1, 1))
    img = renderer.render(make_scene([obj], size=48, msaa=1, light=False))
    covered = (img[..., :3] != np.round(np.array([0.1, 0.1, 0.12]) * 255)).any(-1)
    assert covered.sum() > 200
    assert np.abs(img[covered][:, :3].astype(int) - [200, 100, 50]).max() <= 1


@pytest.mark.gpu
def test_gpu_filter_options_change_the_error_as_measured(renderer):
    # measured at 128 px (MSAA 4): torus brick bias 0 8.51, anisotropic x4 6.56;
    # carve marble without mipmaps 3.68, with 3D mipmaps and the default bias 2.46
    from wgpu_tex.techniques import default_texture
    brick = default_texture("brick")
    iso = make_object("torus", texture=Texture2D(brick.data, wrap="repeat"), rotate=(30, 40, 10))
    aniso = make_object("torus", texture=Texture2D(brick.data, wrap="repeat", anisotropy=4),
                        rotate=(30, 40, 10))
    # one hardware tap each, box mip levels, on the true surface (the default): llvmpipe's
    # anisotropic filter takes its footprint from the coordinates across a pixel quad, so
    # a helper pixel off the silhouette whose on-surface coordinate lands tiles away once
    # made this 128 px frame take minutes; the coordinate is now held within a grid cell
    for o in (iso, aniso):
        o.params.update(lod_bias=0.0, taps=0)
    e_iso = gpu_vs_reference(renderer, iso, None)["rms"]
    e_aniso = gpu_vs_reference(renderer, aniso, None)["rms"]
    assert e_aniso < 0.8 * e_iso, (e_iso, e_aniso)
    marble = default_texture("marble")
    flat = make_object("carve", "builtin:sphere", Texture3D(marble.data, mipmaps=False),
                       rotate=(30, 40, 10))
    mipped = make_object("carve", "builtin:sphere", rotate=(30, 40, 10))
    assert marble.uses_mipmaps()
    # zoomed out so the 128^3 marble is minified about 3.5x (mipmaps matter there)
    far = 1 / np.sqrt(3)
    e_flat = gpu_vs_reference(renderer, flat, Sphere(1.0), zoom=far)["rms"]
    e_mip = gpu_vs_reference(renderer, mipped, Sphere(1.0), zoom=far)["rms"]
    assert e_mip < 0.8 * e_flat, (e_flat, e_mip)


@pytest.mark.parametrize("name", ["lanczos2", "lanczos3", "kaiser"])
def test_filtered_mip_chain_sizes_constants_mean_and_wrap(name):
    from wgpu_tex.scene.textures import filtered_mip_chain, mip_chain
    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, (32, 16, 4)).astype(np.uint8)
    levels = filtered_mip_chain(img, name, "repeat")
    assert [lv.shape for lv in levels] == [lv.shape for lv in mip_chain(img)]
    assert all(lv.dtype == np.uint8 for lv in levels)
    assert abs(float(levels[1].astype(float).mean()) - float(img.astype(float).mean())) < 0.5
    flat = np.full((16, 16, 4), 77, np.uint8)
    assert all((lv == 77).all() for lv in filtered_mip_chain(flat, name, "clamp"))
    # repeat: shifting the texture by 2 texels shifts level 1 by 1 (a periodic filter)
    rolled = filtered_mip_chain(np.roll(img, 2, axis=1), name, "repeat")[1]
    assert np.array_equal(rolled, np.roll(levels[1], 1, axis=1))
    # less aliasing than the box: a 3-texel-period line pattern, above level 1's Nyquist
    # rate, must vanish there; the box keeps an aliased beat (std 47 against 14 / 4.7 / 4.7)
    x = np.arange(96)
    lines = (((x % 3) == 0) * 200 + 20).astype(np.uint8)
    lines = np.ascontiguousarray(np.broadcast_to(lines[None, :, None], (8, 96, 4)))
    ours = filtered_mip_chain(lines, name, "repeat")[1].astype(float)
    box = mip_chain(lines)[1].astype(float)
    assert ours.std() < 0.35 * box.std()


def test_texture_mip_filter_option_box_is_the_mip_chain():
    from wgpu_tex.scene.textures import mip_chain
    from wgpu_tex.errors import BadInputError
    img = np.random.default_rng(1).integers(0, 256, (8, 8, 3)).astype(np.uint8)
    tex = Texture2D(img)
    texels = tex.texels()
    assert all(np.array_equal(a, b) for a, b in zip(tex.mip_levels(texels), mip_chain(texels)))
    assert len(Texture2D(img, mipmaps=False).mip_levels(texels)) == 1
    assert not np.array_equal(Texture2D(img, mip_filter="lanczos2").mip_levels(texels)[1],
                              mip_chain(texels)[1])
    with pytest.raises(BadInputError, match="mip_filter"):
        Texture2D(img, mip_filter="bicubic")
