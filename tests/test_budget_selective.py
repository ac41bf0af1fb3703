"""Selective shading as a knob of the error budget (``selective`` in a row's settings,
wgpu_tex.budget): chosen when it is the cheapest within E, listed among the candidates
--explain shows, rendered as Scene.selective, measured on the truth by --verify, and in
the shipped table with a cost measured in the benchmark's run (bench/error_model.py
--selective) while the grid's rows are as they were fitted."""
import dataclasses

import numpy as np
import pytest

from wgpu_tex import budget, make_object, make_scene
from wgpu_tex.budget import verified
from wgpu_tex.truth.metrics import compare
from wgpu_tex.truth.reference import render_reference

DEFAULT = {"lod_bias": -0.75, "ssaa": 1}
SEL2 = {**DEFAULT, "selective": 2}


def table(sel_ms=(2.0, 8.0, 32.0)):
    """A carve table: the default, supersampling 2x2 and selective 2x2 at ``sel_ms``."""
    rows = [
        {"settings": dict(DEFAULT), "default": True, "rms": [3.0, 2.0, 1.5],
         "object_rms": [4.0, 3.0, 2.0], "gpu_ms": [1.0, 4.0, 16.0]},
        {"settings": {**DEFAULT, "ssaa": 2}, "rms": [1.2, 0.9, 0.8],
         "object_rms": [1.5, 1.0, 0.8], "gpu_ms": [4.0, 16.0, 64.0]},
        {"settings": dict(SEL2), "rms": [1.3, 0.95, 0.8],
         "object_rms": [1.6, 1.1, 0.9], "gpu_ms": list(sel_ms)},
    ]
    return {"meta": {"adapter": "test"}, "sizes": [128, 256, 512],
            "tables": {"carve": {"model": "builtin:knot", "rows": rows}}}


def test_the_budget_chooses_selective_where_it_is_the_cheapest_within_e():
    c = budget.choose("carve", 128, 1.5, table())
    assert c.settings == SEL2 and c.gpu_ms == pytest.approx(2.0)
    assert c.next_cheaper["settings"] == DEFAULT
    # dearer than supersampling at the same error: supersampling wins
    c = budget.choose("carve", 128, 1.5, table(sel_ms=(5.0, 20.0, 80.0)))
    assert c.settings == {**DEFAULT, "ssaa": 2}
    # a budget supersampling cannot meet but selective can
    t = table(sel_ms=(5.0, 20.0, 80.0))
    t["tables"]["carve"]["rows"][2]["rms"] = [1.0, 0.7, 0.6]
    assert budget.choose("carve", 128, 1.1, t).settings == SEL2


def test_selective_is_listed_among_the_candidates_even_when_it_loses():
    c = budget.choose("carve", 128, 1.5, table(sel_ms=(5.0, 20.0, 80.0)))
    shown = {budget._knobs(x["settings"]): x for x in c.candidates}
    sel = shown[budget._knobs(SEL2)]
    assert sel["gpu_ms"] == pytest.approx(5.0) and sel["within"] and not sel["chosen"]
    assert shown[budget._knobs({**DEFAULT, "ssaa": 2})]["chosen"]
    text = c.explain()
    assert "candidates (the predicted front and the selective-shading settings" in text
    assert "lod_bias=-0.75, ssaa=1, selective=2: 1.30 RMS, 5.0 ms, within E" in text
    assert "lod_bias=-0.75, ssaa=1: 3.00 RMS, 1.0 ms, over E" in text


def test_the_shipped_table_has_measured_selective_rows_for_every_technique():
    """Each table has the default with selective 2 and 4; their time is the default's
    modelled GPU time plus the wall-clock time the reshade passes added in the same run,
    which is more than nothing; the grid's rows have no selective knob."""
    data = budget.load_table()
    for tech, tab in data["tables"].items():
        rows = tab["rows"]
        default = next(r for r in rows if r.get("default"))
        sel = {budget.selective_of(r["settings"]): r for r in rows
               if budget.selective_of(r["settings"])}
        assert set(sel) == {2, 4}, tech
        for k, r in sel.items():
            assert r["settings"] == {**default["settings"], "selective": k}
            assert len(r["rms"]) == len(tab["sizes"]) == len(r["gpu_ms"])
            for g, d, w, b in zip(r["gpu_ms"], default["gpu_ms"], r["wall_ms_measured"],
                                  r["wall_ms_base"]):
                assert w > b and g == pytest.approx(d + w - b, abs=2e-3)
            if "feature" in tab:
                assert len(r["rms_views"][0]) == len(tab["feature"]["values"])
        # more samples at the marked pixels: less error at every size than the default
        assert all(a < b for a, b in zip(sel[2]["rms"], default["rms"])), tech
        assert all(a <= b + 0.05 for a, b in zip(sel[4]["rms"], sel[2]["rms"])), tech
    assert "selective" in data["meta"]


def test_with_a_budget_the_quality_is_the_budgets():
    """A scene asking for selective shading is told (a note) that the budget's choice
    replaces it."""
    scene = make_scene([make_object("carve", "builtin:knot")], size=64, quality="selective")
    c = budget.plan("carve", None, None, {}, scene, 3.0)
    assert any("the scene's own quality is replaced" in n for n in c.notes)
    plain = budget.plan("carve", None, None, {}, make_scene([make_object("carve", "builtin:knot")],
                                                            size=64), 3.0)
    assert not any("quality" in n for n in plain.notes) and plain.settings == c.settings


@pytest.mark.gpu
def test_a_selective_setting_renders_as_the_scenes_selective_shading(renderer):
    """budget.render with selective=2 is the renderer's image of the scene with
    Scene.selective = 2 bit for bit (and differs from the default's), and the scene's own
    quality is as it was afterwards."""
    scene = make_scene([make_object("carve", "builtin:knot", rotate=(-20.0, 110.0, 35.0))],
                       size=64)
    img = budget.render(renderer, scene, SEL2)
    assert scene.selective == 0
    fast = budget.render(renderer, scene, DEFAULT)
    scene.selective = 4          # (as --quality selective4 asks): the row's setting wins
    assert np.array_equal(budget.render(renderer, scene, DEFAULT), fast)
    assert scene.selective == 4
    direct = make_scene([make_object("carve", "builtin:knot", rotate=(-20.0, 110.0, 35.0))],
                        size=64, quality="selective")
    budget.apply(DEFAULT, direct.objects[0])
    assert np.array_equal(img, renderer.render(direct))
    assert not np.array_equal(img, fast)


@pytest.mark.gpu
def test_verify_measures_a_selective_candidate_on_the_truth(renderer):
    """--verify on a small carve case whose table puts selective 2x2 on the front: it is
    rendered and measured against the truth of the scene like any candidate, its
    measured RMS the one compare() gives its image against the float64 reference."""
    rot = (-20.0, 110.0, 35.0)
    scene = make_scene([make_object("carve", "builtin:knot", rotate=rot)], size=64)
    t = table()
    choice = budget.choose("carve", 64, 2.5, t)
    assert choice.settings == SEL2
    img, v = verified.render_verified(renderer, scene, dataclasses.replace(choice), table=t)
    tried = {budget._knobs(x["settings"]): x for x in v.measured["tried"]}
    assert budget._knobs(SEL2) in tried
    ref = render_reference(make_scene([make_object("carve", "builtin:knot", rotate=rot)],
                                      size=64), samples=4)
    sel_img = budget.render(renderer, scene, SEL2)
    rms = compare(sel_img, ref.rgb, ref.coverage)["rms"]
    assert tried[budget._knobs(SEL2)]["rms"] == pytest.approx(rms, abs=1e-9)
    fast = compare(budget.render(renderer, scene, DEFAULT), ref.rgb, ref.coverage)["rms"]
    assert rms < fast
    assert v.measured["exact"] and v.measured["error"] <= 2.5
    # the default (cheaper) was measured over E, so selective 2x2 is the verified choice
    assert not tried[budget._knobs(DEFAULT)]["ok"] and fast > 2.5
    assert v.settings == SEL2 and np.array_equal(img, sel_img)
    text = v.explain()
    assert "lod_bias=-0.75, ssaa=1, selective=2: 1.30 RMS, 0.5 ms, within E (chosen)" in text
    assert f"lod_bias=-0.75, ssaa=1, selective=2: {rms:.2f} RMS, within E (chosen)" in text
