"""The passes one frame of a scene could run, as plain data for the render graph.

Every registered technique's default texture has a producer pass (the graph culls those
nothing reads; it makes the whole texture); each object contributes the passes making its own
texture if it has one (its upload, or the compute pass generating it, and the mip-chain
pass when its levels are made on the GPU), the
pass that makes its geometry (a mesh upload, or its technique's compute stage), and its
draw into the colour and depth attachments; a frame-uniforms pass writes the camera and
light the draws read; an empty scene gets a clear; MSAA adds a resolve, offscreen
rendering a readback; selective shading (``Scene.selective``) adds
``wgpu_tex.graph.reshade``'s passes after the resolve. Asked-for outputs add their passes:
the aux draws (depth, normals), the coverage, and the id draws (each visible object's id
into its own uint attachment and depth, read back). Which pass does what GPU work is
``wgpu_tex.gpu.executor``'s; no technique is named here.
"""
from __future__ import annotations

from dataclasses import dataclass

from wgpu_tex import techniques
from wgpu_tex.graph.compile import Pass
from wgpu_tex.graph.reshade import MASK_FORMAT, frame_usage, reshade_passes
from wgpu_tex.graph.resources import (Attachment, FrameUniforms, Geometry, HostImage,
                                      SampledTexture)

DEPTH_FORMAT = "depth32float"


AUX_FORMAT = "rgba32float"   # the aux pass: camera-space normal (xyz), camera-aligned z (w)
IDS_FORMAT = "rgba16uint"    # the ids pass: the object's id (r; 0 background), 16 bits
MAX_IDS = 65535              # ids fit 16 bits: scene objects 1..MAX_IDS


@dataclass(frozen=True)
class Output:
    """What a frame produces. ``readback``: offscreen (images come back to the host) or
    not (a window: the colour attachment is the window's texture). Offscreen, each of
    ``color``, ``coverage`` (alpha: the fraction of each pixel the objects cover),
    ``depth`` (linear eye-space depth) and ``normal`` (camera-space unit normals) is made
    only when asked for; the graph culls the passes no requested output needs."""

    color_format: str = "rgba8unorm"
    readback: bool = True
    color: bool = True
    coverage: bool = False
    depth: bool = False
    normal: bool = False
    ids: bool = False        # per pixel, which object it shows: i + 1 for object i, 0 none
    marks: bool = False      # selective shading's marked pixels (wgpu_tex.graph.reshade)


def _texture_passes(name: str, label: str, dim: str, verb: str, kind: str, subject,
                    needed: bool, mips: bool) -> list[Pass]:
    """The passes making sampled texture ``name``: "VERB:LABEL" writing its level 0
    (``kind``), and with ``mips`` "mips:LABEL" making its other levels from it."""
    final = SampledTexture(name, dim)
    if not mips:
        return [Pass(f"{verb}:{label}", kind, writes=(final,), needed=needed, subject=subject)]
    base = SampledTexture(f"{name}:level0", dim)
    return [Pass(f"{verb}:{label}", kind, writes=(base,), needed=needed, subject=subject),
            Pass(f"mips:{label}", "mip-chain", reads=(base,), writes=(final,), needed=needed,
                 subject=subject)]


def frame_passes(scene, output: Output = Output()) -> tuple[list[Pass], tuple]:
    """The passes of a frame of ``scene`` (before culling), and the requested outputs."""
    tile = getattr(scene, "tile", None)     # a tile's target: the tile's size
    size = tuple(int(s) for s in (scene.size if tile is None else tile[2:]))
    passes: list[Pass] = []
    for name, slot in techniques.default_textures().items():
        passes += _texture_passes(f"default:{name}", name, slot.dimension, "make",
                                  "make-texture", name, True, mips=False)
    frame = FrameUniforms()
    passes.append(Pass("frame-uniforms", "frame-uniforms", writes=(frame,)))
    clear = (*scene.background, 0.0 if output.coverage else 1.0)
    sampled = frame_usage(scene)     # selective shading reads the frame's colour
    color = Attachment("color", output.color_format, size, clear=clear, usage=sampled)
    target = (Attachment("color_msaa", output.color_format, size, scene.msaa, clear, sampled)
              if scene.msaa > 1 else color)
    depth = Attachment("depth", DEPTH_FORMAT, size, scene.msaa)
    aux = Attachment("aux", AUX_FORMAT, size)
    aux_depth = Attachment("aux_depth", DEPTH_FORMAT, size)
    draws, aux_draws = [], []
    for i, obj in enumerate(scene.objects):
        tech = techniques.get(obj.technique)
        dim = tech.texture.dimension
        if obj.texture is not None:
            tex = SampledTexture(f"texture:{i}", dim)
            made = obj.texture.generator() is not None
            passes += _texture_passes(tex.name, tex.name, dim, "generate" if made else "upload",
                                      "generate-texture" if made else "upload-texture", i,
                                      obj.visible, mips=made or obj.texture.gpu_mips())
        else:
            tex = SampledTexture(f"default:{tech.texture.default}", dim)
        geo = Geometry(f"geometry:{i}", tech.attributes)
        if tech.compute is not None:
            passes.append(Pass(f"generate:{i}:{tech.name}", "compute", writes=(geo,),
                               needed=obj.visible, subject=i))
        else:
            passes.append(Pass(f"upload:mesh:{i}", "upload-mesh", writes=(geo,),
                               needed=obj.visible, subject=i))
        later = bool(draws) and obj.visible
        draws.append(Pass(f"draw:{i}:{tech.name}", "draw",
                          reads=(geo, tex, frame) + ((target, depth) if later else ()),
                          writes=(target, depth), needed=obj.visible, subject=i))
        aux_draws.append(Pass(f"aux:{i}:{tech.name}", "draw-aux",
                              reads=(geo, frame) + ((aux, aux_depth) if later else ()),
                              writes=(aux, aux_depth), needed=obj.visible, subject=i))
        if not obj.visible:
            draws.pop(), aux_draws.pop()
            passes += [Pass(f"draw:{i}:{tech.name}", "draw", needed=False, subject=i)]
    # every producer is declared before the first draw, so the draws run back to back
    # (the executor records them into one render pass)
    passes += draws or [Pass("clear", "clear", writes=(target, depth))]
    if scene.msaa > 1:
        passes.append(Pass("resolve", "resolve", reads=(target,), writes=(color,)))
    reshade = reshade_passes(scene, target, color, draws)
    passes += reshade
    if not output.readback:
        return passes, (color,)
    wanted = []
    image = HostImage("image", output.color_format, size)
    passes.append(Pass("readback", "readback", reads=(color,), writes=(image,)))
    if output.color:
        wanted.append(image)
    if output.coverage:
        coverage = HostImage("coverage", "r32float", size)
        passes.append(Pass("coverage", "coverage", reads=(image,), writes=(coverage,)))
        wanted.append(coverage)
    if output.marks and reshade:
        marks = HostImage("reshade_marks", MASK_FORMAT, size)
        passes.append(Pass("readback:marks", "readback", reads=(reshade[0].writes[0],),
                           writes=(marks,)))
        wanted.append(marks)
    if output.depth or output.normal:
        passes += aux_draws or [Pass("clear-aux", "clear", writes=(aux, aux_depth))]
        aux_image = HostImage("aux_readback", AUX_FORMAT, size)
        passes.append(Pass("readback:aux", "readback", reads=(aux,), writes=(aux_image,)))
        for name, kind, fmt, on in (("linear_depth", "linear-depth", "r32float", output.depth),
                                    ("normals", "normals", "rgb32float", output.normal)):
            if on:
                res = HostImage(name, fmt, size)
                passes.append(Pass(name, kind, reads=(aux_image,), writes=(res,)))
                wanted.append(res)
    if output.ids:
        passes += _id_passes(scene, size, frame)
        wanted.append(HostImage("object_ids", "r16uint", size))
    return passes, tuple(wanted)


def _id_passes(scene, size, frame) -> list[Pass]:
    """The object-id output: each visible object drawn into its own uint attachment with
    its id (the engine's ids shader; an own depth), read back, its first channel kept."""
    from wgpu_tex.errors import BadInputError
    if len(scene.objects) > MAX_IDS:
        raise BadInputError(f"object ids are 16-bit: a scene of {len(scene.objects)} objects "
                            f"has more than {MAX_IDS}")
    ids = Attachment("ids", IDS_FORMAT, size)
    ids_depth = Attachment("ids_depth", DEPTH_FORMAT, size)
    passes, drawn = [], False
    for i, obj in enumerate(scene.objects):
        if not obj.visible:
            continue
        geo = Geometry(f"geometry:{i}", techniques.get(obj.technique).attributes)
        passes.append(Pass(f"ids:{i}:{obj.technique}", "draw-ids",
                           reads=(geo, frame) + ((ids, ids_depth) if drawn else ()),
                           writes=(ids, ids_depth), subject=i))
        drawn = True
    if not drawn:
        passes.append(Pass("clear-ids", "clear", writes=(ids, ids_depth)))
    raw = HostImage("ids_readback", IDS_FORMAT, size)
    passes.append(Pass("readback:ids", "readback", reads=(ids,), writes=(raw,)))
    passes.append(Pass("object_ids", "object-ids", reads=(raw,),
                       writes=(HostImage("object_ids", "r16uint", size),)))
    return passes
