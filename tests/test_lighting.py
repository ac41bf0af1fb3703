"""Phong in the object's lighting space (common.wgsl, uniforms.lighting_space):
the eye and the light moved into object or carve texture space keep every dot product
the shader takes; the specular exponent by repeated squaring agrees with pow(); a
non-integer exponent still works; the torus's per-pixel normal from the position and the
spindle torus's interpolated one both match the CPU reference."""
import numpy as np
import pytest

import re

from wgpu_tex import make_object
from wgpu_tex import make_scene
from wgpu_tex import techniques
from wgpu_tex.techniques import torus
from wgpu_tex.gpu import uniforms
from wgpu_tex.scene.camera import Camera, rotation_matrix
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.truth.metrics import compare
from wgpu_tex.truth.reference import Sphere, render_reference
from wgpu_tex.gpu.renderer import wgsl_dir
from wgpu_tex.gpu.uniforms import lighting_space, shininess_constant
from wgpu_tex.scene.procedural import icosphere
from wgpu_tex.scene import Light
from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.textures import Texture2D, Texture3D

from test_reference import smooth_tile, smooth_volume


@pytest.mark.parametrize("s,want", [(32.0, 32), (1.0, 1), (255.0, 255), (7.0, 7),
                                    (20.5, 0), (0.0, 0), (256.0, 0), (1e9, 0)])
def test_shininess_constant_is_the_exponent_only_when_squaring_can_do_it(s, want):
    assert shininess_constant(Light(shininess=s)) == want


@pytest.mark.parametrize("technique", ["carve", "torus"])
@pytest.mark.parametrize("projection", ["perspective", "ortho"])
def test_lighting_space_keeps_the_dot_products_of_world_space(technique, projection):
    rng = np.random.default_rng(11)
    tech = techniques.get(technique)
    obj = make_object(technique, rotate=(25.0, -60.0, 110.0))
    obj.scale, obj.offset = 2.5, (3.0, -1.0, 0.5)
    carve = np.array([0.4, 0.5, 0.6, 0.37])
    light = Light(direction=(0.3, 1.0, 0.4))
    cam = Camera(radius=4.0, projection=projection, fovy=40.0, zoom=1.0, aspect=1.0, frame=4.0)
    R = rotation_matrix(*obj.rotation)
    u = lighting_space(tech, carve, obj, R, cam, light)
    assert u.shape == (8,)
    eye, w, to_light = u[:3], u[3], u[4:7]
    assert w == (1.0 if projection == "perspective" else 0.0)
    p = rng.normal(size=(50, 3))                                  # uploaded positions
    n = rng.normal(size=(50, 3))
    world = (2.5 * (R @ p.T)).T + obj.offset
    n_world = (R @ n.T).T
    lit = p * carve[3] + carve[:3] if technique == "carve" else p

    def unit(x):
        return x / np.linalg.norm(x, axis=-1, keepdims=True)

    fwd_world = -cam.view()[2, :3]
    if projection == "perspective":
        v_world = unit(cam.eye - world)
    else:
        v_world = np.broadcast_to(-fwd_world, p.shape)
    v_lit = unit(eye - lit * w)                                   # common.wgsl toward_eye()
    l_world = light.unit_direction()
    for a_w, a_l, b_w, b_l in [(unit(n_world), unit(n), v_world, v_lit),
                               (unit(n_world), unit(n), l_world, to_light),
                               (l_world, to_light, v_world, v_lit)]:
        dw = np.einsum("...i,...i", a_w, b_w)
        dl = np.einsum("...i,...i", a_l, b_l)
        assert np.abs(dw - dl).max() < 1e-12


def wgsl_struct_bytes(name: str) -> int:
    """Size of a common.wgsl struct made of mat4x4f, vec4f and array<vec4f, N> members
    (16-byte aligned, so no padding), read from the WGSL source."""
    src = (wgsl_dir() / "common.wgsl").read_text()
    body = re.search(r"struct " + name + r" \{(.*?)\};", src, re.S).group(1)
    members = re.findall(r"^\s*\w+: (array<vec4f, (\d+)>|\w+),", body, re.M)
    sizes = {"mat4x4f": 64, "vec4f": 16}
    assert members and all(n or t in sizes for t, n in members), members
    return sum(16 * int(n) if n else sizes[t] for t, n in members)


@pytest.mark.parametrize("technique", ["carve", "mirror", "torus"])
@pytest.mark.parametrize("projection", ["perspective", "ortho"])
def test_uniform_bytes_match_the_wgsl_structs(technique, projection):
    obj = make_object(technique)
    cam = Camera(radius=2.0, projection=projection)
    light = Light()
    assert len(uniforms.frame_bytes(cam, light)) == wgsl_struct_bytes("Frame") == 144
    obj_bytes = uniforms.object_bytes(obj, techniques.get(technique), np.zeros(4), cam, light)
    assert len(obj_bytes) == wgsl_struct_bytes("Object") == 240
    frame = np.frombuffer(uniforms.frame_bytes(cam, light), np.float32)
    assert np.allclose(frame[:16].reshape(4, 4).T, cam.view_proj(), rtol=1e-6, atol=1e-6)
    eye = frame[16:20]
    if projection == "perspective":
        assert np.allclose(eye, [*cam.eye, 1.0])
    else:                                      # at infinity, toward the camera
        assert np.allclose(eye, [0, 0, 1, 0]) and np.allclose(frame[20:23], [0, 0, -1])
    assert np.allclose(frame[24:36], [*[light.ambient] * 3, 0, *[light.diffuse] * 3, 0,
                                      *[light.specular] * 3, light.shininess])


def _lit_sphere(shininess, size=96):
    obj = make_object("carve", Mesh(*icosphere(4)), Texture3D(smooth_volume()), rotate=(30, 40, 10))
    scene = make_scene([obj], size=size, msaa=1)
    scene.light = Light(shininess=shininess)
    return obj, scene


@pytest.mark.gpu
def test_specular_by_squaring_agrees_with_pow(renderer, monkeypatch):
    obj, scene = _lit_sphere(32.0)
    squared = renderer.render(scene).astype(int)
    monkeypatch.setattr(uniforms, "shininess_constant", lambda light: 0)
    powed = renderer.render(scene).astype(int)
    assert np.abs(squared - powed).max() <= 1                      # float rounding only
    scene.light = Light(shininess=8.0)
    broader = renderer.render(scene).astype(int)
    assert np.abs(broader - powed).max() > 20                      # the exponent is used


@pytest.mark.gpu
def test_non_integer_exponent_matches_the_reference(renderer):
    # measured RMS 0.40, max 2.6 (shininess 20.5 takes the pow() path)
    obj, scene = _lit_sphere(20.5, size=128)
    assert shininess_constant(scene.light) == 0
    img = renderer.render(scene)
    ref = render_reference(scene, Sphere(1.0))
    c = compare(img, ref.rgb, ref.coverage)
    assert c["rms"] < 0.55 and c["max"] < 5.0, c


def _torus_vs_reference(renderer, radii, segments):
    tile = Texture2D(smooth_tile(), wrap="repeat", mipmaps=False)
    obj = make_object("torus", texture=tile, tiles=(1, 2), radii=radii, rotate=(30, 40, 10),
                      segments=segments)
    scene = make_scene([obj], size=128, msaa=4)
    img = renderer.render(scene)
    ref = render_reference(scene, None, samples=4)
    return compare(img, ref.rgb, ref.coverage)


def test_torus_entry_points_follow_the_shape():
    t = techniques.get("torus")
    assert t.entry_points_for({"radii": (1.0, 0.4)}) == ("vs_main", "fs_main")
    assert t.entry_points_for({"radii": (0.5, 0.7)}) == ("vs_spindle", "fs_spindle")
    assert t.entry_points_for({"radii": (1.0, 1.0)}) == ("vs_spindle", "fs_spindle")
    # (R, r, U, V): the tile counts let the fragment stage continue uv from exact angles;
    # then how far it may move uv: one cell of the grid drawn, half the tiles when unknown
    params = {"radii": (1.5, 0.2), "segments": (16, 60)}
    assert t.shader_params_for(params) == (1.5, 0.2, 2.0, 30.0, 1.0, 15.0)
    plan = torus.compute_plan(params)
    assert t.shader_params_for(params, plan=plan) == (1.5, 0.2, 2.0, 30.0, 2.0 / 16, 30.0 / 60)


@pytest.mark.gpu
def test_torus_normal_from_the_position_beats_interpolation_on_a_coarse_grid(renderer, monkeypatch):
    # measured at 128 px, 16x32 grid: RMS 0.99 from the position, 1.31 interpolated
    # (the shading normal is the formula's at every pixel, not a blend of the corners')
    from wgpu_tex.techniques import torus as torus_mod
    analytic = _torus_vs_reference(renderer, (1.0, 0.4), (16, 32))
    interp = techniques.Technique(**{**vars(torus_mod.TECHNIQUE),
                                     "entry_points": lambda p: ("vs_spindle", "fs_spindle")})
    techniques.register(interp)
    try:
        interpolated = _torus_vs_reference(renderer, (1.0, 0.4), (16, 32))
    finally:
        techniques.register(torus_mod.TECHNIQUE)
    assert analytic["rms"] < 0.85 * interpolated["rms"], (analytic, interpolated)


@pytest.mark.gpu
def test_spindle_torus_matches_the_reference(renderer):
    # R 0.5, r 0.7, 64x128: RMS 0.51 measured; the max (33) sits on the self-intersection
    # curve, where the nearer sheet switches within a pixel
    c = _torus_vs_reference(renderer, (0.5, 0.7), (64, 128))
    assert c["covered"] > 5000
    assert c["rms"] < 0.8, c


def test_light_is_validated_naming_the_field():
    for kw, word in (({"direction": (0, 0, 0)}, "direction"), ({"direction": (1, np.nan, 0)}, "direction"),
                     ({"ambient": -0.1}, "ambient"), ({"diffuse": (1, 2)}, "diffuse"),
                     ({"specular": np.inf}, "specular"), ({"shininess": -1}, "shininess"),
                     ({"shininess": np.nan}, "shininess")):
        with pytest.raises(BadInputError, match=word):
            Light(**kw)


@pytest.mark.gpu
def test_coloured_light_matches_the_reference_and_grey_equals_scalar(renderer):
    obj = make_object("carve", Mesh(*icosphere(4)), Texture3D(smooth_volume()), rotate=(30, 40, 10))
    scene = make_scene([obj], size=64, msaa=1)
    grey = renderer.render(scene)
    scene.light = Light(ambient=(0.25, 0.25, 0.25), diffuse=0.65, specular=(0.35,) * 3)
    assert np.array_equal(renderer.render(scene), grey)
    scene.light = Light(direction=(-1.0, 0.5, 1.0), ambient=(0.3, 0.1, 0.0),
                        diffuse=(0.2, 0.9, 0.4), specular=(0.5, 0.5, 0.0), shininess=12)
    img = renderer.render(scene)
    ref = render_reference(scene, Sphere(1.0), samples=1)
    c = compare(img, ref.rgb, ref.coverage)
    assert c["rms"] < 1.0, c
    # the red channel carries no specular and the blue no ambient: channels differ
    assert np.abs(img[..., 0].astype(int) - img[..., 2]).max() > 40
