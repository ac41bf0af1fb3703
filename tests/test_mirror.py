"""mirror: the sphere-map lookup against numpy (CPU reference and ideal-sphere ground truth),
the orientation convention, the hills probe's sky and ground, rotation, the rim (no NaN,
no sample from outside the disk), normal vs reflect, and the make-probe command.

Measured on lavapipe (llvmpipe, LLVM 15), 128 px, msaa 1; bounds are about twice these:
- sphere.t + kitchen probe, ortho, vs the probe at the *ideal* sphere's tc: RMS 4.9 levels
  (pixels with |n.xy| < 0.99; 6.6 over the whole silhouette), all tessellation: against a
  CPU rasterisation of the same mesh (interpolated normals) RMS 0.34, max 0.98;
- sphere rotations: RMS 5.0-7.1 between a rotated and the unrotated render (tessellation
  again; 0 for a 90-degree rotation, which maps sphere.t onto itself);
- rotated vs pre-rotated bunny / teapot: at most 1 level, on 0-2 pixels;
- perspective (fov 40), sphere vs the exactly reflected eye ray: reflect RMS 5.5-5.7,
  normal RMS 24.6 (zoom 1) and 35.8 (zoom 2).
"""
from __future__ import annotations

import os

import numpy as np
import pytest

from wgpu_tex.scene.view import frame_view
from wgpu_tex.scene import procedural as resources
from wgpu_tex.api import make_object, make_scene
from wgpu_tex.scene.camera import Camera, pixel_ndc, rotation_matrix
from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.geometry import bounding_box, prepare_mesh
from wgpu_tex.io import load_image, load_mesh
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.techniques import mirror
from wgpu_tex.techniques.mirror import sample_bilinear, sphere_map_tc
from wgpu_tex.scene.textures import Texture2D

from conftest import SHARED_DATA

N = 128                 # render size for the exact tests
SPHERE_PX = 60          # wanted radius of the unit sphere in pixels (of N / 2 = 64)
MAP = 256               # size of the course's probes


# ----------------------------------------------------------------------------- data

def _data(rel):
    path = SHARED_DATA / rel
    if not path.is_file():
        if os.environ.get("CI"):
            pytest.fail(f"CI: course data file {path} is missing")
        pytest.skip(f"{path} not present")
    return path


@pytest.fixture(scope="module")
def sphere():
    return load_mesh(_data("models/sphere.t"))


@pytest.fixture(scope="module")
def bunny():
    return load_mesh(_data("models/bunny.t"))


@pytest.fixture(scope="module")
def teapot():
    return load_mesh(_data("models/teapot.obj"))


@pytest.fixture(scope="module")
def kitchen():
    return load_image(_data("envmaps/kitchen_probe.ppm"))[..., :3]


def outside_disk(size):
    """Texels whose centre lies outside the map's disk."""
    c = (np.arange(size) + 0.5) / size * 2 - 1
    x, y = np.meshgrid(c, c)
    return x * x + y * y > 1.0


# ----------------------------------------------------------------------------- helpers

def sphere_zoom(sphere_mesh):
    """Zoom that makes the unit sphere SPHERE_PX pixels in radius under the ortho camera:
    the camera frames the mesh's bounding sphere (radius 1 for a unit sphere) with
    half-height radius * margin / zoom."""
    radius = prepare_mesh(sphere_mesh).radius
    return radius * Camera().margin * (N / 2) / SPHERE_PX


def render(renderer, mesh, texture=None, *, lookup="reflect", projection="ortho", zoom=1.0,
           rotate=(0.0, 0.0, 0.0), msaa=1, size=N, background=(0.0, 0.0, 0.0)):
    obj = make_object("mirror", mesh, texture, lookup=lookup, rotate=rotate)
    scene = make_scene([obj], size=size, projection=projection, zoom=zoom, light=False,
                       msaa=msaa, background=background)
    return renderer.render(scene), frame_view(scene).camera


def unit_sphere_hits(cam, size=N, shift=(0.0, 0.0)):
    """Per pixel: hit mask, hit point (= the true normal) and unit ray of the camera's rays
    against the exact unit sphere."""
    x, y = pixel_ndc(size, size)
    o, d = cam.ray(x + shift[0] * 2 / size, y + shift[1] * 2 / size)
    b = np.einsum("...i,...i->...", o, d)
    disc = b * b - (np.einsum("...i,...i->...", o, o) - 1.0)
    hit = disc > 0
    p = o + (-b - np.sqrt(np.maximum(disc, 0.0)))[..., None] * d
    return hit, p, d


def raster_ortho_normals(prep, view_proj, size=N):
    """CPU z-buffered rasterisation of a prepared mesh: coverage of pixel centres and the
    linearly interpolated vertex normal there (what the GPU interpolates, for ortho)."""
    P = np.c_[prep.positions_rel.astype(np.float64), np.ones(len(prep.positions_rel))] @ view_proj.T
    ndc = P[:, :3] / P[:, 3:]
    sx = (ndc[:, 0] + 1) * 0.5 * size - 0.5
    sy = (1 - ndc[:, 1]) * 0.5 * size - 0.5
    z = ndc[:, 2]
    nrm = prep.normals.astype(np.float64)
    depth = np.full((size, size), np.inf)
    out = np.zeros((size, size, 3))
    for a, b, c in prep.triangles.astype(np.int64):
        xs, ys = sx[[a, b, c]], sy[[a, b, c]]
        x0, x1 = max(int(np.ceil(xs.min())), 0), min(int(np.floor(xs.max())), size - 1)
        y0, y1 = max(int(np.ceil(ys.min())), 0), min(int(np.floor(ys.max())), size - 1)
        det = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (xs[2] - xs[0]) * (ys[1] - ys[0])
        if x0 > x1 or y0 > y1 or abs(det) < 1e-12:
            continue
        X, Y = np.meshgrid(np.arange(x0, x1 + 1), np.arange(y0, y1 + 1))
        l1 = ((X - xs[0]) * (ys[2] - ys[0]) - (xs[2] - xs[0]) * (Y - ys[0])) / det
        l2 = ((xs[1] - xs[0]) * (Y - ys[0]) - (X - xs[0]) * (ys[1] - ys[0])) / det
        l0 = 1 - l1 - l2
        ins = (l0 >= 0) & (l1 >= 0) & (l2 >= 0)
        zz = l0 * z[a] + l1 * z[b] + l2 * z[c]
        ins &= zz < depth[Y, X]
        X, Y = X[ins], Y[ins]
        depth[Y, X] = zz[ins]
        out[Y, X] = l0[ins, None] * nrm[a] + l1[ins, None] * nrm[b] + l2[ins, None] * nrm[c]
    return np.isfinite(depth), out


def rms(a, b):
    return float(np.sqrt(np.mean((np.asarray(a, float) - np.asarray(b, float)) ** 2)))


def caged(mesh, R):
    """``mesh`` plus 12 invisible (zero-area) triangles at c0 +- a e_i and c0 + R^-1 (+- a e_i)
    (c0 the bbox centre, a just over the farthest vertex's distance from it): the bbox of
    the result and of its rotation by R about c0 are both c0 + [-a, a]^3, so the renderer
    frames ``mesh`` rotated by R and the pre-rotated mesh identically."""
    lo, hi = bounding_box(mesh)
    c0 = (lo + hi) / 2
    used = np.unique(mesh.triangles)
    a = 1.01 * np.linalg.norm(mesh.positions[used] - c0, axis=1).max()
    axes = np.concatenate([np.eye(3), -np.eye(3)]) * a
    pts = np.concatenate([axes, axes @ R]) + c0          # rows p @ R = R^T p = R^-1 p
    n = mesh.n_vertices
    extra = np.repeat(np.arange(n, n + len(pts))[:, None], 3, axis=1)
    return Mesh(np.concatenate([mesh.positions, pts]), np.concatenate([mesh.triangles, extra]),
                name=mesh.name + "+cage"), c0


# ----------------------------------------------------------------------------- CPU


def test_technique_constants():
    t = mirror.TECHNIQUE
    default = t.constants_for({})
    assert default["LOOKUP"] == 1 and default["PER_VERTEX"] == 0  # reflect, per fragment
    assert set(default) == {"LOOKUP", "PER_VERTEX", "LOD_BIAS", "SPHERE", "SUBPIXELS"}
    assert default["SPHERE"] == 0 and default["SUBPIXELS"] == 1
    assert t.constants_for({"lookup": "normal"})["LOOKUP"] == 0
    assert t.constants_for({"evaluate": "vertex"})["PER_VERTEX"] == 1
    assert not t.lit and t.texture.dimension == "2d" and t.attributes == ("position", "normal")
    with pytest.raises(BadInputError):
        t.constants_for({"lookup": "cube"})


def test_reference_lookup_formulas():
    rng = np.random.default_rng(3)
    n = rng.normal(size=(2000, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    front = n[:, 2] > 0
    u = np.array([0.0, 0.0, -1.0])
    tn = sphere_map_tc(n, u, "normal")
    tr = sphere_map_tc(n, u, "reflect")
    np.testing.assert_allclose(tn[front], 0.5 + 0.5 * n[front, :2], atol=1e-12)
    np.testing.assert_allclose(tr, tn, atol=1e-9)                 # parallel view: identical
    # facing away: the rim point toward n.xy
    np.testing.assert_allclose(np.linalg.norm(tn[~front] - 0.5, axis=1), 0.5, atol=1e-12)
    # reflect under perspective: the map's own normal for the reflected direction
    u2 = rng.normal(size=(2000, 3)) + [0, 0, -4]
    u2 /= np.linalg.norm(u2, axis=1, keepdims=True)
    ok = np.einsum("ij,ij->i", n, u2) < 0
    r = u2 - 2 * n * np.einsum("ij,ij->i", n, u2)[:, None]
    tc = sphere_map_tc(n, u2, "reflect")[ok]
    d, inside = resources.sphere_map_direction(tc[:, 0], tc[:, 1])
    assert inside.all()
    np.testing.assert_allclose(d, r[ok], atol=1e-9)


def test_reference_rim_no_nan_and_inside_disk():
    u = np.array([0.0, 0.0, -1.0])
    singular = np.array([[0, 0, -1.0], [0, 0, 0.0], [1e-20, 0, -1], [1, 0, 0], [0, -1, 1e-12]])
    for lookup in ("normal", "reflect"):
        tc = sphere_map_tc(singular, u, lookup, texels=MAP)
        assert np.isfinite(tc).all()
        assert (np.linalg.norm(tc - 0.5, axis=1) <= 0.5 - 1.5 / MAP + 1e-12).all()
    # zero normal faces the viewer: the centre of the map
    np.testing.assert_allclose(sphere_map_tc(singular[1], u, "reflect"), [0.5, 0.5])


# ----------------------------------------------------------------------------- GPU: sphere.t


@pytest.mark.gpu
def test_sphere_reproduces_kitchen_probe(renderer, sphere, kitchen):
    tex = Texture2D(kitchen, mipmaps=False, wrap="clamp")      # level 0, as the reference
    img, cam = render(renderer, sphere, tex, zoom=sphere_zoom(sphere))
    rgb = img[..., :3].astype(float)
    hit, p, d = unit_sphere_hits(cam)
    covered = rgb.max(-1) > 0
    assert not (covered & ~hit).any()              # the mesh lies inside the unit sphere
    inner = hit & covered & (np.hypot(p[..., 0], p[..., 1]) < 0.99)
    assert inner.sum() > 0.9 * np.pi * SPHERE_PX ** 2 * 0.98
    ideal = sample_bilinear(kitchen, sphere_map_tc(p, d, "reflect", MAP))
    err = rms(rgb[inner], ideal[inner])
    assert err < 10.0, err                        # measured 4.9: the tessellation's normals
    # not flipped, not mirrored: the upright probe fits far better than its flips
    for flipped in (kitchen[::-1], kitchen[:, ::-1], kitchen[::-1, ::-1]):
        other = sample_bilinear(flipped, sphere_map_tc(p, d, "reflect", MAP))
        assert rms(rgb[inner], other[inner]) > 3 * err
    # against the same mesh rasterised on the CPU the shader is exact to rounding
    cov, nrm = raster_ortho_normals(prepare_mesh(sphere), cam.view_proj())
    assert (cov == covered).mean() > 0.999
    both = cov & covered
    exact = sample_bilinear(kitchen, sphere_map_tc(nrm, cam.ray(0, 0)[1], "normal", MAP))
    diff = np.abs(rgb[both] - exact[both])
    assert diff.max() <= 2.0 and rms(rgb[both], exact[both]) < 0.7, (diff.max(), rms(rgb[both], exact[both]))


@pytest.mark.gpu
def test_orientation_matches_image_viewer(renderer, sphere):
    """Quadrants of the map (as an image viewer shows it: row 0 on top) land on the same
    quadrants of the rendered ball."""
    colours = {(0, 0): (255, 0, 0), (0, 1): (0, 255, 0), (1, 0): (0, 0, 255), (1, 1): (255, 255, 0)}
    env = np.zeros((MAP, MAP, 3), np.uint8)
    h = MAP // 2
    for (row, col), c in colours.items():
        env[row * h:(row + 1) * h, col * h:(col + 1) * h] = c
    img, _ = render(renderer, sphere, Texture2D(env), zoom=sphere_zoom(sphere))
    c, k = N // 2, SPHERE_PX // 2
    for (row, col), colour in colours.items():
        y, x = c + (2 * row - 1) * k, c + (2 * col - 1) * k    # centre of that quadrant
        assert tuple(img[y, x, :3]) == colour, ((row, col), img[y, x])


@pytest.mark.gpu
def test_hills_probe_sky_and_ground(renderer, sphere):
    """Default environment: where the reflected ray is sky (resources.is_sky) the pixel is
    sky-coloured (blue > green), elsewhere ground- or hill-coloured (green > blue); a band
    of 1.5 px around the horizon/hill line, the sun's glow and the rim are not judged."""
    img, cam = render(renderer, sphere, None, zoom=sphere_zoom(sphere))
    hit, p, d = unit_sphere_hits(cam)
    r = d - 2 * p * np.einsum("...i,...i->...", p, d)[..., None]
    sky = resources.is_sky(r)
    band = np.zeros_like(sky)
    for sx in (-1.5, 0.0, 1.5):
        for sy in (-1.5, 0.0, 1.5):
            h2, p2, d2 = unit_sphere_hits(cam, shift=(sx, sy))
            r2 = d2 - 2 * p2 * np.einsum("...i,...i->...", p2, d2)[..., None]
            band |= (resources.is_sky(r2) != sky) | ~h2
    rn = r / np.linalg.norm(r, axis=-1, keepdims=True)
    sun = np.degrees(np.arccos(np.clip(rn @ resources.SUN_DIRECTION, -1, 1)))
    judged = hit & ~band & (sun > 15) & (np.hypot(p[..., 0], p[..., 1]) < 0.97)
    assert (judged & sky).sum() > 3000 and (judged & ~sky).sum() > 3000
    rgb = img[..., :3].astype(int)
    blue_minus_green = rgb[..., 2] - rgb[..., 1]
    assert (blue_minus_green[judged & sky] > 10).all()
    assert (blue_minus_green[judged & ~sky] < -10).all()


@pytest.mark.gpu
def test_rotating_the_sphere_keeps_the_image(renderer, sphere, kitchen):
    tex = Texture2D(kitchen, mipmaps=False, wrap="clamp")
    zoom = sphere_zoom(sphere)
    base, _ = render(renderer, sphere, tex, zoom=zoom)
    same, _ = render(renderer, sphere, tex, zoom=zoom, rotate=(90, 0, 0))
    assert np.array_equal(same, base)             # sphere.t maps onto itself
    covered = base[..., :3].max(-1) > 0
    for rot in [(37, -58, 113), (0, 0, 45), (12, 200, -75)]:
        img, _ = render(renderer, sphere, tex, zoom=zoom, rotate=rot)
        both = covered & (img[..., :3].max(-1) > 0)
        assert (both == covered).mean() > 0.998
        # differences are the tessellation's (normals of a rotated tessellation): RMS
        # 5-7 measured; an environment turning with the model gives RMS > 30
        assert rms(img[..., :3][both], base[..., :3][both]) < 14.0, rot
        assert np.abs(img[..., :3][both].astype(int) - base[..., :3][both]).mean() < 6.0, rot


# ----------------------------------------------------------------------------- GPU: models


@pytest.mark.gpu
@pytest.mark.parametrize("model", ["bunny", "teapot"])
@pytest.mark.parametrize("projection,lookup", [("ortho", "normal"), ("perspective", "reflect")])
def test_rotation_equals_prerotated_mesh(renderer, request, kitchen, model, projection, lookup):
    """``rotate=(rx, ry, rz)`` renders like the mesh rotated about its bbox centre on the
    CPU. Both are framed by the bbox, which a rotation changes; ``caged`` makes the two
    bboxes equal, so the cameras agree exactly."""
    mesh = request.getfixturevalue(model)
    rot = (35.0, -50.0, 20.0)
    R = rotation_matrix(*rot)
    cage, c0 = caged(mesh, R)
    pre = Mesh((cage.positions - c0) @ R.T + c0, cage.triangles, name="pre-rotated")
    p1, p2 = prepare_mesh(cage), prepare_mesh(pre)
    assert abs(p1.radius - p2.radius) < 1e-12 and np.abs(p1.center - p2.center).max() < 1e-12
    tex = Texture2D(kitchen)
    a, _ = render(renderer, cage, tex, lookup=lookup, projection=projection, zoom=1.6, rotate=rot)
    b, _ = render(renderer, pre, tex, lookup=lookup, projection=projection, zoom=1.6)
    covered = a[..., :3].max(-1) > 0
    assert covered.sum() > 2000
    diff = np.abs(a[..., :3].astype(int) - b[..., :3]).max(-1)
    # float32 rounding of R p on the GPU vs in float64 on the CPU: 0-2 pixels off by 1
    assert (diff > 1).sum() <= 5 and (diff > 0).sum() <= 0.005 * covered.sum(), diff.max()


@pytest.mark.gpu
def test_normal_and_reflect_agree_for_ortho(renderer, sphere, bunny, kitchen):
    tex = Texture2D(kitchen)
    for mesh, zoom, rot in ((sphere, sphere_zoom(sphere), (0, 0, 0)), (bunny, 1.3, (20, -30, 0))):
        a, _ = render(renderer, mesh, tex, lookup="normal", zoom=zoom, rotate=rot, msaa=4)
        b, _ = render(renderer, mesh, tex, lookup="reflect", zoom=zoom, rotate=rot, msaa=4)
        assert np.abs(a.astype(int) - b).max() <= 1


@pytest.mark.gpu
def test_reflect_is_exact_under_perspective_and_normal_is_not(renderer, sphere, kitchen):
    """The default (reflect) from the measurement: under a perspective view (fov 40) it
    matches the exactly reflected eye ray to the tessellation's error, normal does not."""
    tex = Texture2D(kitchen, mipmaps=False, wrap="clamp")
    for zoom in (1.0, 2.0):
        got = {}
        for lookup in ("normal", "reflect"):
            img, cam = render(renderer, sphere, tex, lookup=lookup, projection="perspective",
                              zoom=zoom)
            hit, p, d = unit_sphere_hits(cam)
            m = hit & (img[..., :3].max(-1) > 0)
            exact = sample_bilinear(kitchen, sphere_map_tc(p, d, "reflect", MAP))
            got[lookup] = rms(img[..., :3][m], exact[m])
        # measured: reflect 5.5 / 5.7, normal 24.6 / 35.8 (zoom 1 / 2)
        assert got["reflect"] < 11.0 and got["normal"] > 3 * got["reflect"], got


# ----------------------------------------------------------------------------- GPU: rim


@pytest.mark.gpu
def test_no_sample_from_outside_the_disk(renderer, sphere, bunny, kitchen):
    """The texels outside the disk never reach a pixel: renders with magenta and with green
    corners are identical, with mipmaps and msaa on, also for normals turned inward (all
    facing away from the viewer)."""
    maps = []
    for colour in ((255, 0, 255), (0, 255, 0)):
        env = kitchen.copy()
        env[outside_disk(MAP)] = colour
        maps.append(Texture2D(env))               # mipmapped: coarse levels mix the corners
    inverted = Mesh(sphere.positions, sphere.triangles, normals=-prepare_mesh(sphere).normals)
    for mesh in (sphere, bunny, inverted):
        for projection in ("ortho", "perspective"):
            for lookup in ("normal", "reflect"):
                a, _ = render(renderer, mesh, maps[0], lookup=lookup, projection=projection,
                              zoom=1.5, rotate=(20, -30, 10), msaa=4)
                b, _ = render(renderer, mesh, maps[1], lookup=lookup, projection=projection,
                              zoom=1.5, rotate=(20, -30, 10), msaa=4)
                assert np.array_equal(a, b), (mesh.name, projection, lookup)


@pytest.mark.gpu
def test_no_nan_on_white_map(renderer, bunny):
    """Map white inside the disk: every pixel, silhouettes included (msaa 4), is a blend of
    the background and white; a NaN or a black sample would leave that line."""
    env = np.full((64, 64, 3), 255, np.uint8)
    env[outside_disk(64)] = (255, 0, 255)
    bg = np.array([0.2, 0.4, 0.6])
    for projection in ("ortho", "perspective"):
        img, _ = render(renderer, bunny, Texture2D(env), projection=projection, zoom=1.3,
                        msaa=4, background=tuple(bg))
        rgb = img[..., :3].astype(float) / 255
        alpha = (rgb - bg) / (1 - bg)             # blend weight, per channel
        assert (alpha > -0.01).all() and (alpha < 1.01).all()
        assert np.abs(alpha - alpha.mean(-1, keepdims=True)).max() < 0.02
        assert (alpha.mean(-1) > 0.99).sum() > 2000


@pytest.mark.gpu
def test_zero_normals_face_the_viewer(renderer, sphere, kitchen):
    """A zero normal (degenerate input) falls back to facing the viewer: the map's centre."""
    flat = Mesh(sphere.positions, sphere.triangles, normals=np.zeros((sphere.n_vertices, 3)))
    centre = sample_bilinear(kitchen, np.array([0.5, 0.5]))
    for lookup in ("normal", "reflect"):
        img, _ = render(renderer, flat, Texture2D(kitchen, mipmaps=False), lookup=lookup,
                        zoom=sphere_zoom(sphere), background=(1.0, 0.0, 1.0))
        covered = np.any(img[..., :3] != (255, 0, 255), axis=-1)
        assert covered.sum() > 9000
        assert np.abs(img[..., :3][covered] - centre).max() <= 1.0


# ----------------------------------------------------------------------------- make-probe


def test_make_probe_cli_writes_hills_probe(tmp_path):
    from wgpu_tex.apps.cli import main
    out = tmp_path / "hills.ppm"
    assert main(["make-probe", "-o", str(out), "--size", "64"]) == 0
    assert out.read_bytes().startswith(b"P6")
    np.testing.assert_array_equal(load_image(out)[..., :3], resources.hills_probe(64))


def test_make_probe_cli_from_equirect(tmp_path):
    from wgpu_tex.apps.cli import main
    from wgpu_tex.io import save_image
    pano = resources.environment_to_equirect(resources.hills_environment, 512, 256)
    src, out = tmp_path / "pano.png", tmp_path / "probe.ppm"
    save_image(src, pano)
    assert main(["make-probe", "-o", str(out), "--size", "64", "--from-equirect", str(src)]) == 0
    got = load_image(out)[..., :3]
    np.testing.assert_array_equal(got, resources.equirect_to_spheremap(pano, 64))
    # and it is the hills probe up to the panorama's resolution (interior of the disk)
    c = (np.arange(64) + 0.5) / 64 * 2 - 1
    x, y = np.meshgrid(c, c)
    inner = x * x + y * y < 0.8
    assert np.abs(got.astype(int) - resources.hills_probe(64))[inner].mean() < 6.0


def test_make_probe_cli_bad_input(tmp_path, capsys):
    from wgpu_tex.apps.cli import main
    assert main(["make-probe", "-o", str(tmp_path / "x.ppm"), "--size", "0"]) == 2
    assert "size" in capsys.readouterr().err


@pytest.mark.gpu
def test_subpixel_lookups_cut_the_shading_rate_error_on_a_curved_mesh(renderer):
    """subpixels=2 (the reflection at 2x2 points of each pixel) against one lookup, the
    knot at 128 px against the mesh ground truth; measured 6.48 -> 3.16. The default
    stays one lookup and its images are unchanged."""
    from wgpu_tex.truth.metrics import compare
    from wgpu_tex.truth.reference import render_reference
    from wgpu_tex import techniques
    one = make_object("mirror", "builtin:knot", rotate=(30, 40, 10))
    four = make_object("mirror", "builtin:knot", rotate=(30, 40, 10), subpixels=2)
    tech = techniques.get("mirror")
    assert tech.constants_for(one.params)["SUBPIXELS"] == 1
    assert tech.constants_for(four.params)["LOD_BIAS"] == -1.25
    ref = render_reference(make_scene([one], size=128), None, samples=4)
    errs = [compare(renderer.render(make_scene([o], size=128)), ref.rgb, ref.coverage)["rms"]
            for o in (one, four)]
    assert errs[1] < 0.6 * errs[0], errs
