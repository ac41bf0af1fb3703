"""The passes a frame of a scene could run, as plain data for the render graph.

Each object contributes the pass that makes its geometry (a mesh upload or a compute
stage), the upload of its own texture if it has one, and its draw; the procedural default
textures each have a producer pass, which the graph culls when nothing reads it; MSAA adds
a resolve, offscreen rendering a readback. No wgpu calls.
"""
from __future__ import annotations

from . import techniques
from .defaults import MAKERS
from .graph import Pass
from .scene import Scene


def scene_passes(scene: Scene, readback: bool = True) -> list[Pass]:
    """The passes a frame of ``scene`` could run (before culling)."""
    passes: list[Pass] = []
    for name in MAKERS:
        passes.append(Pass(f"make:{name}", "upload", writes=(f"default:{name}",),
                           params={"resource": name}))
    target = "color_msaa" if scene.msaa > 1 else "color"
    first = True
    for i, obj in enumerate(scene.objects):
        tech = techniques.get(obj.technique)
        tex_res = f"texture:{i}" if obj.texture is not None else f"default:{tech.default_texture}"
        if obj.texture is not None:
            passes.append(Pass(f"upload:texture:{i}", "upload", writes=(tex_res,),
                               technique=tech.name, needed=obj.visible, params={"object": i}))
        geo = f"geometry:{i}"
        if tech.compute is not None:
            passes.append(Pass(f"generate:{i}:{tech.name}", "compute", writes=(geo,),
                               technique=tech.name, needed=obj.visible, params={"object": i}))
        else:
            passes.append(Pass(f"upload:mesh:{i}", "upload", writes=(geo,),
                               technique=tech.name, needed=obj.visible, params={"object": i}))
        reads = (geo, tex_res) + (() if first or not obj.visible else (target,))
        passes.append(Pass(f"draw:{i}:{tech.name}", "draw", reads=reads, writes=(target,),
                           technique=tech.name, needed=obj.visible, params={"object": i}))
        if obj.visible:
            first = False
    if first:  # nothing visible: a clear pass still produces the image
        passes.append(Pass("clear", "draw", writes=(target,)))
    if scene.msaa > 1:
        passes.append(Pass("resolve", "resolve", reads=("color_msaa",), writes=("color",)))
    if readback:
        passes.append(Pass("readback", "readback", reads=("color",), writes=("image",)))
    return passes
