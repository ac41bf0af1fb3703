"""carve's cut planes: the cap against the CPU reference (a clipped box, the volume sampled
at the ray-plane point, lit with the plane's normal), the removed side showing the
background, the cap's tc in the uncut model's box, the uncut pipeline untouched, the
open-mesh warning, parameter checks, the CLI option and the viewer's keys."""
import warnings

import numpy as np
import pytest

from wgpu_tex import make_object, make_scene, techniques
from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.camera import pixel_ndc
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.scene.textures import Texture3D
from wgpu_tex.techniques import carve
from wgpu_tex.truth.reference import Box, Clipped, render_reference, trace

from helpers import cube_mesh, sample_clamp_linear

ROT = (25.0, -35.0, 10.0)
CENTRE_CUT = (1.0, 0.5, 0.3, 0.0)          # through the cube's centre, its cap in view


def volume(n=8, seed=3):
    return np.random.default_rng(seed).integers(0, 256, size=(n, n, n, 3), dtype=np.uint8)


def erode(mask, k=2):
    out = mask.copy()
    for axis in (0, 1):
        for s in range(1, k + 1):
            out &= np.roll(mask, s, axis) & np.roll(mask, -s, axis)
    return out


def _cut_scene(cuts, light, projection, size=96, vol=None, mesh=None):
    tex = Texture3D(volume() if vol is None else vol, wrap="clamp", filter="linear")
    obj = make_object("carve", mesh or cube_mesh(), tex, rotate=ROT, cuts=cuts)
    return make_scene([obj], size=size, projection=projection, light=light, msaa=1,
                      background=(0.2, 0.4, 0.6)), tex


# -- parameters (no GPU) ----------------------------------------------------------------------
def test_planes_are_made_unit_and_moved_into_the_unit_box():
    p = carve.make_params({"cuts": [(0, 0, 2, 1)]})
    assert p["cuts"] == ((0.0, 0.0, 1.0, 0.5),)
    # box [-1, 3] x [0, 1] x [0, 2]: E = 4, tc = (p - lo) / 4; z > 0.5 <=> tc.z > 0.125
    got = carve.shader_params(p, (np.array([-1.0, 0, 0]), np.array([3.0, 1, 2])))
    assert got == (0.0, 0.0, 1.0, 0.125)
    tech = techniques.get("carve")
    assert tech.constants_for(p) == {"LOD_BIAS": -0.75, "TAPS": 0, "CUTS": 1}
    assert tech.entry_points_for(p) == ("vs_main", "fs_cut")
    uncut = tech.params_for({"cuts": []})
    assert "cuts" not in uncut and tech.constants_for(uncut) == {"LOD_BIAS": -0.75, "TAPS": 0}
    assert tech.entry_points_for(uncut) == ("vs_main", "fs_main")


@pytest.mark.parametrize("cuts, needle", [
    ([(0, 0, 0, 1)], "must not be zero"),
    ([(1, 0, 0)], "four"),
    ([(1, 0, float("nan"), 0)], "finite"),
    ([(1, 0, 0, 0)] * 5, "at most 4"),
])
def test_bad_planes_are_refused(cuts, needle):
    with pytest.raises(BadInputError, match=needle):
        make_object("carve", cube_mesh(), cuts=cuts)


def test_open_mesh_warns_with_its_boundary_edge_count():
    m = cube_mesh()
    open_box = Mesh(m.positions, m.triangles[2:], name="open box")   # one face missing
    assert carve.boundary_edges(open_box.triangles) == 4
    assert carve.boundary_edges(m.triangles) == 0
    with pytest.warns(UserWarning, match=r"'open box' is not closed \(4 boundary edges\)"):
        obj = make_object("carve", open_box, cuts=[CENTRE_CUT])
    assert obj.params["cuts"]                  # still cut
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        make_object("carve", open_box)         # no cut: nothing to say
        make_object("carve", m, cuts=[CENTRE_CUT])


# -- on the GPU ---------------------------------------------------------------------------------
@pytest.mark.gpu
@pytest.mark.parametrize("projection", ["perspective", "ortho"])
@pytest.mark.parametrize("light", [False, True])
def test_cube_cut_through_its_centre_matches_the_reference(renderer, projection, light):
    """Cap pixels: the volume sampled at the ray-plane point (lit with the plane's normal);
    the removed half: the background; the rest: the cube's faces, as the reference says."""
    scene, tex = _cut_scene([CENTRE_CUT], light, projection)
    img = renderer.render(scene)[..., :3].astype(float)
    shape = Clipped(Box(), (CENTRE_CUT,))
    ref = render_reference(scene, shape, texture=tex)
    hits = trace(shape, ref.camera, *pixel_ndc(96, 96), scene.objects[0].rotation)
    cap = erode(hits.hit & (shape.on_plane(hits.p_obj) == 0))
    faces = erode(hits.hit & (shape.on_plane(hits.p_obj) < 0))
    assert cap.sum() > 800 and faces.sum() > 300
    err = np.abs(img - 255 * ref.rgb)
    assert err[cap].max() <= 2.5, err[cap].max()     # lavapipe's fixed-point trilinear
    if not light:       # lit, cube_mesh's shared vertices give its faces smooth normals
        assert err[faces].max() <= 2.5, err[faces].max()
    # where the uncut cube is hit and the cut one is not: the background, exactly
    removed = erode(trace(Box(), ref.camera, *pixel_ndc(96, 96), ROT).hit & ~hits.hit, 1)
    assert removed.sum() > 300
    assert np.all(img[removed] == np.array([51, 102, 153]))


@pytest.mark.gpu
def test_cap_tc_is_the_uncut_models(renderer):
    """A ramp volume (red = texel x) and a plane x = 0.5 of the cube [-1, 1]^3: the cap has
    tc.x = (0.5 - (-1)) / 2 = 0.75 of the uncut box everywhere, not 1 (the cut box's)."""
    n = 16
    ramp = np.zeros((n, n, n, 3), np.uint8)
    ramp[..., 0] = np.round(np.linspace(0, 255, n))[None, None, :]
    plane = (1.0, 0.0, 0.0, 0.5)
    obj = make_object("carve", cube_mesh(), Texture3D(ramp, wrap="clamp", filter="linear"),
                      rotate=(0.0, -60.0, 0.0), cuts=[plane])
    scene = make_scene([obj], size=96, projection="ortho", light=False, msaa=1)
    img = renderer.render(scene).astype(float)
    shape = Clipped(Box(), (plane,))
    ref = render_reference(scene, shape)
    hits = trace(shape, ref.camera, *pixel_ndc(96, 96), obj.rotation)
    cap = erode(hits.hit & (shape.on_plane(hits.p_obj) == 0))
    assert cap.sum() > 500
    tc = (hits.p_obj[cap] + 1.0) / 2.0
    assert np.allclose(tc[:, 0], 0.75) and np.all((tc >= 0) & (tc <= 1))
    want = sample_clamp_linear(ramp, tc)[:, 0]
    assert np.abs(img[cap][:, 0] - want).max() <= 1.5
    assert abs(want.mean() - 195.5) < 1e-9            # halfway between texels 11 and 12


@pytest.mark.gpu
def test_uncut_render_is_unchanged_and_a_plane_missing_the_model_cuts_nothing(renderer):
    plain = renderer.render(_cut_scene(None, True, "perspective")[0])
    empty = renderer.render(_cut_scene([], True, "perspective")[0])
    assert np.array_equal(plain, empty)
    far = renderer.render(_cut_scene([(1.0, 0.0, 0.0, 5.0)], True, "perspective")[0])
    assert np.array_equal(plain, far)        # fs_cut on a closed, uncut model: the same pixels


@pytest.mark.gpu
def test_two_planes_each_cap_lit_with_its_own_normal(renderer):
    cuts = [(0.0, 0.0, 1.0, 0.3), (1.0, 0.0, 0.0, 0.2)]
    scene, tex = _cut_scene(cuts, True, "perspective")
    img = renderer.render(scene)[..., :3].astype(float)
    shape = Clipped(Box(), tuple(cuts))
    ref = render_reference(scene, shape, texture=tex)
    hits = trace(shape, ref.camera, *pixel_ndc(96, 96), ROT)
    which = shape.on_plane(hits.p_obj)
    for i in (0, 1):
        cap = erode(hits.hit & (which == i))
        assert cap.sum() > 100, i
        assert np.abs(img[cap] - 255 * ref.rgb[cap]).max() <= 2.5


# -- the CLI and the viewer ------------------------------------------------------------------------
@pytest.mark.gpu
def test_cli_cut_option_matches_the_api(tmp_path, renderer):
    import imageio.v3 as iio
    from wgpu_tex import render
    from wgpu_tex.apps import cli
    out = tmp_path / "cut.png"
    assert cli.main(["render", "carve", "--size", "48", "--msaa", "1", "--cut", "0,0,1,0",
                     "--cut", "1,0,0,0.3", "-o", str(out)]) == 0
    ref = render("carve", size=48, msaa=1, cuts=[(0, 0, 1, 0), (1, 0, 0, 0.3)])
    uncut = render("carve", size=48, msaa=1)
    got = iio.imread(out)
    assert np.array_equal(got, ref) and not np.array_equal(got, uncut)


def test_viewer_cut_keys():
    from wgpu_tex.apps.viewer_state import ViewerState
    from wgpu_tex.scene.objects import Scene
    st = ViewerState()
    obj = make_object("carve", cube_mesh(1.0, center=(2.0, 0.0, 0.0)))
    scene = Scene()
    st.apply(scene, obj)
    assert "cuts" not in obj.params
    assert st.handle_key("c") == "cut"                     # on: through the box centre
    st.apply(scene, obj)
    (n, d), = [(np.array(c[:3]), c[3]) for c in obj.params["cuts"]]
    assert np.allclose(n, (0, 0, 1)) and np.isclose(d, 0.0)
    assert st.handle_key("]") == "cut"                     # moved along n by 5% of the extent
    st.apply(scene, obj)
    assert np.isclose(obj.params["cuts"][0][3], 0.05 * 2.0)
    st.handle_key("[")
    st.handle_key("ArrowRight")                            # turned 10 degrees about the view's y
    st.apply(scene, obj)
    n = np.array(obj.params["cuts"][0][:3])
    assert np.isclose(np.linalg.norm(n), 1.0) and np.isclose(n[2], np.cos(np.radians(10)))
    centre = np.array([2.0, 0.0, 0.0])                     # it still passes through the centre
    assert np.isclose(n @ centre, obj.params["cuts"][0][3])
    assert st.handle_key("c") == "cut"                     # off
    st.apply(scene, obj)
    assert "cuts" not in obj.params
    assert "cut" in st.describe("cut")


def _open_box():
    m = cube_mesh()
    return Mesh(m.positions, m.triangles[2:], name="open box")


def test_viewer_warns_once_when_an_open_mesh_is_cut(renderer):
    from wgpu_tex.apps.viewer_state import ViewerState
    from wgpu_tex.apps.window import Viewer
    lines = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        viewer = Viewer(make_scene([]), {"carve": lambda: make_object("carve", _open_box())},
                        ViewerState(), renderer=renderer, out=lines.append)
    viewer.note_open_mesh()
    assert lines == []                        # not cutting: nothing to say
    viewer.state.toggle_cut()
    viewer.note_open_mesh()
    viewer.note_open_mesh()
    assert len(lines) == 1 and "4 boundary edges" in lines[0]


@pytest.mark.gpu
def test_cli_warns_about_an_open_mesh_and_still_cuts(tmp_path, capsys, renderer):
    import trimesh
    from wgpu_tex.apps import cli
    box = _open_box()
    model = tmp_path / "open.obj"
    trimesh.Trimesh(box.positions, box.triangles, process=False).export(model)
    out = tmp_path / "o.png"
    assert cli.main(["render", "carve", "--model", str(model), "--size", "32", "--msaa", "1",
                     "--cut", "1,0,0,0", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "wgpu-tex: warning: carve: mesh" in err and "(4 boundary edges)" in err
    assert out.is_file()


@pytest.mark.gpu
def test_sphere_cap_is_a_disk_of_the_right_radius(renderer):
    """An icosphere cut by z = 0.5, seen head-on (ortho): the cap is the disk of radius
    sqrt(1 - 0.5^2) on screen, one colour (the ramp at tc.z = 0.75), as the reference's."""
    from wgpu_tex.scene.procedural import icosphere
    n = 16
    ramp = np.zeros((n, n, n, 3), np.uint8)
    ramp[..., 2] = np.round(np.linspace(0, 255, n))[:, None, None]     # blue grows with z
    plane = (0.0, 0.0, 1.0, 0.5)
    obj = make_object("carve", Mesh(*icosphere(5)), Texture3D(ramp, filter="linear"),
                      cuts=[plane])
    size = 128
    scene = make_scene([obj], size=size, projection="ortho", light=False, msaa=1)
    img = renderer.render(scene).astype(float)
    lo, hi = obj.mesh.positions.min(axis=0), obj.mesh.positions.max(axis=0)
    cap_blue = sample_clamp_linear(ramp, np.array([[0.5, 0.5, (0.5 - lo[2]) / np.max(hi - lo)]]))[0, 2]
    cap = np.abs(img[..., 2] - cap_blue) <= 1.0
    from wgpu_tex.truth.reference import Sphere
    shape = Clipped(Sphere(1.0), (plane,))
    ref = render_reference(scene, shape, texture=obj.texture)
    o, _ = ref.camera.ray(np.array([1.0]), np.array([0.0]))
    pixels_per_unit = (size / 2) / abs(o[0, 0] - ref.camera.ray(np.array([0.0]), np.array([0.0]))[0][0, 0])
    radius = np.sqrt(cap.sum() / np.pi) / pixels_per_unit
    assert cap.sum() > 2000 and abs(radius - np.sqrt(0.75)) < 0.01, radius
    yy, xx = np.mgrid[0:size, 0:size]
    r_pix = np.hypot(xx + 0.5 - size / 2, yy + 0.5 - size / 2) / pixels_per_unit
    assert cap[r_pix < np.sqrt(0.75) - 0.02].all() and not cap[r_pix > np.sqrt(0.75) + 0.02].any()
    hits = trace(shape, ref.camera, *pixel_ndc(size, size))
    ref_cap = hits.hit & (shape.on_plane(hits.p_obj) == 0)
    assert (cap != ref_cap).sum() < 2 * np.pi * np.sqrt(0.75) * pixels_per_unit * 0.5


@pytest.mark.parametrize("projection", ["ortho", "perspective"])
def test_depth_and_normals_are_the_caps_where_the_cap_is_drawn(renderer, projection):
    """A unit icosphere cut by a tilted plane: at the reference's cap pixels the normal
    output is the plane's normal and the depth that of the view ray meeting the plane;
    elsewhere on the sphere the depth is in front of the cap plane's removed side."""
    from wgpu_tex.scene.procedural import icosphere
    from wgpu_tex.scene.view import frame_view
    from wgpu_tex.truth.reference import Sphere
    plane = carve.unit_plane((0.8, -0.2, 1.0, 0.2))
    obj = make_object("carve", Mesh(*icosphere(5)), Texture3D(volume()), cuts=[plane])
    size = 96
    scene = make_scene([obj], size=size, projection=projection, msaa=1)
    got = renderer.render_outputs(scene, ("depth", "normal"))
    cam = frame_view(scene).camera
    nx, ny = pixel_ndc(size, size)
    o, d = cam.ray(nx, ny)
    n, off = np.array(plane[:3]), plane[3]
    t = (off - o @ n) / (d @ n)
    p = o + t[..., None] * d
    shape = Clipped(Sphere(1.0), (plane,))
    hits = trace(shape, cam, nx, ny)
    cap = erode(hits.hit & (shape.on_plane(hits.p_obj) == 0))
    assert cap.sum() > 1000
    assert np.abs(got["normal"][cap] - n).max() < 1e-4
    err = np.abs(got["depth"][cap] - (cam.distance - p[cap][:, 2]))
    assert err.max() < 2e-3, err.max()
    # the rest of the sphere: front faces on the kept side (the point the depth gives,
    # along each pixel's ray, satisfies n.p <= d)
    rest = erode(hits.hit) & ~erode(hits.hit & (shape.on_plane(hits.p_obj) == 0), 1) & \
        np.isfinite(got["depth"])
    rest &= ~(hits.hit & (shape.on_plane(hits.p_obj) == 0))
    z = cam.distance - got["depth"][rest]
    q = o[rest] + ((z - o[rest][:, 2]) / d[rest][:, 2])[:, None] * d[rest]
    assert rest.sum() > 300 and (q @ n).max() < off + 2e-3, rest.sum()
