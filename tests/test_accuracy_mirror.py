"""The mirror's built-in sphere shaded on the exact sphere (``surface="sphere"``, set by the
built-in model's ``Mesh.analytic``): the interior matches the float64 sphere truth at
default quality and no longer depends on the tessellation; other meshes keep their
interpolated vertex normals (numbers in the comments are lavapipe's)."""
import numpy as np
import pytest

from wgpu_tex import make_object, make_scene
from wgpu_tex.budget import sphere_model
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.scene.procedural import icosphere
from wgpu_tex.scene.textures import Texture2D
from wgpu_tex.techniques import mirror
from wgpu_tex.truth.metrics import compare
from wgpu_tex.truth.reference import Sphere, render_reference

ROT = (30.0, 40.0, 10.0)


def test_builtin_sphere_is_shaded_as_a_sphere_and_other_meshes_are_not():
    assert make_object("mirror", rotate=ROT).params["surface"] == "sphere"
    assert make_object("mirror", "builtin:sphere").params["surface"] == "sphere"
    assert "surface" not in make_object("mirror", Mesh(*icosphere(4))).params
    assert make_object("mirror", "builtin:sphere", surface="mesh").params["surface"] == "mesh"
    assert "surface" not in make_object("carve", "builtin:sphere").params   # mirror's option only
    assert mirror.TECHNIQUE.constants_for({"surface": "sphere"})["SPHERE"] == 1
    assert mirror.TECHNIQUE.constants_for({"surface": "sphere_hit"})["SPHERE"] == 2


def test_sphere_params_place_the_unit_sphere_in_unit_box_space():
    # box (-1, -1, -1)..(1, 1, 1): unit box t = (p + 1) / 2, so the centre is 1/2, radius 1/2
    on = {"surface": "sphere"}
    assert mirror.sphere_params(on, ((-1, -1, -1), (1, 1, 1))) == pytest.approx((0.5, 0.5, 0.5, 0.5))
    assert mirror.sphere_params({}, ((-1, -1, -1), (1, 1, 1))) == (0.0, 0.0, 0.0, 0.0)   # mesh: unused
    # a box narrower in z than in x: the largest extent scales all three axes
    c = mirror.sphere_params(on, ((-1.0, -0.5, -0.25), (1.0, 0.5, 0.25)))
    assert c == pytest.approx((0.5, 0.25, 0.125, 0.5))


def test_reference_of_an_analytic_mesh_is_the_sphere():
    obj = make_object("mirror", rotate=ROT)
    scene = make_scene([obj], size=24)
    a = render_reference(scene, None)
    b = render_reference(scene, Sphere(1.0))
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.coverage, b.coverage)


def _rms(renderer, obj, size=128, msaa=4):
    scene = make_scene([obj], size=size, msaa=msaa)
    ref = render_reference(scene, Sphere(1.0), samples=4)
    return compare(renderer.render(scene), ref.rgb, ref.coverage)


@pytest.mark.gpu
def test_mirror_default_quality_within_2_levels(renderer):
    # built-in sphere (icosphere(4)) with the sphere's normal through each fragment's
    # point, hills probe, reflect, bias -0.25, MSAA 4, 128 px: RMS 1.17 measured (1.98 with
    # the interpolated normals); 1.16 / 0.67 at 256 / 512 px (2.48 / 2.41 before); at the
    # eye ray's hit ("sphere_hit") 1.16 / 1.07 / 0.44 (bench/TIME_VS_ERROR.md)
    c = _rms(renderer, make_object("mirror", rotate=ROT))
    assert c["rms"] < 1.4, c
    assert c["silhouette_mismatches"] <= 4, c
    hit = _rms(renderer, make_object("mirror", rotate=ROT, surface="sphere_hit"))
    assert hit["rms"] < 1.4, hit


@pytest.mark.gpu
def test_sphere_surface_frees_the_interior_from_the_tessellation(renderer):
    # icosphere(3) at 128 px: at the eye ray's hit 1.16 (= icosphere(4)'s), through the
    # fragment's point 1.58 (the flat point's direction is off by the sagitta's slope),
    # interpolated normals 5.22
    coarse = sphere_model(3)
    err = {s: _rms(renderer, make_object("mirror", coarse, rotate=ROT, surface=s))["rms"]
           for s in ("sphere_hit", "sphere", "mesh")}
    assert err["sphere_hit"] < 1.4 and err["sphere"] < 2.0 and err["mesh"] > 3.0, err


@pytest.mark.gpu
def test_sphere_surface_formulas_on_a_smooth_probe(renderer):
    # a smooth environment, MSAA 1, 1 sample, coarse icosphere(2): at the ray's hit only the
    # 8-bit rounding differs from the truth (RMS ~0.3); through the fragment's point 0.88
    yy, xx = np.mgrid[0:64, 0:64] / 63.0
    probe = np.stack([xx, yy, 0.5 + 0.5 * xx * yy], -1)
    tex = Texture2D((probe * 255).astype(np.uint8), wrap="clamp", mipmaps=False)
    err = {}
    for surface in ("sphere_hit", "sphere"):
        obj = make_object("mirror", sphere_model(2), tex, rotate=ROT, surface=surface)
        scene = make_scene([obj], size=96, msaa=1)
        ref = render_reference(scene, Sphere(1.0), samples=1)
        err[surface] = compare(renderer.render(scene), ref.rgb, ref.coverage)["rms"]
    assert err["sphere_hit"] < 0.6 and err["sphere"] < 1.2, err
