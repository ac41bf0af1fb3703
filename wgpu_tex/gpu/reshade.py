"""Selective shading on the GPU: the executor's steps for the passes of
``wgpu_tex.graph.reshade``: the marking (a compute pass), the redraw at k times the
size behind a stencil of the marks, the composite.

Owns ``wgsl/reshade.wgsl``'s pipelines and uniforms and the stencil state the redraw
pipelines test. The redraw of an object uses its technique's own pipeline (the renderer's
``pipeline(..., stencil=True)``), its texture and its uniforms as the frame's draw left
them (the same camera: a viewport k times finer sees the same picture at k x k samples
per pixel): nothing here names a technique.
"""
from __future__ import annotations

import numpy as np

from wgpu_tex import techniques
from wgpu_tex.errors import BadInputError
from wgpu_tex.graph.reshade import STENCIL_FORMAT
from wgpu_tex.gpu import uniforms
from wgpu_tex.gpu.executor import _culls, step

SHADER = "reshade.wgsl"
MARKED = 1          # the stencil reference at the marked pixels


def stencil_state(write: bool = False) -> dict:
    """The depth-stencil state of a pass that tests the marks (``write``: the pass that
    writes them, depth untouched)."""
    face = ({"compare": "always", "fail_op": "keep", "depth_fail_op": "keep",
             "pass_op": "replace"} if write else
            {"compare": "equal", "fail_op": "keep", "depth_fail_op": "keep", "pass_op": "keep"})
    return {"format": STENCIL_FORMAT, "depth_write_enabled": not write,
            "depth_compare": "always" if write else "less",
            "stencil_front": face, "stencil_back": face,
            "stencil_read_mask": 0xFF, "stencil_write_mask": 0xFF if write else 0}


def _state(r) -> dict:
    st = getattr(r, "_reshade", None)
    if st is None:
        st = r._reshade = {"pipelines": {}, "mark_buffer": None}
    return st


def _pipeline(r, key, make):
    st = _state(r)
    if key not in st["pipelines"]:
        st["pipelines"][key] = make(r.shader_module(SHADER, with_common=False))
        r.counters["pipelines_created"] += 1
        r.counters["pipelines_created.reshade"] += 1
    return st["pipelines"][key]


def _mark_uniform(r, levels, target, k: int):
    """The Mark block (the marking's, the quads' and the composite's): the image's size,
    the thresholds, the samples per pixel, k."""
    import wgpu
    st = _state(r)
    if st["mark_buffer"] is None:
        st["mark_buffer"] = r.device.create_buffer(
            size=32, usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
    spread, departure = levels
    w, h = target.size
    data = np.array([w, h, 0, 0, spread / 255.0, departure / 255.0, float(target.samples),
                     float(k)], np.float32).tobytes()
    if st.get("mark_data") != data:
        r.device.queue.write_buffer(st["mark_buffer"], 0, data)
        st["mark_data"] = data
    return st["mark_buffer"]


@step("reshade-mark")
def _mark(run, p, index):
    """One thread per pixel: the mark, from the MSAA samples when the frame has them."""
    r = run.r
    target, color = p.reads
    mask = p.writes[0]
    ms = target.samples > 1
    if not ms and color.name in run.external:
        raise BadInputError("selective shading in a window needs msaa 4 (it reads the frame "
                            "before the window shows it)")
    entry = "mark_ms" if ms else "mark_1"
    pipe = _pipeline(r, ("mark", entry), lambda m: r.device.create_compute_pipeline(
        label="reshade mark", layout="auto", compute={"module": m, "entry_point": entry}))
    k = next(q.subject for q in run.plan.find("reshade-composite"))
    group = r.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=[
        {"binding": 0, "resource": {"buffer": _mark_uniform(r, p.subject, target, k)}},
        {"binding": 1 if ms else 2, "resource": run.view_of(target if ms else color)},
        {"binding": 3, "resource": run.view_of(mask)}])
    cp = run.encoder.begin_compute_pass()
    cp.set_pipeline(pipe)
    cp.set_bind_group(0, group)
    w, h = mask.size
    cp.dispatch_workgroups((w + 7) // 8, (h + 7) // 8, 1)
    cp.end()


def _full_screen(r, run, key, fragment, fmt, depth_stencil, entries, samples: int = 1):
    """The pipeline and bind group of a full-screen triangle running ``fragment``."""
    pipe = _pipeline(r, (key, fragment, fmt, samples), lambda m: r.device.create_render_pipeline(
        label=f"reshade {key}", layout="auto",
        vertex={"module": m, "entry_point": "vs_full", "buffers": []},
        primitive={"topology": "triangle-list"}, depth_stencil=depth_stencil,
        multisample={"count": samples},
        fragment={"module": m, "entry_point": fragment,
                  "targets": [{"format": fmt, "write_mask": 0 if key == "stencil" else 0xF}]}))
    group = r.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=[
        {"binding": 0, "resource": {"buffer": _state(r)["mark_buffer"]}}, *entries])
    return pipe, group


@step("reshade-draw")
def _redraw(run, p, index):
    """One render pass at k times the size: a full-screen triangle writes the stencil
    reference in the fine pixels of the marked pixels, then every visible object is
    drawn again (with the frame's MSAA, resolved at the end), the stencil test letting
    only those shade."""
    r = run.r
    k, subjects = p.subject
    samples, stencil = p.writes[:2]
    drawn = p.writes[2] if len(p.writes) > 2 else samples     # multisampled, resolved
    pipe, group = _full_screen(r, run, "stencil", "fs_stencil", samples.format,
                               stencil_state(write=True),
                               [{"binding": 4, "resource": run.view_of(p.reads[0])}],
                               samples=drawn.samples)
    rp = run.encoder.begin_render_pass(
        color_attachments=[{"view": run.view_of(drawn), "clear_value": samples.clear,
                            "resolve_target": run.view_of(samples) if drawn is not samples else None,
                            "load_op": "clear",
                            "store_op": "store" if drawn is samples else "discard"}],
        depth_stencil_attachment={"view": run.view_of(stencil), "depth_clear_value": 1.0,
                                  "depth_load_op": "clear", "depth_store_op": "discard",
                                  "stencil_clear_value": 0, "stencil_load_op": "clear",
                                  "stencil_store_op": "discard"})
    rp.set_stencil_reference(MARKED)
    rp.set_pipeline(pipe)
    rp.set_bind_group(0, group)
    rp.draw(3)
    for d in run.plan.find("draw"):
        if d.subject in subjects:
            _draw_again(run, d, rp, samples.format, drawn.samples)
    rp.end()
    r.counters["passes_encoded"] += 1


def _draw_again(run, d, rp, color_format, samples: int):
    """Draw pass ``d``'s object into the open redraw pass ``rp``: its technique's pipeline
    (stencil-tested, with the frame's samples), texture, uniforms (as the frame's draw wrote them),
    buffers."""
    r, scene = run.r, run.scene
    obj = scene.objects[d.subject]
    tech = techniques.get(obj.technique)
    texture = next(res for res in d.reads if res.name in run.textures)
    constants = tech.constants_for(obj.params)
    if tech.lit:
        constants["LIGHTING"] = 1 if scene.light.enabled else 0
        constants["SHININESS"] = uniforms.shininess_constant(scene.light) if scene.light.enabled else 0
    pipe = r.pipeline(tech, samples, constants, color_format, tech.entry_points_for(obj.params),
                      _culls(run, d), stencil=True)
    st = r.object_state(obj)
    rp.set_pipeline(pipe)
    rp.set_bind_group(0, r.frame_uniforms.bind_group)
    rp.set_bind_group(1, run.textures[texture.name].bind_group)
    rp.set_bind_group(2, st.uniform.bind_group)
    for loc, attr in enumerate(tech.attributes):
        rp.set_vertex_buffer(loc, st.buffers[attr])
    rp.set_index_buffer(st.buffers["index"], "uint32")
    rp.draw_indexed(st.index_count)
    r.counters["draws.reshade"] += 1


@step("reshade-composite")
def _composite(run, p, index):
    """Each marked pixel's k x k block's mean into the colour; the others discarded."""
    r = run.r
    samples, mask, color = p.reads
    pipe, group = _full_screen(r, run, "composite", "fs_composite", color.format, None,
                               [{"binding": 4, "resource": run.view_of(mask)},
                                {"binding": 5, "resource": run.view_of(samples)}])
    rp = run.encoder.begin_render_pass(
        color_attachments=[{"view": run.view_of(color), "load_op": "load", "store_op": "store"}])
    rp.set_pipeline(pipe)
    rp.set_bind_group(0, group)
    rp.draw(3)
    rp.end()
    r.counters["passes_encoded"] += 1
