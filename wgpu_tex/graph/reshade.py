"""Selective shading's passes, as plain data for the render graph.

After a frame's draws (and its MSAA resolve) three passes shade the pixels the frame
under-sampled again, k x k times each, and put the average in their place:

- ``reshade:mark`` (kind "reshade-mark", a compute pass, a thread per pixel) marks a
  pixel where its MSAA samples disagree (an outline, a crease, several triangles in the
  pixel) or where its colour departs from its neighbours' mean (fast-varying shading: a
  reflection, a highlight, fine texture), each by more than a threshold in 8-bit levels,
  in ``reshade_mask`` (readable back: the renderer's output "marks", which counts them);
- ``reshade:draw`` ("reshade-draw") is one render pass at k times the image's size,
  with the frame's MSAA (resolved into ``reshade_samples``): a full-screen triangle
  writes the stencil reference in the k x k fine pixels of every marked pixel, then
  every visible object is drawn again, the stencil test passing only there. Only the
  marked pixels shade; there they are what uniform k x k supersampling makes (the same
  samples, the finer grid's derivatives, so texture footprints);
- ``reshade:composite`` ("reshade-composite") writes each marked pixel's k x k block's
  mean into the colour (a full-screen triangle; the others discarded, so they keep the
  frame's values bit for bit).

Each object is drawn with its own technique's pipeline, through the same hooks as its
first draw: no technique is named here. ``Scene.selective`` is k (0: off, and none of
these passes exist); ``Scene.selective_levels`` the two thresholds.
"""
from __future__ import annotations

from wgpu_tex.graph.compile import Pass
from wgpu_tex.graph.resources import Attachment

MASK_FORMAT = "rgba8unorm"           # r: 1 where marked (a storage texture; readable back)
STENCIL_FORMAT = "depth24plus-stencil8"


def frame_usage(scene) -> tuple:
    """The extra usage of the frame's colour targets: sampled when selective shading's
    mark pass will read them, none otherwise."""
    return ("sampled",) if int(getattr(scene, "selective", 0) or 0) else ()


def reshade_passes(scene, target, color, draws) -> list[Pass]:
    """The selective-shading passes of a frame whose ``draws`` render into ``target``
    (``color`` once resolved); none when ``scene.selective`` is 0 or nothing is drawn."""
    k = int(getattr(scene, "selective", 0) or 0)
    if k == 0 or not draws:
        return []
    size = color.size
    fine = (size[0] * k, size[1] * k)
    mask = Attachment("reshade_mask", MASK_FORMAT, size, usage=("sampled", "storage"))
    ms = target.samples          # the redraw multisamples as the frame does
    stencil = Attachment("reshade_stencil", STENCIL_FORMAT, fine, ms)
    samples = Attachment("reshade_samples", color.format, fine, clear=color.clear,
                         usage=("sampled",))
    drawn = Attachment("reshade_samples_msaa", color.format, fine, ms, color.clear) if ms > 1 else samples
    levels = tuple(float(v) for v in scene.selective_levels)
    inputs = tuple(dict.fromkeys(r for d in draws for r in d.reads
                                 if not isinstance(r, Attachment)))
    return [
        Pass("reshade:mark", "reshade-mark", reads=(target, color), writes=(mask,),
             subject=levels),
        Pass("reshade:draw", "reshade-draw", reads=(mask,) + inputs,
             writes=(samples, stencil) + ((drawn,) if drawn is not samples else ()),
             subject=(k, tuple(d.subject for d in draws))),
        Pass("reshade:composite", "reshade-composite", reads=(samples, mask, color),
             writes=(color,), subject=k),
    ]
