"""A frame's compiled plan as a document a browser replays: the web export's data.

:func:`web_plan` compiles the frame of a scene exactly as ``render()`` would, then walks
its passes and writes, per pass, the plain WebGPU descriptors and data the pass needs:
textures with every mip level as the GPU made them (read back from this renderer), the
samplers and texture parameters, the mesh buffers, the compute stage of generated
geometry (its shader, uniform, output sizes and dispatch: the browser runs it), the
draws' render pipelines (``wgpu_tex.gpu.descriptors``, the very dicts the renderer
builds its pipelines from) and the uniform bytes with the layout of their fields, the
attachments, the resolve and the readback. Binary data goes into one blob (offsets,
4-byte aligned; zlib-compressed in the page); the document is JSON with WebGPU's
camelCase keys. Nothing here names a technique: the techniques' declared fields say what
to write.
"""
from __future__ import annotations

import base64
import re
import zlib

import numpy as np

from wgpu_tex import techniques
from wgpu_tex.errors import BadInputError
from wgpu_tex.gpu import descriptors, texgen, uniforms
from wgpu_tex.gpu.shaders import shader_source
from wgpu_tex.graph.frame import Output
from wgpu_tex.graph.resources import Attachment, SampledTexture
from wgpu_tex.scene import geometry
from wgpu_tex.scene.view import frame_view

FORMAT, VERSION = "wgpu-tex-web-plan", 1
DEFAULT_MAX_BYTES = 64 * 2 ** 20      # embedded data a page takes by default


class Blob:
    """The binary data of a plan, appended piece by piece (each 4-byte aligned), with a
    limit on the total."""

    def __init__(self, max_bytes: int):
        self.parts: list[bytes] = []
        self.size = 0
        self.over: str | None = None     # what first crossed the limit
        self.max_bytes = int(max_bytes)

    def add(self, data, what: str) -> dict:
        """Append ``data`` (bytes or an array); past the limit only its size is counted
        (:meth:`check` then refuses the page, naming the whole size)."""
        raw = np.ascontiguousarray(data).tobytes() if not isinstance(data, bytes) else data
        ref = {"offset": self.size, "length": len(raw)}
        pad = (-len(raw)) % 4
        if self.size + len(raw) > self.max_bytes:
            self.over = self.over or what
        if not self.over:
            self.parts.append(raw + b"\0" * pad)
        self.size += len(raw) + pad
        return ref

    def check(self) -> None:
        if self.over:
            raise BadInputError(
                f"the page would embed {self.size / 2 ** 20:.1f} MiB of data ({self.over} "
                f"crosses the limit), over its limit of {self.max_bytes / 2 ** 20:g} MiB: use "
                "a smaller model or texture, or raise the limit (--max-page-mb, max_mb=)")

    def base64(self) -> str:
        """The blob zlib-compressed (the page inflates it with DecompressionStream
        "deflate", which every browser with WebGPU has), in base64."""
        return base64.b64encode(zlib.compress(b"".join(self.parts), 6)).decode("ascii")


def camel(value, keep=("constants",)):
    """``value`` with its dict keys in WebGPU's camelCase (wgpu-py's are snake_case);
    the contents of ``keep`` keys (override names) are left as they are."""
    if isinstance(value, dict):
        return {_camel_key(k): (v if k in keep else camel(v, keep)) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [camel(v, keep) for v in value]
    return value


def _camel_key(key: str) -> str:
    return re.sub(r"_([a-z0-9])", lambda m: m.group(1).upper(), key)


def _fields(layout) -> list[dict]:
    return [{"name": n, "offset": o, "type": t} for n, o, t in layout]


class _Writer:
    def __init__(self, renderer, scene, view, blob: Blob):
        self.r, self.scene, self.view, self.blob = renderer, scene, view, blob
        self.doc = {"format": FORMAT, "version": VERSION, "shaders": {}, "textures": {},
                    "geometries": {}, "attachments": {}, "passes": []}

    def shader(self, name: str, with_common: bool = True) -> str:
        key = f"{name}{'' if with_common else ':alone'}"
        if key not in self.doc["shaders"]:
            self.doc["shaders"][key] = shader_source(name, with_common)[0]
        return key

    def texture(self, name: str, tex) -> None:
        st = self.r.texture_state(tex)
        w, h, d = (tuple(st.size) + (1, 1))[:3]
        levels = []
        for k, size in enumerate(texgen.level_sizes((w, h, d), st.levels)):
            texels = self.r.read_texture(tex, k)
            levels.append({"size": list(size),
                           "data": self.blob.add(texels, f"texture {tex.label!r} level {k}")})
        self.doc["textures"][name] = {
            "label": tex.label, "dimension": tex.dimension, "format": "rgba8unorm",
            "size": [w, h, d], "levels": levels,
            "sampler": camel(tex.sampler_descriptor()),
            "params": self.blob.add(descriptors.texture_params(tex), "texture parameters")}

    def mesh(self, name: str, obj, index: int) -> None:
        prep = geometry.prepared(obj.mesh)
        arrays = {"position": prep.positions_rel, "normal": prep.normals,
                  "uv": prep.uvs, "color": prep.colors}
        wanted = techniques.get(obj.technique).attributes    # what its draw binds
        buffers = {a: {"data": self.blob.add(np.asarray(v, np.float32), f"object {index}'s {a}s"),
                       "usage": ["vertex"]}
                   for a, v in arrays.items() if v is not None and a in wanted}
        tris = np.asarray(prep.triangles, np.uint32)
        buffers["index"] = {"data": self.blob.add(tris, f"object {index}'s triangles"),
                            "usage": ["index"]}
        self.doc["geometries"][name] = {"buffers": buffers, "indexCount": int(tris.size)}

    def compute(self, name: str, obj, index: int) -> None:
        stage = techniques.get(obj.technique).compute
        dispatch = stage.plan(obj.params, self.r.device.limits,
                              self.view.objects[index].pixels_per_unit)
        self.doc["geometries"][name] = {
            "compute": {"shader": self.shader(stage.shader, with_common=False),
                        "entryPoint": stage.entry_point,
                        "uniform": self.blob.add(np.asarray(dispatch.uniform),
                                                 f"object {index}'s compute parameters"),
                        "outputs": [{"name": o, "size": int(dispatch.buffer_bytes[o]),
                                     "usage": ["index" if o == "index" else "vertex",
                                               "storage"]} for o in stage.outputs],
                        "workgroups": [int(g) for g in dispatch.workgroups]},
            "indexCount": int(dispatch.index_count)}
        return dispatch

    def attachment(self, res) -> str:
        if isinstance(res, Attachment):
            self.doc["attachments"][res.name] = {
                "format": res.format, "size": list(res.size), "samples": int(res.samples),
                "clear": [float(c) for c in res.clear]}
        return res.name


def web_plan(renderer, scene, max_bytes: int = DEFAULT_MAX_BYTES) -> tuple[dict, Blob]:
    """The document and the blob of one frame of ``scene`` (colour, read back), as
    ``renderer.render(scene)`` draws it."""
    view = frame_view(scene)
    plan = renderer.plan(scene, Output("rgba8unorm"))
    renderer.last_plan, renderer.last_view = plan, view
    wr = _Writer(renderer, scene, view, Blob(max_bytes))
    geometries = {}     # object index -> ("mesh", None) or ("compute", its dispatch)
    for p in plan.order:
        entry = {"name": p.name, "kind": p.kind,
                 "reads": [wr.attachment(r) for r in p.reads],
                 "writes": [wr.attachment(w) for w in p.writes]}
        obj = scene.objects[p.subject] if isinstance(p.subject, int) else None
        if p.kind == "make-texture":
            wr.texture(p.writes[0].name, techniques.default_texture(p.subject))
        elif p.kind in ("upload-texture", "generate-texture"):
            wr.texture(p.writes[0].name, obj.texture)
        elif p.kind == "upload-mesh":
            wr.mesh(p.writes[0].name, obj, p.subject)
            geometries[p.subject] = ("mesh", None)
        elif p.kind == "compute":
            geometries[p.subject] = ("compute", wr.compute(p.writes[0].name, obj, p.subject))
        elif p.kind == "frame-uniforms":
            entry["uniform"] = {"data": wr.blob.add(uniforms.frame_bytes(
                view.gpu_camera, scene.light), "frame uniforms"), "layout": p.writes[0].name}
        elif p.kind == "draw":
            entry.update(_draw(wr, p, obj, geometries))
        elif p.kind not in ("mip-chain", "clear", "resolve", "readback"):
            raise BadInputError(f"pass {p.name!r} ({p.kind}) has no web export")
        wr.doc["passes"].append(entry)
    wr.doc.update({
        "size": [int(s) for s in scene.size], "msaa": int(scene.msaa),
        "layouts": {"frame": _fields(uniforms.FRAME_FIELDS),
                    "object": _fields(uniforms.OBJECT_FIELDS)},
        "bindGroupLayouts": {k: camel(v) for k, v in descriptors.BIND_GROUP_LAYOUTS.items()},
        "pipelineLayouts": {k: list(v) for k, v in descriptors.PIPELINE_LAYOUTS.items()},
        "camera": _camera(view.gpu_camera),
        "light": {"direction": [float(v) for v in scene.light.unit_direction()]},
        "outputs": [getattr(o, "name", o) for o in plan.outputs],
        "blob": {"encoding": "deflate", "bytes": wr.blob.size}})
    wr.blob.check()
    return wr.doc, wr.blob


def _camera(cam) -> dict:
    """The GPU camera as the page rebuilds it when zoomed by z: ``Camera.distance`` and
    ``Camera.proj`` of the camera with its zoom times z. ``distance``: "fixed" (an eye
    distance given: ``distance`` / z), "ortho" (``distance``), "fit" (max(``fit`` / z,
    1.001 ``radius``)); near and far enclose the radius about the centre."""
    if cam.eye_distance is not None:
        rule, fit = "fixed", None
    elif cam.projection == "ortho":
        rule, fit = "ortho", None
    else:
        rule = "fit"
        fit = float(cam.frame_radius * cam.margin / np.sin(np.radians(cam.fovy) / 2.0)
                    / cam.zoom)
    return {"projection": cam.projection, "fovy": float(cam.fovy), "aspect": float(cam.aspect),
            "radius": float(cam.radius), "distance": float(cam.distance), "rule": rule,
            "fit": fit, "halfHeight": float(cam.frame_radius * cam.margin / cam.zoom)}


def _draw(wr, p, obj, geometries) -> dict:
    """A draw's pipeline, bindings and Object uniform (with what repacking it takes)."""
    r, scene, view = wr.r, wr.scene, wr.view
    tech = techniques.get(obj.technique)
    ov = view.objects[p.subject]
    constants = descriptors.draw_constants(tech, obj.params, scene.light)
    color = p.writes[0]
    desc = descriptors.draw_pipeline(tech, color.samples, constants, color.format,
                                     tech.entry_points_for(obj.params),
                                     r.cull_back_faces and ov.cull_back_faces)
    desc["vertex"]["module"] = desc["fragment"]["module"] = wr.shader(tech.shader)
    kind, dispatch = geometries[p.subject]
    if kind == "mesh":
        prep = geometry.prepared(obj.mesh)
        unit_box = np.array([*prep.box_offset, prep.box_scale], np.float32)
        box = (prep.lo, prep.hi)
    else:
        unit_box, box = np.array([0, 0, 0, 1], np.float32), None
    data = uniforms.object_bytes(obj, tech, unit_box, view.gpu_camera, scene.light,
                                 (ov.rotation, ov.offset, ov.scale), box, dispatch)
    texture = next(res.name for res in p.reads if isinstance(res, SampledTexture))
    geo = next(res.name for res in p.reads if res.name in wr.doc["geometries"])
    return {"pipeline": camel(desc), "texture": texture, "geometry": geo,
            "attributes": list(tech.attributes),
            "uniform": {"data": wr.blob.add(data, f"object {p.subject}'s uniforms"),
                        "layout": "object"},
            "place": {"rotation": np.asarray(ov.rotation, float).tolist(),
                      "offset": [float(v) for v in ov.offset], "scale": float(ov.scale),
                      "unitBox": [float(v) for v in unit_box],
                      "lightingSpace": tech.lighting_space}}
