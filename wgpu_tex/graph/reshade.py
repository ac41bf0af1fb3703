"""Selective shading's passes, as plain data for the render graph.

After a frame's draws (and its MSAA resolve) four passes shade the pixels the frame
under-sampled again, at k x k sub-pixel positions, and put the average in their place:

- ``reshade:mark`` (kind "reshade-mark", a compute pass over the image) marks a pixel
  where its MSAA samples disagree (an outline, a crease, several triangles in the pixel)
  or where its colour departs from its neighbours' mean (fast-varying shading: a
  reflection, a highlight, fine texture), each by more than a threshold in 8-bit levels;
- ``reshade:stencil`` ("reshade-stencil") writes the marks into a stencil k times the
  image's size (each marked pixel a k x k block);
- ``reshade:draw`` ("reshade-draw") draws every visible object again, single-sample, into
  ``reshade_samples`` at k times the size (k x k shading samples per pixel, their
  derivatives, so their texture footprints, those of the finer grid, as uniform k x k
  supersampling has them), the stencil test passing only at marked pixels: only those
  shade, so the cost grows with the marked pixels;
- ``reshade:composite`` ("reshade-composite") writes each marked pixel's k x k block's
  mean into the colour; the others keep the frame's values, bit for bit.

Each object is drawn with its own technique's pipeline, through the same hooks as its
first draw: no technique is named here. ``Scene.selective`` is k (0: off, and none of
these passes exist); ``Scene.selective_levels`` the two thresholds.
"""
from __future__ import annotations

from wgpu_tex.graph.compile import Pass
from wgpu_tex.graph.resources import Attachment

MASK_FORMAT = "rgba8unorm"           # r: 1 where marked (a storage texture; readable back)
STENCIL_FORMAT = "depth24plus-stencil8"


def reshade_passes(scene, target, color, draws) -> list[Pass]:
    """The selective-shading passes of a frame whose ``draws`` render into ``target``
    (``color`` once resolved); none when ``scene.selective`` is 0 or nothing is drawn."""
    k = int(getattr(scene, "selective", 0) or 0)
    if k == 0 or not draws:
        return []
    size = color.size
    fine = (size[0] * k, size[1] * k)
    mask = Attachment("reshade_mask", MASK_FORMAT, size)
    stencil = Attachment("reshade_stencil", STENCIL_FORMAT, fine)
    samples = Attachment("reshade_samples", color.format, fine, clear=color.clear)
    levels = tuple(float(v) for v in scene.selective_levels)
    inputs = tuple(dict.fromkeys(r for d in draws for r in d.reads
                                 if not isinstance(r, Attachment)))
    return [
        Pass("reshade:mark", "reshade-mark", reads=(target, color), writes=(mask,),
             subject=levels),
        Pass("reshade:stencil", "reshade-stencil", reads=(mask,), writes=(stencil,), subject=k),
        Pass("reshade:draw", "reshade-draw", reads=(stencil,) + inputs, writes=(samples,),
             subject=(k, tuple(d.subject for d in draws))),
        Pass("reshade:composite", "reshade-composite", reads=(samples, mask, color),
             writes=(color,), subject=k),
    ]
