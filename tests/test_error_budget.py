"""The error budget (``max_error=`` / ``--max-error``, wgpu_tex.budget): the choice on a
synthetic table (cheapest within E, interpolation between sizes, the refusal with the best
achievable error), then the shipped table (bench/error_model.py) on held-back views at
128 px: the measured interior RMS against the float64 truth is within E."""
import subprocess
import sys

import numpy as np
import pytest

from wgpu_tex import budget, make_object, make_scene, render
from wgpu_tex.errors import BadInputError
from wgpu_tex.truth.metrics import compare
from wgpu_tex.truth.reference import render_reference

# rotations the shipped table was not fitted on (bench/error_model.py: HELD_BACK, and
# HELD_BACK_EXTRA for the torus)
HELD_BACK = ((-20.0, 110.0, 35.0), (75.0, -30.0, 50.0))
TORUS_HELD_BACK = ((55.0, -65.0, 140.0), (-80.0, 25.0, -60.0))


def synthetic_table():
    rows = [
        {"settings": {"lod_bias": 0.0, "ssaa": 1}, "rms": [4.0, 3.0, 2.0],
         "object_rms": [5.0, 4.0, 3.0], "gpu_ms": [1.0, 4.0, 16.0]},
        {"settings": {"lod_bias": -0.5, "ssaa": 1}, "default": True, "rms": [2.5, 1.8, 1.2],
         "object_rms": [3.0, 2.0, 1.5], "gpu_ms": [1.1, 4.4, 17.6]},
        {"settings": {"lod_bias": -0.5, "ssaa": 2}, "rms": [1.2, 0.9, 0.6],
         "object_rms": [1.5, 1.0, 0.8], "gpu_ms": [4.0, 16.0, 64.0]},
    ]
    return {"meta": {"adapter": "test"}, "sizes": [128, 256, 512],
            "tables": {"carve": {"model": "builtin:knot", "rows": rows}}}


def test_choose_takes_the_cheapest_setting_within_the_budget():
    t = synthetic_table()
    assert budget.choose("carve", 128, 5.0, t).settings == {"lod_bias": 0.0, "ssaa": 1}
    c = budget.choose("carve", 128, 3.0, t)
    assert c.settings == {"lod_bias": -0.5, "ssaa": 1} and c.error == pytest.approx(2.5)
    assert c.next_cheaper["settings"] == {"lod_bias": 0.0, "ssaa": 1}
    c = budget.choose("carve", 128, 2.0, t)
    assert c.settings == {"lod_bias": -0.5, "ssaa": 2} and c.gpu_ms == pytest.approx(4.0)
    assert c.default["error"] == pytest.approx(2.5)


def test_prediction_between_and_beyond_the_measured_sizes():
    t = synthetic_table()
    p = {tuple(r["settings"].items()): r for r in budget.predictions("carve", 181, t)}
    row = p[(("lod_bias", 0.0), ("ssaa", 1))]
    s = np.log(181) - np.log(128)
    assert row["error"] == pytest.approx(4.0 - s / np.log(2))          # linear in log size
    assert row["gpu_ms"] == pytest.approx(np.exp(2 * s))                 # log-log: t ~ s^2 here
    big = {tuple(r["settings"].items()): r for r in budget.predictions("carve", (1024, 1024), t)}
    assert big[(("lod_bias", 0.0), ("ssaa", 1))]["error"] == pytest.approx(2.0)   # held at 512's
    assert big[(("lod_bias", 0.0), ("ssaa", 1))]["gpu_ms"] == pytest.approx(64.0)  # pixels x4
    # between 256 and 512 the 2.0 budget first admits the default setting
    assert budget.choose("carve", 400, 2.0, t).settings == {"lod_bias": -0.5, "ssaa": 1}


def test_per_view_rows_predict_from_the_feature():
    t = synthetic_table()
    rows = t["tables"]["carve"]["rows"]
    rows[0]["rms_fit"] = [[1.0, 10.0, 0.5], [0.5, 10.0, 0.25], [0.0, 10.0, 0.0]]
    t["tables"]["carve"]["feature"] = {"name": "torus_detail", "values": [0.1, 0.3]}
    p = {tuple(r["settings"].items()): r for r in budget.predictions("carve", 128, t, 0.2)}
    assert p[(("lod_bias", 0.0), ("ssaa", 1))]["error"] == pytest.approx(1.0 + 2.0 + 0.5)
    assert p[(("lod_bias", -0.5), ("ssaa", 1))]["error"] == pytest.approx(2.5)  # no fit: worst
    p = {tuple(r["settings"].items()): r for r in budget.predictions("carve", 128, t)}
    assert p[(("lod_bias", 0.0), ("ssaa", 1))]["error"] == pytest.approx(4.0)   # no feature
    c = budget.choose("carve", 128, 3.6, t, feature=0.2)
    assert c.settings == {"lod_bias": 0.0, "ssaa": 1} and c.feature["value"] == 0.2
    assert "view feature: torus_detail = 0.2000" in c.explain()
    c = budget.choose("carve", 128, 5.0, t, feature=0.5)
    assert any("outside the fitted 0.1000 .. 0.3000" in n for n in c.notes)


def _torus_scene(rotate, size=128):
    return make_scene([make_object("torus", rotate=rotate)], size=size)


def test_torus_prediction_is_per_view():
    """Two fitting views whose measured errors differ (the table's own measurements) get
    different predictions, ordered as the measurements; every fitting view's measured
    error at every setting and size is covered by its prediction (the margin is the
    largest leave-one-out residual), and the feature the budget computes now is the one
    the table was fitted with."""
    tab = budget.load_table()["tables"]["torus"]
    spec = tab["feature"]
    views = [tuple(v) for v in spec["views"]]
    assert len(views) >= 12 and not set(views) & set(HELD_BACK + TORUS_HELD_BACK)
    default = next(r for r in tab["rows"] if r["default"])
    measured = default["rms_views"][0]                       # 128 px, per fitting view
    easy, hard = int(np.argmin(measured)), int(np.argmax(measured))
    assert measured[hard] - measured[easy] > 0.5
    feats = {}
    for i in (easy, hard):
        feats[i] = budget.view_feature(_torus_scene(views[i]), spec)
        assert feats[i] == pytest.approx(spec["values"][i], abs=1e-4)
    pred = {i: next(p["error"] for p in budget.predictions("torus", 128, feature=feats[i])
                    if p["default"]) for i in feats}
    assert pred[hard] - pred[easy] > 0.25 * (measured[hard] - measured[easy])
    assert pred[easy] < max(measured) - 0.25                  # tighter than the worst view
    for row in tab["rows"]:
        for fit, errs in zip(row["rms_fit"], row["rms_views"]):
            a, b, margin = fit
            for f, e in zip(spec["values"], errs):
                assert a + b * f + margin >= e - 2e-3, (row["settings"], f, e)


def test_explain_prints_the_view_feature():
    scene = _torus_scene(TORUS_HELD_BACK[0])
    spec = budget.load_table()["tables"]["torus"]["feature"]
    choice = budget.plan("torus", None, None, {}, scene, 3.0)
    value = budget.view_feature(scene, spec)
    assert choice.feature["value"] == pytest.approx(value)
    assert f"view feature: torus_detail = {value:.4f}" in choice.explain()
    assert choice == budget.choose("torus", 128, 3.0, feature=value)


def test_refusal_names_the_best_achievable_error():
    with pytest.raises(BadInputError, match=r"cannot be met .* best the error model predicts is 1\.20"):
        budget.choose("carve", 128, 1.0, synthetic_table())
    for bad in (0.0, -1.0, float("nan"), "x"):
        with pytest.raises(BadInputError, match="max error must be"):
            budget.choose("carve", 128, bad, synthetic_table())


def test_shipped_table_is_the_benchmarks_data():
    t = budget.load_table()
    assert set(t["tables"]) == {"carve", "mirror", "torus", "uv"}
    assert "llvmpipe" in t["meta"]["adapter"] or t["meta"]["adapter"]
    for tech, tab in t["tables"].items():
        assert sum(r.get("default", False) for r in tab["rows"]) == 1, tech
        sizes = tab.get("sizes", t["sizes"])
        for r in tab["rows"]:
            assert len(r["rms"]) == len(r["gpu_ms"]) == len(sizes)
            assert all(g > 0 for g in r["gpu_ms"])
            if "feature" in tab:
                assert len(r["rms_fit"]) == len(r["rms_views"]) == len(sizes)
                assert all(len(v) == len(tab["feature"]["values"]) for v in r["rms_views"])


def test_models_the_table_was_not_measured_on_are_refused():
    with pytest.raises(BadInputError, match="built-in scene"):
        render("carve", "builtin:tetrahedron", size=64, max_error=3.0)
    with pytest.raises(BadInputError, match="radii"):
        render("torus", size=64, max_error=3.0, radii=(1.0, 0.2))
    with pytest.raises(BadInputError, match="colour image only"):
        render("torus", size=64, max_error=3.0, outputs=("depth",))


def _measured(tech, rotate, img):
    model = {"carve": "builtin:knot", "mirror": "builtin:sphere", "torus": None,
             "uv": "builtin:crate"}[tech]
    scene = make_scene([make_object(tech, model, rotate=rotate)], size=128)
    ref = render_reference(scene, None, samples=4)
    return compare(img, ref.rgb, ref.coverage)["rms"]


@pytest.mark.gpu
@pytest.mark.slow
@pytest.mark.parametrize("tech,rotate,e", [("carve", HELD_BACK[0], 2.0),
                                           ("mirror", HELD_BACK[1], 1.0),
                                           ("torus", HELD_BACK[0], 1.5),
                                           ("torus", HELD_BACK[1], 3.0),
                                           ("torus", TORUS_HELD_BACK[0], 2.0),
                                           ("torus", TORUS_HELD_BACK[1], 2.0),
                                           ("uv", HELD_BACK[0], 1.5),
                                           ("uv", HELD_BACK[1], 2.0)])
def test_max_error_holds_on_held_back_views(renderer, tech, rotate, e):
    scene = make_scene([make_object(tech, rotate=rotate)], size=128)
    choice = budget.plan(tech, None, None, {}, scene, e)
    img = render(tech, size=128, rotate=rotate, max_error=e, renderer=renderer)
    rms = _measured(tech, rotate, img)
    assert rms <= e, (choice.settings, choice.error, rms)


def cli(*argv):
    return subprocess.run([sys.executable, "-m", "wgpu_tex", *argv], capture_output=True, text=True,
                          timeout=300)


@pytest.mark.gpu
@pytest.mark.parametrize("tech", ["mirror", "torus"])
def test_cli_max_error_explain(tmp_path, tech):
    out = tmp_path / "m.png"
    p = cli("render", tech, "-o", str(out), "--size", "96", "--max-error", "2", "--explain")
    assert p.returncode == 0, p.stderr
    c = budget.plan(tech, None, None, {}, make_scene([make_object(tech)], size=96), 2.0)
    text = p.stdout
    if tech == "torus":
        assert f"view feature: torus_detail = {c.feature['value']:.4f}" in text
    assert "chosen: " + ", ".join(f"{k}={v}" for k, v in c.settings.items()) in text
    assert f"predicted error: {c.error:.2f} RMS" in text
    assert f"predicted cost: {c.gpu_ms:.1f} ms GPU" in text
    import imageio.v3 as iio
    assert iio.imread(out).shape[:2] == (96, 96)


def test_cli_refuses_an_impossible_budget(tmp_path):
    p = cli("render", "torus", "-o", str(tmp_path / "t.png"), "--size", "64", "--max-error", "0.01")
    scene = _torus_scene((0.0, 0.0, 0.0), size=64)        # the CLI's default view
    feature = budget.view_feature(scene, budget.load_table()["tables"]["torus"]["feature"])
    best = min(r["error"] for r in budget.predictions("torus", 64, feature=feature))
    assert p.returncode == 2
    assert "max error 0.01 cannot be met for torus at 64x64 px" in p.stderr
    assert f"best the error model predicts is {best:.2f} levels RMS" in p.stderr
    assert not (tmp_path / "t.png").exists()


def test_simulation_studies_the_shipped_margin_rule():
    """bench/error_model.py --simulate: its first rule is the fit the table ships (the
    stored rms_fit of every torus row, recomputed from the stored per-view errors), and a
    rule with a smaller margin is never more often within E (only tighter)."""
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1] / "bench"))
    import error_model
    tab = budget.load_table()["tables"]["torus"]
    shipped = next(iter(error_model.MARGIN_RULES.values()))
    for r in tab["rows"][:12]:
        got = shipped(tab["feature"]["values"], r["rms_views"])
        # (the table stores the features rounded to 5 decimals, the fit used them unrounded)
        assert np.allclose(np.array(got), np.array(r["rms_fit"]), rtol=1e-3, atol=2e-3), r["settings"]
    small = {"meta": {}, "sizes": tab["sizes"], "tables": {"torus": {**tab, "rows": tab["rows"]}}}
    rules = error_model.MARGIN_RULES
    error_model.MARGIN_RULES = {k: rules[k] for k in list(rules)[::4]}   # shipped, 80 %
    try:
        res = error_model.simulate(small)
    finally:
        error_model.MARGIN_RULES = rules
    shipped_res, loose = res
    assert shipped_res["within"] / shipped_res["choices"] >= loose["within"] / loose["choices"]
    assert loose["next_misses"] / loose["next_cheaper"] >= shipped_res["next_misses"] / shipped_res["next_cheaper"]
