"""Selective shading (wgpu_tex.graph.reshade, wgpu_tex.gpu.reshade): the pixels it marks
are where the fast render's error against the float64 truth is, the pixels it does not
mark are the fast render's bit for bit, the result is closer to the truth, every
technique goes through it by its own draw, and with quality fast its passes are absent."""
from __future__ import annotations

import numpy as np
import pytest

from wgpu_tex import make_scene, techniques
from wgpu_tex.api import make_objects
from wgpu_tex.errors import BadInputError
from wgpu_tex.graph import compile_graph
from wgpu_tex.graph.frame import Output, frame_passes
from wgpu_tex.truth.metrics import compare, erode
from wgpu_tex.truth.reference import render_reference

SIZE = 64
ROTATE = (-35.0, 70.0, 20.0)
RESHADE = ["reshade:mark", "reshade:draw", "reshade:composite"]


def _with_truth():
    """The registered techniques that have a float64 truth."""
    return [t.name for t in techniques.registry().values() if t.truth_shade is not None]


def _scene(tech, quality="fast", size=SIZE, **kw):
    return make_scene(make_objects(tech, rotate=ROTATE, **kw), size=size, quality=quality)


def test_fast_has_no_reshade_passes_and_selective_runs_them_after_the_resolve():
    fast = compile_graph(*frame_passes(_scene(_with_truth()[0])))
    assert not [p for p in fast.names if p.startswith("reshade")]
    assert not [p for p in fast.culled if p.startswith("reshade")]
    sel = compile_graph(*frame_passes(_scene(_with_truth()[0], "selective"), Output(marks=True)))
    names = sel.names
    assert [n for n in names if n.startswith("reshade")] == RESHADE
    assert names.index("resolve") < names.index("reshade:draw")
    assert names.index("reshade:composite") < names.index("readback")
    fine = sel.find("reshade-draw")[0].writes[0]
    assert fine.size == (2 * SIZE, 2 * SIZE) and fine.samples == 1      # the resolved samples


def test_the_frame_targets_are_sampled_only_when_selective_shading_reads_them():
    from wgpu_tex.graph.resources import Attachment

    def attachments(plan):
        return {r.name: r for p in plan.order for r in p.reads + p.writes
                if isinstance(r, Attachment)}
    fast = attachments(compile_graph(*frame_passes(_scene(_with_truth()[0]))))
    assert fast and all(a.usage == () for a in fast.values()), fast
    sel = attachments(compile_graph(*frame_passes(_scene(_with_truth()[0], "selective"))))
    assert sel["color"].usage == ("sampled",) and sel["color_msaa"].usage == ("sampled",)
    assert "storage" in sel["reshade_mask"].usage
    assert sel["depth"].usage == ()


def test_quality_setting_and_its_refusals():
    assert _scene(_with_truth()[0]).selective == 0
    assert _scene(_with_truth()[0], "selective").selective == 2
    assert _scene(_with_truth()[0], "selective4").selective == 4
    with pytest.raises(BadInputError, match="quality must be one of"):
        _scene(_with_truth()[0], "best")


@pytest.mark.gpu
@pytest.mark.parametrize("tech", _with_truth())
def test_marks_hold_the_error_unmarked_pixels_unchanged_result_closer(renderer, tech):
    scene = _scene(tech)
    ref = render_reference(scene, None, samples=4)
    fast = renderer.render(scene)
    got = renderer.render_outputs(_scene(tech, "selective"), ("color", "marks"))
    sel, marks = got["color"], got["marks"][..., 0] > 127
    assert 0.0 < marks.mean() < 0.6
    # unmarked pixels: the fast render's, bit for bit
    assert np.array_equal(sel[~marks], fast[~marks])
    # the fast render's error lies in the marked pixels
    inside = erode(ref.coverage >= 1.0, 1)
    sq = ((fast[..., :3].astype(np.float64) - ref.rgb * 255.0) ** 2).mean(-1)
    share = sq[inside & marks].sum() / sq[inside].sum()
    assert share > 0.8, share
    assert sq[inside & marks].mean() > 4 * sq[inside & ~marks].mean()
    # the marked pixels are what uniform 2x2 supersampling makes there (where the
    # geometry does not depend on the pixel size: a compute stage generates it finer)
    if techniques.get(tech).compute is None:
        big = renderer.render(_scene(tech, size=2 * SIZE))
        ssaa = np.round(big.astype(np.float64).reshape(SIZE, 2, SIZE, 2, 4).mean(axis=(1, 3)))
        off = np.abs(sel[marks].astype(np.float64) - ssaa[marks]).max(-1)
        assert np.percentile(off, 99) <= 2 and off.mean() < 0.5, (off.max(), off.mean())
    # and the result is closer to the truth
    e_fast = compare(fast, ref.rgb, ref.coverage)["rms"]
    e_sel = compare(sel, ref.rgb, ref.coverage)["rms"]
    assert e_sel < 0.8 * e_fast, (e_fast, e_sel)
    assert renderer.counters["draws.reshade"] > 0


@pytest.mark.gpu
def test_more_sub_pixel_samples_are_closer_still_and_marks_follow_the_thresholds(renderer):
    tech = _with_truth()[0]
    ref = render_reference(_scene(tech), None, samples=4)
    e = {}
    for q in ("fast", "selective", "selective4"):
        e[q] = compare(renderer.render(_scene(tech, q)), ref.rgb, ref.coverage)["rms"]
    assert e["selective4"] < e["selective"] < e["fast"], e
    loose, strict = _scene(tech, "selective"), _scene(tech, "selective")
    loose.selective_levels = (1e4, 1e4)       # nothing is over these: nothing marked
    strict.selective_levels = (-1.0, -1.0)    # everything is: every pixel re-shaded
    none = renderer.render_outputs(loose, ("color", "marks"))
    every = renderer.render_outputs(strict, ("color", "marks"))
    assert not (none["marks"][..., 0] > 127).any()
    assert np.array_equal(none["color"], renderer.render(_scene(tech)))
    assert (every["marks"][..., 0] > 127).all()


@pytest.mark.gpu
def test_marks_need_selective_shading(renderer):
    with pytest.raises(BadInputError, match="selective shading off"):
        renderer.render_outputs(_scene(_with_truth()[0]), ("color", "marks"))


def test_a_reader_runs_before_a_later_writer_of_what_it_reads():
    """The compiler orders a pass after the writers declared before it (a pass looking at
    the colour before another refines it is no cycle)."""
    from wgpu_tex.graph import Pass

    def p(name, reads=(), writes=()):
        return Pass(name, "draw", tuple(reads), tuple(writes))
    passes = [p("draw", writes=["color"]), p("look", reads=["color"], writes=["mask"]),
              p("refine", reads=["mask", "color"], writes=["color"]),
              p("readback", reads=["color"], writes=["image"])]
    assert compile_graph(passes, ["image"]).names == ["draw", "look", "refine", "readback"]
    # with no writer declared before it, a reader still waits for all of them
    late = [p("read", reads=["tex"], writes=["out"]), p("make", writes=["tex"])]
    assert compile_graph(late, ["out"]).names == ["make", "read"]


@pytest.mark.gpu
def test_command_line_quality(tmp_path, capsys):
    from wgpu_tex.apps import cli
    out = tmp_path / "s.png"
    tech = _with_truth()[0]
    assert cli.main(["render", tech, "--size", "24", "--quality", "selective", "--explain",
                     "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert all(name in text for name in RESHADE) and out.is_file()
    assert cli.main(["render", tech, "--size", "24", "--explain", "-o", str(out)]) == 0
    assert "reshade" not in capsys.readouterr().out
