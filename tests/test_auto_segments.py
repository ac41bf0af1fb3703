"""Automatic torus tessellation (``segments`` absent or "auto"): the chord-error formula,
the pixels-per-unit estimate against the camera's own projection, growth with image size
and zoom, the device limits, and on the GPU the grid the renderer picks and the silhouette
error it gives against the CPU reference (within the target; a coarse grid is not)."""
import math

import numpy as np
import pytest

from wgpu_tex import make_object, make_scene
from wgpu_tex.truth.reference import Torus, camera_for, render_reference
from wgpu_tex.techniques import torus
from wgpu_tex.scene.textures import Texture

R, r = torus.DEFAULT_RADII
LADDER = {m << k for m in (4, 5, 6, 7) for k in range(1, 9)}


def torus_camera(size=128, zoom=1.0, fovy=40.0, projection="perspective"):
    scene = make_scene([make_object("torus")], size=size, zoom=zoom, fovy=fovy, projection=projection)
    return camera_for(scene, Torus(R, r), "torus")


def auto_for(size=128, **kw):
    cam = torus_camera(size, **kw)
    return torus.auto_segments(R, r, torus.pixels_per_unit(cam, size, radius=R + r))


# -- pure functions -------------------------------------------------------------------------
def test_chord_error_closed_form():
    assert torus.chord_error(1.0, 4) == pytest.approx(1 - math.cos(math.pi / 4), rel=1e-12)
    assert torus.chord_error(2.0, 3) == pytest.approx(2.0 * 0.5, rel=1e-12)      # 1 - cos 60
    assert torus.chord_error(5.0, 1000) == pytest.approx(5.0 * (math.pi / 1000) ** 2 / 2, rel=1e-5)


@pytest.mark.parametrize("rho,target", [(100.0, 0.25), (24.2, 0.1), (1e4, 0.1), (3.0, 0.01),
                                        (0.5, 0.25), (1e9, 0.1)])
def test_chords_for_is_the_fewest_that_meet_the_target(rho, target):
    n = torus.chords_for(rho, target)
    assert torus.chord_error(rho, n) <= target
    if 3 < n < torus.MAX_SEGMENTS:
        assert torus.chord_error(rho, n - 1) > target


def test_auto_segments_grow_with_pixels_per_unit_and_stay_in_range():
    prev = (0, 0)
    lo, hi = torus.AUTO_SEGMENT_RANGE
    for ppu in np.geomspace(0.1, 1e7, 60):
        n, m = torus.auto_segments(R, r, ppu)
        assert lo <= n <= hi and lo <= m <= hi
        assert n in LADDER | {lo, hi} and m in LADDER | {lo, hi}
        assert n >= prev[0] and m >= prev[1]
        prev = (n, m)
        if n < hi and m < hi:   # the target holds, in pixels, for tube and outer equator
            assert torus.chord_error(r * ppu, n) <= torus.AUTO_TARGET_PX
            assert torus.chord_error((R + r) * ppu, m) <= torus.AUTO_TARGET_PX
    assert torus.auto_segments(R, r, 0.0) == (lo, lo)
    assert torus.auto_segments(R, r, float("inf")) == (hi, hi)


def test_auto_segments_fit_the_device_limits():
    limits = {"max-storage-buffer-binding-size": 1 << 20, "max-buffer-size": 1 << 20}
    n, m = torus.auto_segments(R, r, 1e9, limits=limits)
    assert n < torus.AUTO_SEGMENT_RANGE[1]
    assert max(12 * (n + 1) * (m + 1), 24 * n * m) <= 1 << 20
    plan = torus.compute_plan({}, limits, pixels_per_unit=1e9)     # and the plan accepts it
    assert (plan.n_psi, plan.n_phi) == (n, m)


def test_a_finer_target_gives_more_segments():
    coarse = torus.auto_segments(R, r, 100.0, target_px=1.0)
    fine = torus.auto_segments(R, r, 100.0, target_px=0.05)
    assert fine[0] > coarse[0] and fine[1] > coarse[1]
    plan = torus.compute_plan({"segment_error_px": 0.05}, None, pixels_per_unit=100.0)
    assert (plan.n_psi, plan.n_phi) == fine
    with pytest.raises(Exception, match="segment_error_px"):
        torus.compute_plan({"segment_error_px": 0.0}, None, pixels_per_unit=100.0)


def test_pixels_per_unit_matches_the_projection():
    """A 1-unit step across the view at the nearest depth spans ppu pixels on screen."""
    for projection in ("perspective", "ortho"):
        for size, zoom in ((128, 1.0), (300, 1.7)):
            cam = torus_camera(size, zoom=zoom, projection=projection)
            ppu = torus.pixels_per_unit(cam, size, radius=R + r)
            z = R + r                 # world z of the nearest point the torus can reach
            a, b = np.array([0, 0, z, 1.0]), np.array([1e-3, 0, z, 1.0])
            pa, pb = cam.view_proj() @ a, cam.view_proj() @ b
            dx_ndc = pb[0] / pb[3] - pa[0] / pa[3]
            assert dx_ndc * size / 2 / 1e-3 == pytest.approx(ppu, rel=1e-9)


def test_auto_segments_grow_with_image_size_and_zoom():
    sizes = [auto_for(s) for s in (32, 64, 128, 256, 512, 1024)]
    assert all(a[0] <= b[0] and a[1] <= b[1] for a, b in zip(sizes, sizes[1:]))
    assert sizes[-1][0] > sizes[0][0] and sizes[-1][1] > sizes[0][1]
    zooms = [auto_for(128, zoom=z) for z in (0.5, 1.0, 2.0)]
    assert zooms[0][1] < zooms[1][1] < zooms[2][1]
    assert auto_for(128) == (24, 48)          # the benchmark's default case (128 px, 0.25 px)


def test_explicit_segments_ignore_the_camera_and_auto_is_the_default():
    assert torus.is_auto(make_object("torus").params)
    assert torus.is_auto(make_object("torus", segments="auto").params)
    fixed = make_object("torus", segments=(12, 20)).params
    assert not torus.is_auto(fixed)
    plan = torus.compute_plan(fixed, None, pixels_per_unit=1e4)
    assert (plan.n_psi, plan.n_phi) == (12, 20)
    a = torus.compute_plan({}, None, pixels_per_unit=10.0)
    b = torus.compute_plan({}, None, pixels_per_unit=1e4)
    assert a.key != b.key and a.key[2:4] == (a.n_psi, a.n_phi)   # the cache key changes
    assert (torus.compute_plan({}, None).n_psi, torus.compute_plan({}, None).n_phi) == \
        torus.DEFAULT_SEGMENTS                                     # no camera: the default


# -- the renderer ---------------------------------------------------------------------------
def rendered_segments(renderer, obj):
    key = renderer.object_state(obj).geometry_key
    assert key[0] == "compute"
    return key[1][2], key[1][3]


@pytest.mark.gpu
def test_renderer_picks_the_auto_grid_from_its_camera(renderer):
    obj = make_object("torus")
    got = {}
    for size, zoom in ((64, 1.0), (256, 1.0), (256, 2.0)):
        scene = make_scene([obj], size=size, zoom=zoom, msaa=1)
        renderer.render(scene)
        got[(size, zoom)] = rendered_segments(renderer, obj)
        cam = renderer.last_camera
        want = torus.auto_segments(R, r, torus.pixels_per_unit(cam, size, radius=R + r))
        assert got[(size, zoom)] == want
    assert got[(64, 1.0)] < got[(256, 1.0)] < got[(256, 2.0)]
    n = renderer.counters["compute_passes"]
    renderer.render(make_scene([obj], size=256, zoom=2.0, msaa=1))   # same view: no rerun
    assert renderer.counters["compute_passes"] == n


@pytest.mark.gpu
def test_a_smaller_torus_in_a_scene_gets_fewer_segments(renderer):
    big = make_object("torus", offset=(-1.5, 0, 0))
    small = make_object("torus", offset=(1.5, 0, 0))
    small.scale = 0.25
    renderer.render(make_scene([big, small], size=256, msaa=1))
    nb, mb = rendered_segments(renderer, big)
    ns, ms = rendered_segments(renderer, small)
    assert ns < nb and ms < mb
    cam = renderer.last_camera
    ppu = 0.25 * torus.pixels_per_unit(cam, 256, small.offset, 0.25 * (R + r))
    assert (ns, ms) == torus.auto_segments(R, r, ppu)


def edge_shift(gpu_coverage, ref_coverage) -> float:
    """Mean outline displacement in pixels: the area the GPU misses (minus what it adds)
    per pixel of outline length (total variation of the reference coverage)."""
    dy, dx = np.diff(ref_coverage, axis=0), np.diff(ref_coverage, axis=1)
    perimeter = np.sqrt(dy[:, :-1] ** 2 + dx[:-1, :] ** 2).sum()
    return float((ref_coverage - gpu_coverage).sum() / perimeter)


@pytest.mark.gpu
def test_auto_silhouette_error_is_within_the_target(renderer):
    # measured at 128 px, MSAA 4 (4x4 reference coverage): auto 24x48 (0.25 px target)
    # shifts the outline 0.090 px on average, 12x24 0.33 px, 128x256 0.002 px
    white = Texture(np.full((4, 4, 3), 255, np.uint8), mipmaps=False)
    shifts = {}
    for seg in (None, (12, 24), (128, 256)):
        obj = make_object("torus", texture=white, rotate=(30, 40, 10), segments=seg,
                          tiles=(2, 10))
        scene = make_scene([obj], size=128, msaa=4, light=False, background=(0, 0, 0))
        cov = renderer.render(scene)[..., 0].astype(float) / 255
        if seg is None:
            ref = render_reference(scene, None, samples=4).coverage
            assert rendered_segments(renderer, obj) == auto_for(128)
        shifts[seg] = edge_shift(cov, ref)
    t = torus.AUTO_TARGET_PX
    assert 0 < shifts[None] <= 2 / 3 * t, shifts          # an inscribed polygon: 2/3 s on average
    assert shifts[(12, 24)] > t, shifts                    # the measure sees a coarse grid
    assert abs(shifts[(128, 256)]) < 0.2 * t, shifts       # and nearly nothing for a fine one
