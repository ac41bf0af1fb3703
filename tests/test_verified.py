"""The verified error budget (``verify=True``, wgpu_tex.budget.verified) and the truth at a sample
of pixels it measures with (wgpu_tex.truth.sampled): the sample is the full reference
where it is taken, its estimate agrees with the full RMS within its standard error, and
the verified choice is within E on the full truth while the front point below it is not."""
import subprocess
import sys

import numpy as np
import pytest

from wgpu_tex import budget, make_object, make_scene, render
from wgpu_tex.budget import verified
from wgpu_tex.errors import BadInputError
from wgpu_tex.truth import sampled
from wgpu_tex.truth.metrics import compare, erode
from wgpu_tex.truth.reference import render_reference

VIEW = (-20.0, 110.0, 35.0)      # a view the error model was not fitted on


def _scene(size, rotate=VIEW, tech="torus"):
    return make_scene([make_object(tech, rotate=rotate)], size=size)


@pytest.fixture(scope="module")
def torus96():
    scene = _scene(96)
    return scene, render_reference(scene, samples=4)


def test_sampled_pixels_are_the_full_reference_there(torus96):
    """Forced onto the sampled path (full_below=0): each drawn pixel's colour equals the
    full reference's bit for bit, and it is drawn only where compare() counts the interior."""
    scene, ref = torus96
    ts = sampled.pixel_truth(scene, pixels=300, full_below=0, seed=3)
    interior = erode(ref.coverage >= 1.0, 1)
    assert len(ts.xs) >= 300 and not ts.exact
    assert interior[ts.ys, ts.xs].all()
    assert np.array_equal(ts.rgb, ref.rgb[ts.ys, ts.xs])
    # the whole path is the interior itself
    whole = sampled.pixel_truth(scene)
    assert whole.exact and len(whole.xs) == interior.sum()


def test_estimate_agrees_with_the_full_rms(renderer, torus96):
    """The whole sample gives compare()'s RMS exactly; a 400-pixel sample (uniform, and
    weighted towards where two settings differ) lands within 3 of its own standard errors."""
    scene, ref = torus96
    img = renderer.render(scene)
    full = compare(img, ref.rgb, ref.coverage)["rms"]
    rms, se = sampled.pixel_truth(scene).error(img)
    assert rms == pytest.approx(full, rel=1e-12) and se == 0.0
    best = budget.render(renderer, _scene(96), {"segment_error_px": 0.1, "taps": 2,
                                                "lod_bias": -1.0, "ssaa": 2})
    for weights in (None, verified.proxy_weights(img, best)):
        est, se = sampled.pixel_truth(scene, pixels=400, full_below=0, weights=weights).error(img)
        assert 0 < se < 0.3 * full
        assert abs(est - full) <= 3 * se, (est, se, full)


def test_weights_follow_the_difference_and_keep_a_floor():
    a = np.zeros((4, 4, 4), np.uint8)
    b = a.copy()
    b[1, 2, :3] = 10
    w = verified.proxy_weights(a, b)
    assert w.sum() == pytest.approx(1.0)
    assert w[1, 2] == pytest.approx(0.5 + 0.5 / 16) and w[0, 0] == pytest.approx(0.5 / 16)
    assert np.allclose(verified.proxy_weights(a, a), 1 / 16)


@pytest.mark.slow
@pytest.mark.parametrize("e", [1.5, 3.0])
def test_verified_choice_is_within_e_and_the_cheaper_front_point_is_not(renderer, e):
    scene = _scene(128)
    ref = render_reference(_scene(128), samples=4)
    choice = budget.plan("torus", None, None, {}, scene, e)
    img, v = verified.render_verified(renderer, scene, choice)
    assert compare(img, ref.rgb, ref.coverage)["rms"] <= e
    assert v.measured["exact"] and v.measured["error"] <= e
    # the image is the chosen setting's own render
    assert np.array_equal(img, budget.render(renderer, _scene(128), v.settings))
    nxt = v.next_cheaper
    assert nxt is not None, "the cheapest setting passed: no point below to check"
    below = budget.render(renderer, _scene(128), nxt["settings"])
    assert compare(below, ref.rgb, ref.coverage)["rms"] > e
    assert "measured against the float64 truth" in v.explain()


def test_an_undecided_sample_is_replaced_by_the_whole_truth(renderer, monkeypatch):
    """A budget a hair above a front point's exact error: the sampled estimate of that
    point lands within its standard errors of E, so the check falls back to the whole
    reference, and the choice is within E while the front point below it is not, exactly."""
    scene = _scene(96)
    choice = budget.plan("torus", None, None, {}, scene, 1.5)
    _, exact = verified.render_verified(renderer, scene, choice)
    assert exact.measured["exact"] and not exact.measured["refined"]
    e = exact.measured["error"] + 0.004
    monkeypatch.setattr(sampled, "FULL_BELOW", 0)      # 96 px on the sampled path
    img, v = verified.render_verified(renderer, scene, budget.plan("torus", None, None, {},
                                                                   scene, e))
    m = v.measured
    assert m["refined"] and m["exact"]
    ref = render_reference(_scene(96), samples=4)
    assert compare(img, ref.rgb, ref.coverage)["rms"] == pytest.approx(m["error"], abs=1e-9)
    assert m["error"] <= e
    below = budget.render(renderer, _scene(96), v.next_cheaper["settings"])
    assert compare(below, ref.rgb, ref.coverage)["rms"] > e
    assert "came within its standard errors of E" in v.explain()


def test_an_unreachable_budget_names_the_best_measured_error(renderer):
    scene = _scene(64)
    choice = budget.choose("torus", 64, 50.0, feature=budget.view_feature(
        scene, budget.load_table()["tables"]["torus"]["feature"]))
    import dataclasses
    with pytest.raises(BadInputError, match=r"best error measured on this scene is \d+\.\d\d"):
        verified.render_verified(renderer, scene, dataclasses.replace(choice, max_error=0.05))


def test_verify_needs_a_budget(tmp_path):
    with pytest.raises(BadInputError, match="give max_error"):
        render("torus", size=32, verify=True)
    p = subprocess.run([sys.executable, "-m", "wgpu_tex", "render", "torus", "-o", str(tmp_path / "x.png"),
                        "--verify"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "give --max-error" in p.stderr


@pytest.mark.gpu
def test_cli_verify_explains_what_it_measured(tmp_path):
    out = tmp_path / "v.png"
    p = subprocess.run([sys.executable, "-m", "wgpu_tex", "render", "mirror", "-o", str(out),
                        "--size", "80", "--max-error", "2", "--verify", "--explain"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "measured against the float64 truth" in p.stdout and "(chosen)" in p.stdout
    assert out.exists()


@pytest.mark.parametrize("tech,model,options,e", [
    ("carve", "builtin:tetrahedron", {}, 5.0),        # a model the table was not fitted on
    ("torus", None, {"radii": (1.0, 0.2), "tiles": (3, 12)}, 3.0),   # other shape options
])
def test_verify_renders_scenes_the_table_was_not_fitted_on(renderer, tech, model, options, e):
    """With verify the budget takes another model or shape (the prediction only orders the
    candidates): the image is within E on that scene's own full truth, and --explain says
    the error was measured there. Without verify the same call is refused."""
    with pytest.raises(BadInputError):
        render(tech, model, size=96, max_error=e, rotate=VIEW, **options)
    img = render(tech, model, size=96, max_error=e, verify=True, rotate=VIEW, renderer=renderer,
                 **options)
    scene = make_scene([make_object(tech, model, rotate=VIEW, **options)], size=96)
    ref = render_reference(scene, samples=4)
    assert compare(img, ref.rgb, ref.coverage)["rms"] <= e
    choice = budget.plan(tech, model, None, options, scene, e, verify=True)
    assert any("measured on this scene" in n for n in choice.notes)
    # what the knobs cannot be applied to stays refused
    with pytest.raises(BadInputError, match="cuts"):
        budget.fitted_scene("carve", None, None, {"cuts": [(0, 0, 1, 0)]}, {}, verify=True)
