"""Tests for the torus technique: the compute plan and its validation, the GPU-generated
grid read back (on the surface, analytic normals and uvs, exact seams, equal to the CPU
reference), default tiles, a rendered seam measured in image space, and export."""
import math

import numpy as np
import pytest

from wgpu_tex.scene.view import frame_view
from wgpu_tex.apps import cli
from wgpu_tex.api import make_object, make_scene
from wgpu_tex.scene.camera import rotation_matrix
from wgpu_tex.errors import BadInputError
from wgpu_tex.apps.export import export_torus, generate_torus
from wgpu_tex.scene.geometry import torus_grid, torus_implicit_error
from wgpu_tex.io import load_mesh
from wgpu_tex.gpu.renderer import wgsl_dir
from wgpu_tex.techniques import torus
from wgpu_tex.scene.textures import Texture2D

LAVAPIPE_LIMITS = {"max-storage-buffer-binding-size": 134217728, "max-buffer-size": 2147483647,
                   "max-compute-workgroups-per-dimension": 65535}


def params(R=1.0, r=0.4, N=48, M=96, tiles=(2.0, 10.0)):
    return {"radii": (R, r), "segments": (N, M), "tiles": tiles}


def grid_angles(N, M):
    i = np.tile(np.arange(N + 1), M + 1)
    j = np.repeat(np.arange(M + 1), N + 1)
    return i, j, 2 * np.pi * (i % N) / N, 2 * np.pi * (j % M) / M


# -- the plan (CPU only) -----------------------------------------------------------------

def test_plan_counts_uniform_and_dispatch():
    plan = torus.compute_plan(params(R=2.0, r=0.5, N=7, M=5, tiles=(1.0, 3.0)), LAVAPIPE_LIMITS)
    assert plan.vertex_count == 8 * 6 and plan.index_count == 6 * 35
    assert plan.workgroups == (1, 1, 1)              # 48 threads, one group of 64
    assert plan.uniform.dtype == np.uint32 and plan.uniform.nbytes == 32
    assert plan.uniform[:4].view(np.float32).tolist() == [2.0, 0.5, 1.0, 3.0]
    assert plan.uniform[4:].tolist() == [7, 5, 48, 35]
    assert plan.radius == 2.5
    # the WGSL workgroup size is the one the plan divides by
    assert f"@workgroup_size({torus.TECHNIQUE.compute.workgroup_size})" in \
        (wgsl_dir() / "torus_gen.wgsl").read_text()


def test_plan_key_changes_iff_geometry_changes():
    base = torus.compute_plan(params(), LAVAPIPE_LIMITS).key
    assert torus.compute_plan(params(), {}).key == base
    for changed in (params(R=1.1), params(r=0.3), params(N=49), params(M=97),
                    params(tiles=(3.0, 10.0)), params(tiles=(2.0, 11.0))):
        assert torus.compute_plan(changed, LAVAPIPE_LIMITS).key != base


def test_plan_spreads_workgroups_over_two_dimensions():
    plan = torus.compute_plan(params(N=48, M=96), {"max-compute-workgroups-per-dimension": 9})
    groups = math.ceil(49 * 97 / 64)                 # 75
    assert groups == 75 and plan.workgroups == (9, 9, 1)


@pytest.mark.parametrize("bad, words", [
    ({"radii": (0.0, 0.4)}, "R must be finite and > 0"),
    ({"radii": (1.0, -1.0)}, "r must be finite and > 0"),
    ({"radii": (1.0, float("nan"))}, "r must be finite"),
    ({"radii": (float("inf"), 0.4)}, "R must be finite"),
    ({"radii": (1e31, 0.4)}, "float32"),
    ({"segments": (2, 96)}, "N (around the tube) must be >= 3"),
    ({"segments": (48, 0)}, "M (around the ring) must be >= 3"),
    ({"segments": (4.5, 96)}, "must be an integer"),
    ({"segments": (48,)}, "takes two values"),
    ({"tiles": (1.5, 4.0)}, "a fraction leaves a seam"),
    ({"tiles": (0.0, 4.0)}, "whole number"),
    ({"tiles": (1.0, float("nan"))}, "whole number"),
])
def test_plan_rejects_bad_parameters_clearly(bad, words):
    p = params()
    p.update(bad)
    with pytest.raises(BadInputError) as exc:
        torus.compute_plan(p, LAVAPIPE_LIMITS)
    assert words in str(exc.value)


def test_plan_names_the_device_limit_a_huge_grid_breaks():
    with pytest.raises(BadInputError) as exc:
        torus.compute_plan(params(N=4000, M=4000), LAVAPIPE_LIMITS)   # 24 * 16e6 B indices
    assert "max-storage-buffer-binding-size" in str(exc.value) and "4000x4000" in str(exc.value)
    with pytest.raises(BadInputError, match="max-buffer-size"):
        torus.compute_plan(params(N=100, M=100), {"max-storage-buffer-binding-size": 1 << 30,
                                                  "max-buffer-size": 100_000})
    with pytest.raises(BadInputError, match="max-compute-workgroups-per-dimension of 3 squared"):
        torus.compute_plan(params(N=48, M=96), {"max-compute-workgroups-per-dimension": 3})
    with pytest.raises(BadInputError, match="uint32"):
        torus.compute_plan(params(N=100_000, M=100_000), {})


# -- default tiles --------------------------------------------------------------------------

@pytest.mark.parametrize("R, r, w, h", [(1, 0.4, 512, 256), (1, 0.4, 1024, 512), (3, 1, 256, 256),
                                        (1, 1, 128, 512), (1, 0.05, 512, 512), (1, 3, 64, 1024),
                                        (1, 0.8, 1024, 1024), (1, 0.7, 2048, 512), (1, 2, 1000, 300)])
def test_default_tiles_keep_the_texture_aspect_on_the_surface(R, r, w, h):
    U, V = torus.default_tiles(R, r, w, h)
    assert U >= 1 and V >= 1 and U.is_integer() and V.is_integer()
    tile_aspect = (2 * np.pi * r / U) / (2 * np.pi * R / V)     # along tube / along ring
    assert abs(tile_aspect / (w / h) - 1) < 0.1
    assert abs(V - U * (R / r) * (w / h)) <= 0.5 or V == 1    # V is rounded for that U


def test_default_tiles_for_the_brick_and_course_texture_sizes():
    from wgpu_tex.techniques import default_texture
    assert default_texture("brick").size[:2] == torus.DEFAULT_TEXTURE_SIZE
    assert torus.default_tiles(1.0, 0.4, 512, 256) == (2.0, 10.0)    # exact aspect
    assert torus.default_tiles(1.0, 0.4, 1024, 512) == (1.0, 5.0)
    assert make_object("torus").params["tiles"] == (2.0, 10.0)
    tex = Texture2D(np.zeros((512, 1024, 3), np.uint8))
    assert make_object("torus", texture=tex, radii="2,0.5").params["tiles"] == (1.0, 8.0)
    assert make_object("torus", tiles="3,4").params["tiles"] == (3.0, 4.0)
    with pytest.raises(BadInputError, match="fraction"):
        make_object("torus", tiles="2.5,4")


# -- the compute output, read back --------------------------------------------------------

@pytest.mark.gpu
@pytest.mark.parametrize("R, r, N, M, tiles", [(1.0, 0.4, 48, 96, (2.0, 10.0)),
                                              (3.0, 1.0, 7, 5, (1.0, 3.0)),
                                              (0.7, 0.25, 200, 333, (4.0, 9.0))])
def test_compute_output_is_the_torus(renderer, R, r, N, M, tiles):
    mesh = generate_torus(params(R, r, N, M, tiles), renderer)
    p, n, uv = mesh.positions, mesh.normals.astype(np.float64), mesh.uvs.astype(np.float64)
    i, j, psi, phi = grid_angles(N, M)
    assert p.shape == ((N + 1) * (M + 1), 3) and mesh.n_triangles == 2 * N * M
    # every vertex on the torus
    assert torus_implicit_error(p, R, r).max() < 1e-5
    # unit normals equal to the analytic normal (cos psi cos phi, cos psi sin phi, sin psi)
    expected_n = np.stack([np.cos(psi) * np.cos(phi), np.cos(psi) * np.sin(phi), np.sin(psi)], 1)
    assert np.abs(np.linalg.norm(n, axis=1) - 1).max() < 1e-6
    assert np.abs(n - expected_n).max() < 1e-6
    # uvs = tiles * (psi, phi) / 2 pi, unwrapped: the seam ring runs to the tile count
    assert np.abs(uv - np.stack([tiles[0] * i / N, tiles[1] * j / M], 1)).max() < 1e-6 * max(tiles)
    # seam rings: bit-identical positions and normals, uv exactly the tile count
    v = (np.arange(M + 1) * (N + 1))
    assert np.array_equal(mesh.positions[v + N], mesh.positions[v])
    assert np.array_equal(mesh.normals[v + N], mesh.normals[v])
    assert np.all(mesh.uvs[v + N, 0] == np.float32(tiles[0]))
    assert np.array_equal(mesh.positions[M * (N + 1):], mesh.positions[:N + 1])
    assert np.array_equal(mesh.normals[M * (N + 1):], mesh.normals[:N + 1])
    assert np.all(mesh.uvs[M * (N + 1):, 1] == np.float32(tiles[1]))
    # equal to the float64 CPU reference: positions to 1e-6 relative, indices exactly
    ref = torus_grid(R, r, N, M, tiles)
    assert np.abs(p - ref.positions).max() < 1e-6 * (R + r)
    assert np.abs(n - ref.normals).max() < 1e-6
    assert np.abs(uv - ref.uvs).max() < 1e-6 * max(tiles)
    assert np.array_equal(mesh.triangles, ref.triangles.astype(np.int64))


@pytest.mark.gpu
def test_two_dimensional_dispatch_writes_the_same_grid(renderer, monkeypatch):
    real = torus.compute_plan

    def narrow(p, limits, ppu=None):  # force 9 workgroups per dimension: 75 groups -> 9 x 9
        return real(p, {**dict(limits), "max-compute-workgroups-per-dimension": 9}, ppu)

    monkeypatch.setattr(torus, "compute_plan", narrow)
    mesh = generate_torus(params(N=48, M=96), renderer)
    monkeypatch.undo()
    ref = torus_grid(1.0, 0.4, 48, 96, (2.0, 10.0))
    assert np.array_equal(mesh.triangles, ref.triangles.astype(np.int64))
    assert np.abs(mesh.positions - ref.positions).max() < 1.4e-6
    assert np.array_equal(mesh.positions, generate_torus(params(N=48, M=96), renderer).positions)


@pytest.mark.gpu
def test_spindle_torus_is_finite_with_analytic_normals(renderer):
    R, r, N, M = 1.0, 1.5, 24, 32
    mesh = generate_torus(params(R, r, N, M, (1.0, 2.0)), renderer)
    assert np.isfinite(mesh.positions).all() and np.isfinite(mesh.normals).all()
    assert np.abs(np.linalg.norm(mesh.normals.astype(float), axis=1) - 1).max() < 1e-6
    ref = torus_grid(R, r, N, M, (1.0, 2.0))
    assert np.abs(mesh.positions - ref.positions).max() < 1e-6 * (R + r)
    # where R + r cos psi <= 0 the point lies past the axis: dP/dphi = 0 on the axis itself,
    # yet the normal there is still the analytic one, not NaN
    _, _, psi, _ = grid_angles(N, M)
    past = R + r * np.cos(psi) <= 0
    assert past.any()
    assert np.abs(mesh.normals[past, 2] - np.sin(psi[past])).max() < 1e-6


@pytest.mark.gpu
def test_thin_torus_error_is_the_documented_float32_bound(renderer):
    R, r = 1.0, 1e-5
    mesh = generate_torus(params(R, r, 16, 64, (1.0, 1.0)), renderer)
    assert np.isfinite(mesh.positions).all()
    assert np.abs(np.linalg.norm(mesh.normals.astype(float), axis=1) - 1).max() < 1e-6
    # absolute error: a few float32 ulps of R + r, so relative to r it grows like (R + r) / r
    ulp = 2.0**-23 * (R + r)
    ref = torus_grid(R, r, 16, 64)
    assert np.abs(mesh.positions - ref.positions).max() < 2 * ulp
    err = torus_implicit_error(mesh.positions, R, r).max()
    assert 1e-4 < err < 2 * ulp / r      # far above 1e-5, as documented, and bounded


@pytest.mark.gpu
def test_degenerate_parameters_fail_clearly_at_render_time(renderer):
    obj = make_object("torus", segments="100000,100000")
    with pytest.raises(BadInputError, match="uint32"):
        renderer.render(make_scene([obj], size=16, msaa=1))
    with pytest.raises(BadInputError, match=">= 3"):
        make_object("torus", segments="2,40")
    with pytest.raises(BadInputError, match="finite and > 0"):
        make_object("torus", radii="1,0")


@pytest.mark.gpu
def test_renderer_regenerates_only_when_the_geometry_changes(renderer):
    obj = make_object("torus", segments="12,16")
    scene = make_scene([obj], size=16, msaa=1)
    renderer.render(scene)
    n = renderer.counters["compute_passes"]
    renderer.render(scene)
    obj.rotation = (10.0, 0.0, 0.0)
    renderer.render(scene)
    assert renderer.counters["compute_passes"] == n
    obj.params["segments"] = (12, 17)
    renderer.render(scene)
    assert renderer.counters["compute_passes"] == n + 1


# -- rendered: no seam, measured in image space -----------------------------------------------

TEX = 256
SIZE = 128
ROTATE = (60.0, 0.0, 20.0)


def _channels(red, green) -> np.ndarray:
    img = np.zeros((TEX, TEX, 3), np.uint8)
    img[..., 0], img[..., 1] = np.round(255 * red), np.round(255 * green)
    return img


def _texel_uv():
    t = (np.arange(TEX) + 0.5) / TEX
    return np.meshgrid(t, t)          # u along image x, v along image y (row 0 = top)


def _render(renderer, texture):
    obj = make_object("torus", texture=texture, rotate=ROTATE, tiles=(1, 1))
    scene = make_scene([obj], size=SIZE, light=False, msaa=1, background=(0, 0, 1))
    return renderer.render(scene).astype(np.int64), scene


def _neighbour_pairs(shape):
    """(index arrays of p, index arrays of q) for all horizontal and vertical neighbours."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w]
    p = (np.concatenate([yy[:, :-1].ravel(), yy[:-1].ravel()]),
         np.concatenate([xx[:, :-1].ravel(), xx[:-1].ravel()]))
    q = (np.concatenate([yy[:, 1:].ravel(), yy[1:].ravel()]),
         np.concatenate([xx[:, 1:].ravel(), xx[1:].ravel()]))
    return p, q


@pytest.fixture(scope="module")
def uv_render(renderer):
    """The torus with a uv-coded texture (red = u, green = v, blue 0; clamp, no mips)."""
    u, v = _texel_uv()
    coded = Texture2D(_channels(u, v), wrap="clamp", mipmaps=False)
    img, scene = _render(renderer, coded)
    return img, scene


@pytest.mark.gpu
def test_texture_orientation_u_around_tube_v_around_ring_top_row_first(renderer, uv_render):
    """At visible vertices projected with the renderer's camera, the uv-coded render shows
    (psi, phi) / 2 pi: u along the tube, v = 0 at the texture's top row."""
    img, scene = uv_render
    R, r, N, M = 1.0, 0.4, 48, 96
    i, j, psi, phi = grid_angles(N, M)
    ref = torus_grid(R, r, N, M)
    rot = rotation_matrix(*ROTATE)
    world, normal = ref.positions @ rot.T, ref.normals @ rot.T
    cam = frame_view(scene).camera
    clip = np.c_[world, np.ones(len(world))] @ cam.view_proj().T
    ndc = clip[:, :2] / clip[:, 3:]
    col = np.floor((ndc[:, 0] + 1) / 2 * SIZE).astype(int)
    row = np.floor((1 - ndc[:, 1]) / 2 * SIZE).astype(int)
    to_eye = cam.eye - world
    facing = np.einsum("ij,ij->i", normal, to_eye / np.linalg.norm(to_eye, axis=1, keepdims=True))
    inner = (i % N > 2) & (i % N < N - 2) & (j % M > 3) & (j % M < M - 3)   # off the seams
    pick = (facing > 0.6) & inner & (col >= 0) & (col < SIZE) & (row >= 0) & (row < SIZE)
    assert pick.sum() > 200
    got_u = img[row[pick], col[pick], 0] / 255
    got_v = img[row[pick], col[pick], 1] / 255
    err = np.hypot(got_u - i[pick] / N, got_v - j[pick] / M)
    # within a pixel's worth of uv, except where another part of the torus hides the vertex
    assert np.quantile(err, 0.9) < 0.03


@pytest.mark.gpu
def test_rendered_torus_shows_no_seam(renderer, uv_render):
    """A texture that is a smooth periodic function of (u, v) has no jump across the seam
    lines; the same measurement finds a jump of a non-periodic texture there."""
    coded, _ = uv_render
    on_torus = coded[..., 2] < 128
    u, v = coded[..., 0] / 255, coded[..., 1] / 255
    tu, tv = _texel_uv()
    periodic = lambda t: 0.5 + 0.4 * np.sin(2 * np.pi * t)          # |f'| equal at 0 and 1/2
    broken = lambda t: 0.5 + 0.4 * np.sin(2 * np.pi * 0.75 * t)      # jumps 0.4 at the wrap
    smooth, _ = _render(renderer, Texture2D(_channels(periodic(tu), periodic(tv))))
    seamy, _ = _render(renderer, Texture2D(_channels(broken(tu), broken(tv))))
    p, q = _neighbour_pairs(on_torus.shape)
    both = on_torus[p] & on_torus[q]
    for ch, (along, other) in enumerate(((u, v), (v, u))):   # red: psi seam, green: phi seam
        d_along = along[q] - along[p]
        steady = both & (np.abs(other[q] - other[p]) < 0.05)
        seam = steady & (np.abs(d_along) > 0.5)                 # coordinate wraps 1 -> 0
        lo, hi = np.minimum(along[p], along[q]), np.maximum(along[p], along[q])
        control = steady & (lo < 0.5) & (hi >= 0.5) & (np.abs(d_along) < 0.1)  # mid-tile line
        assert seam.sum() >= 15 and control.sum() >= 15, (ch, seam.sum(), control.sum())
        step = lambda img: np.abs(img[..., ch][q] - img[..., ch][p])
        s_seam, s_ctrl = np.median(step(smooth)[seam]), np.median(step(smooth)[control])
        b_seam, b_ctrl = np.median(step(seamy)[seam]), np.median(step(seamy)[control])
        assert s_seam <= 1.5 * s_ctrl + 2 and s_seam <= 10, (ch, s_seam, s_ctrl)
        assert b_seam >= 4 * b_ctrl + 20, (ch, b_seam, b_ctrl)   # the check can fail


# -- export --------------------------------------------------------------------------------

@pytest.mark.gpu
@pytest.mark.parametrize("suffix", [".ply", ".obj"])
def test_export_writes_the_gpu_geometry(renderer, tmp_path, suffix):
    p = params(R=2.0, r=0.5, N=12, M=20, tiles=(1.0, 4.0))
    gpu = generate_torus(p, renderer)
    path = tmp_path / f"torus{suffix}"
    export_torus(path, p, renderer)
    back = load_mesh(path)
    assert np.array_equal(back.triangles, gpu.triangles)
    assert np.abs(back.positions - gpu.positions).max() < 1e-9
    assert np.abs(back.normals - gpu.normals).max() < 1e-6
    # file convention: v = 0 at the image's bottom row
    assert np.abs(back.uvs[:, 0] - gpu.uvs[:, 0]).max() < 1e-6
    assert np.abs(back.uvs[:, 1] - (4.0 - gpu.uvs[:, 1])).max() < 1e-6


@pytest.mark.gpu
def test_export_torus_command(tmp_path, capsys):
    out = tmp_path / "t.obj"
    assert cli.main(["export-torus", "-o", str(out), "--segments", "8,12", "--radii", "2,0.5"]) == 0
    assert "117 vertices, 192 triangles, tiles 2,16" in capsys.readouterr().out
    assert load_mesh(out).n_vertices == 117
    assert cli.main(["export-torus", "-o", str(out), "--segments", "2,12"]) == 2
    assert ">= 3" in capsys.readouterr().err


def test_a_copied_default_texture_keeps_its_mip_filter():
    """--wrap/--filter on a built-in texture (and the viewer's keys) sample a copy of the
    default: every setting, the mip filter included, must come along."""
    from wgpu_tex import techniques
    brick = techniques.default_texture("brick")
    copy = brick.copy()
    assert copy.version != brick.version and copy.data is brick.data
    assert (copy.mip_filter, copy.wrap, copy.filter, copy.mipmaps) == \
        (brick.mip_filter, brick.wrap, brick.filter, brick.mipmaps)
    assert make_object("torus", filter="linear").texture.mip_filter == brick.mip_filter
