"""The WebGPU descriptors of the render state, as plain data (no wgpu calls).

One place says what the draws' pipelines, bind-group layouts and texture parameters
are: the renderer (``wgpu_tex.gpu.renderer``) turns these dicts into wgpu objects, and
the web export (``wgpu_tex.gpu.webplan``) writes the same dicts into the page, so the
browser builds the very pipelines the offscreen render uses. Keys are wgpu-py's
(snake_case); a shader module is named by its file (``"module": "NAME.wgsl"``) and a
layout by its key in :data:`PIPELINE_LAYOUTS`. Nothing here names a technique: it reads
the technique's declared fields (shader, attributes, texture dimension).
"""
from __future__ import annotations

import numpy as np

from wgpu_tex.graph.frame import DEPTH_FORMAT
from wgpu_tex.techniques import ATTRIBUTE_FORMATS

VERTEX, FRAGMENT, COMPUTE = 1, 2, 4      # WebGPU's GPUShaderStage bits

_UNIFORM = {"type": "uniform"}
BIND_GROUP_LAYOUTS = {
    "frame": [{"binding": 0, "visibility": VERTEX | FRAGMENT, "buffer": _UNIFORM}],
    "object": [{"binding": 0, "visibility": VERTEX | FRAGMENT, "buffer": _UNIFORM}],
    "empty": [],
    **{f"texture_{dim}": [
        {"binding": 0, "visibility": VERTEX | FRAGMENT, "buffer": _UNIFORM},
        {"binding": 1, "visibility": FRAGMENT,
         "texture": {"sample_type": "float", "view_dimension": dim}},
        {"binding": 2, "visibility": FRAGMENT, "sampler": {"type": "filtering"}}]
       for dim in ("2d", "3d")},
}
# pipeline layout key -> its bind group layouts (groups 0, 1, 2)
PIPELINE_LAYOUTS = {"2d": ("frame", "texture_2d", "object"),
                    "3d": ("frame", "texture_3d", "object"),
                    "aux": ("frame", "empty", "object")}


def vertex_buffers(attributes) -> list[dict]:
    """One vertex buffer per attribute, in location order."""
    return [{"array_stride": ATTRIBUTE_FORMATS[a][1], "step_mode": "vertex",
             "attributes": [{"format": ATTRIBUTE_FORMATS[a][0], "offset": 0,
                             "shader_location": loc}]}
            for loc, a in enumerate(attributes)]


def render_pipeline(shader: str, layout: str, attributes, msaa: int, constants: dict,
                    color_format: str, entry_points, cull_back_faces: bool,
                    label: str) -> dict:
    """A draw's render pipeline: ``shader``'s ``entry_points`` with these override
    ``constants``, the vertex buffers of ``attributes``, triangle lists wound
    counter-clockwise (back faces culled or not), depth test less with writes, ``msaa``
    samples, one colour target of ``color_format``."""
    vertex = {"module": shader, "entry_point": entry_points[0],
              "buffers": vertex_buffers(attributes)}
    fragment = {"module": shader, "entry_point": entry_points[1],
                "targets": [{"format": color_format}]}
    if constants:
        vertex["constants"] = dict(constants)
        fragment["constants"] = dict(constants)
    return {"label": label, "layout": layout, "vertex": vertex,
            "primitive": {"topology": "triangle-list", "front_face": "ccw",
                          "cull_mode": "back" if cull_back_faces else "none"},
            "depth_stencil": {"format": DEPTH_FORMAT, "depth_write_enabled": True,
                              "depth_compare": "less"},
            "multisample": {"count": int(msaa)},
            "fragment": fragment}


def draw_pipeline(tech, msaa: int, constants: dict, color_format: str, entry_points,
                  cull_back_faces: bool) -> dict:
    """:func:`render_pipeline` of technique ``tech`` (its shader, attributes and texture
    dimension)."""
    return render_pipeline(tech.shader, tech.texture.dimension, tech.attributes, msaa,
                           constants, color_format, entry_points, cull_back_faces,
                           f"{tech.name} pipeline")


def draw_constants(tech, params: dict, light) -> dict:
    """The override constants of an object's draw: its technique's for ``params``, and
    for a lit technique LIGHTING and SHININESS from the scene's ``light``."""
    from wgpu_tex.gpu.uniforms import shininess_constant
    constants = tech.constants_for(params)
    if tech.lit:   # unlit scenes get a pipeline with the lighting compiled out
        constants["LIGHTING"] = 1 if light.enabled else 0
        constants["SHININESS"] = shininess_constant(light) if light.enabled else 0
    return constants


def texture_params(tex) -> np.ndarray:
    """common.wgsl's TexParams of ``tex``: its coordinate scale and offset (8 floats)."""
    scale, offset = tex.coord_transform()
    params = np.zeros(8, np.float32)
    params[:3], params[4:7] = scale, offset
    return params
