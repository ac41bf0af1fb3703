"""The passes one frame of a scene could run, as plain data for the render graph.

Every registered technique's default texture has a producer pass (the graph culls those
nothing reads); each object contributes the upload of its own texture if it has one, the
pass that makes its geometry (a mesh upload, or its technique's compute stage), and its
draw into the colour and depth attachments; a frame-uniforms pass writes the camera and
light the draws read; an empty scene gets a clear; MSAA adds a resolve, offscreen
rendering a readback. Which pass does what GPU work is ``wgpu_tex.gpu.executor``'s; no
technique is named here.
"""
from __future__ import annotations

from dataclasses import dataclass

from wgpu_tex import techniques
from wgpu_tex.graph.compile import Pass
from wgpu_tex.graph.resources import (Attachment, FrameUniforms, Geometry, HostImage,
                                      SampledTexture)

DEPTH_FORMAT = "depth32float"


@dataclass(frozen=True)
class Output:
    """What a frame produces: ``readback`` (offscreen: the image comes back to the host)
    or not (a window: the colour attachment is the window's texture)."""

    color_format: str = "rgba8unorm"
    readback: bool = True


def frame_passes(scene, output: Output = Output()) -> tuple[list[Pass], tuple]:
    """The passes of a frame of ``scene`` (before culling), and the requested outputs."""
    size = tuple(int(s) for s in scene.size)
    passes: list[Pass] = []
    for name, slot in techniques.default_textures().items():
        passes.append(Pass(f"make:{name}", "make-texture",
                           writes=(SampledTexture(f"default:{name}", slot.dimension),),
                           subject=name))
    frame = FrameUniforms()
    passes.append(Pass("frame-uniforms", "frame-uniforms", writes=(frame,)))
    color = Attachment("color", output.color_format, size)
    target = (Attachment("color_msaa", output.color_format, size, scene.msaa)
              if scene.msaa > 1 else color)
    depth = Attachment("depth", DEPTH_FORMAT, size, scene.msaa)
    draws = []
    first = True
    for i, obj in enumerate(scene.objects):
        tech = techniques.get(obj.technique)
        dim = tech.texture.dimension
        if obj.texture is not None:
            tex = SampledTexture(f"texture:{i}", dim)
            passes.append(Pass(f"upload:texture:{i}", "upload-texture", writes=(tex,),
                               needed=obj.visible, subject=i))
        else:
            tex = SampledTexture(f"default:{tech.texture.default}", dim)
        geo = Geometry(f"geometry:{i}", tech.attributes)
        if tech.compute is not None:
            passes.append(Pass(f"generate:{i}:{tech.name}", "compute", writes=(geo,),
                               needed=obj.visible, subject=i))
        else:
            passes.append(Pass(f"upload:mesh:{i}", "upload-mesh", writes=(geo,),
                               needed=obj.visible, subject=i))
        reads = (geo, tex, frame) + (() if first or not obj.visible else (target, depth))
        draws.append(Pass(f"draw:{i}:{tech.name}", "draw", reads=reads,
                          writes=(target, depth), needed=obj.visible, subject=i))
        if obj.visible:
            first = False
    # every producer is declared before the first draw, so the draws run back to back
    # (the executor records them into one render pass)
    passes += draws
    if first:  # nothing visible: a clear pass still produces the image
        passes.append(Pass("clear", "clear", writes=(target, depth)))
    if scene.msaa > 1:
        passes.append(Pass("resolve", "resolve", reads=(target,), writes=(color,)))
    if not output.readback:
        return passes, (color,)
    image = HostImage("image", output.color_format, size)
    passes.append(Pass("readback", "readback", reads=(color,), writes=(image,)))
    return passes, (image,)
