"""The renderer: turns a scene into a compiled graph and the graph into encoded GPU work.

This module and ``textures.upload``/``device`` are the only places that call wgpu. It owns
the caches that make repeated frames cheap: pipelines (keyed by what defines them),
shader modules, samplers, uploaded textures (by texture version), per-object buffers and
bind groups, and the offscreen target. Per frame it skips what did not change: no texture
upload, torus regeneration, uniform write or bind-group rebuild unless its inputs changed.
``counters`` records the work done so tests and benchmarks can read it.

Benchmark hooks: ``Renderer(timestamps=True)`` writes GPU timestamps at the start and end
of the render pass (and of a compute pass) and reads them back with the image
(``last_gpu_ms``, ``last_gpu_passes``); ``Renderer(skip_unchanged=False)`` turns per-frame
skipping off (every frame re-uploads, recomputes, rewrites and rebinds) for comparison.
Compiled plans are cached by the scene's structure.
"""
from __future__ import annotations

import collections
import functools
import weakref
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import geometry, techniques, uniforms
from .camera import Camera
from .defaults import default_texture
from .device import get_gpu
from .errors import BadInputError, GPUError
from .graph import Plan, compile_graph
from .passes import scene_passes
from .scene import Scene, SceneObject
from .targets import PassTimer
from .textures import Texture, upload

COLOR_FORMAT = "rgba8unorm"
FLOAT_FORMAT = "rgba32float"   # render(scene, FLOAT_FORMAT): unclamped output, NaN/Inf visible
_PIXEL = {COLOR_FORMAT: (4, np.uint8), FLOAT_FORMAT: (16, np.float32)}  # bytes, dtype
DEPTH_FORMAT = "depth32float"
_ATTR_FORMAT = {"position": ("float32x3", 12), "normal": ("float32x3", 12), "uv": ("float32x2", 8)}


def wgsl_dir() -> Path:
    """The folder holding the WGSL files: inside the package in a wheel, the top-level
    ``wgsl/`` in a source checkout or editable install."""
    here = Path(__file__).resolve().parent
    for cand in (here / "wgsl", here.parent / "wgsl"):
        if (cand / "common.wgsl").is_file():
            return cand
    raise GPUError(f"WGSL shaders not found next to {here} (looked in wgsl/ and ../wgsl/)")


def shader_source(name: str, with_common: bool = True) -> tuple[str, int]:
    """WGSL source of ``name`` (common.wgsl prepended), and the number of lines prepended."""
    d = wgsl_dir()
    src = (d / name).read_text()
    if not with_common:
        return src, 0
    common = (d / "common.wgsl").read_text()
    if not common.endswith("\n"):
        common += "\n"
    return common + src, common.count("\n")


@dataclass
class UniformSlot:
    """A uniform buffer, its bind group, and the bytes last written to it."""

    buffer: object = None
    bind_group: object = None
    data: bytes = b""


@dataclass
class ObjectState:
    """GPU state of one scene object, kept across frames."""

    geometry_key: tuple | None = None
    buffers: dict = field(default_factory=dict)   # attribute name / "index" -> GPUBuffer
    index_count: int = 0
    radius: float = 1.0
    carve: np.ndarray = field(default_factory=lambda: np.zeros(4, np.float32))
    uniform: UniformSlot = field(default_factory=UniformSlot)   # common.wgsl's Object


@dataclass
class TextureState:
    version: int
    texture: object
    bind_group: object
    sampler_key: tuple


def _gpu_faults(method):
    """Turn wgpu's errors from a lost device (or GPU memory running out) into GPUError
    with a one-line message; other wgpu errors are bugs and propagate unchanged."""
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        import wgpu
        try:
            return method(self, *args, **kwargs)
        except wgpu.GPUError as exc:
            msg = " ".join(str(exc).split())
            if isinstance(exc, wgpu.GPUOutOfMemoryError):
                raise GPUError(f"GPU out of memory: {msg}") from None
            if "lost" in msg.lower():
                raise GPUError(f"GPU device lost, no further rendering is possible on it "
                               f"({msg})") from None
            raise
    return wrapper


class Renderer:
    """Renders :class:`Scene` objects offscreen (``render``) or into a given view.

    ``timestamps``: time the GPU passes of ``render()`` (when the device has the
    timestamp-query feature); ``skip_unchanged=False``: redo all per-frame work."""

    def __init__(self, gpu=None, *, timestamps: bool = False, skip_unchanged: bool = True):
        self.gpu = gpu or get_gpu()
        self.device = self.gpu.device
        self.counters = collections.Counter()
        self._shaders: dict[tuple, object] = {}
        self._pipelines: dict[tuple, object] = {}
        self._samplers: dict[tuple, object] = {}
        # keyed weakly by the Texture / SceneObject: a state (and its GPU objects) goes
        # when its object does, so building new objects every frame does not leak
        self._textures: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
        self._objects: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
        self._prepared: dict[int, tuple] = {}
        self._target_key = None
        self._target: dict = {}
        self._frame = UniformSlot()   # common.wgsl's Frame
        self._layouts = self._make_layouts()
        self.last_plan: Plan | None = None
        self.last_camera: Camera | None = None
        self.skip_unchanged = bool(skip_unchanged)
        self._plans: dict[tuple, Plan] = {}
        self._timer = (PassTimer(self.device)
                       if timestamps and "timestamp-query" in self.device.features else None)
        self._timed_slots: list[int] = []
        self.last_gpu_ms: float | None = None          # GPU time of the last render()
        self.last_gpu_passes: dict[str, float] = {}    # per pass, ms

    # -- layouts, shaders, pipelines ----------------------------------------------
    def _make_layouts(self) -> dict:
        import wgpu
        S = wgpu.ShaderStage
        dev = self.device
        uniform = {"type": "uniform"}
        frame = dev.create_bind_group_layout(entries=[
            {"binding": 0, "visibility": S.VERTEX | S.FRAGMENT, "buffer": uniform}])
        obj = dev.create_bind_group_layout(entries=[
            {"binding": 0, "visibility": S.VERTEX | S.FRAGMENT, "buffer": uniform}])
        tex = {}
        for dim in ("2d", "3d"):
            tex[dim] = dev.create_bind_group_layout(entries=[
                {"binding": 0, "visibility": S.VERTEX | S.FRAGMENT, "buffer": uniform},
                {"binding": 1, "visibility": S.FRAGMENT,
                 "texture": {"sample_type": "float", "view_dimension": dim}},
                {"binding": 2, "visibility": S.FRAGMENT, "sampler": {"type": "filtering"}}])
        pl = {dim: dev.create_pipeline_layout(bind_group_layouts=[frame, tex[dim], obj])
              for dim in ("2d", "3d")}
        return {"frame": frame, "object": obj, "texture": tex, "pipeline": pl}

    def shader_module(self, name: str, with_common: bool = True):
        key = (name, with_common)
        if key not in self._shaders:
            src, offset = shader_source(name, with_common)
            try:
                self._shaders[key] = self.device.create_shader_module(label=name, code=src)
            except Exception as exc:  # naga's message names the line in the joined source
                note = (f" (line numbers count common.wgsl's {offset} lines first)"
                        if offset else "")
                raise GPUError(f"WGSL {name} failed to compile{note}:\n{exc}") from None
            self.counters["shader_modules"] += 1
        return self._shaders[key]

    def pipeline(self, tech: techniques.Technique, msaa: int, constants: dict,
                 color_format: str = COLOR_FORMAT, entry_points=("vs_main", "fs_main")):
        key = (tech.name, msaa, tuple(sorted(constants.items())), color_format, tuple(entry_points))
        if key in self._pipelines:
            return self._pipelines[key]
        module = self.shader_module(tech.shader)
        buffers = []
        for loc, attr in enumerate(tech.attributes):
            fmt, stride = _ATTR_FORMAT[attr]
            buffers.append({"array_stride": stride, "step_mode": "vertex",
                            "attributes": [{"format": fmt, "offset": 0, "shader_location": loc}]})
        vertex = {"module": module, "entry_point": entry_points[0], "buffers": buffers}
        fragment = {"module": module, "entry_point": entry_points[1],
                    "targets": [{"format": color_format}]}
        if constants:
            vertex["constants"] = dict(constants)
            fragment["constants"] = dict(constants)
        try:
            pipe = self.device.create_render_pipeline(
                label=f"{tech.name} pipeline",
                layout=self._layouts["pipeline"][tech.texture_dimension],
                vertex=vertex,
                primitive={"topology": "triangle-list", "cull_mode": "none", "front_face": "ccw"},
                depth_stencil={"format": DEPTH_FORMAT, "depth_write_enabled": True,
                               "depth_compare": "less"},
                multisample={"count": msaa},
                fragment=fragment)
        except Exception as exc:
            raise GPUError(f"could not build the {tech.name} pipeline: {exc}") from None
        self._pipelines[key] = pipe
        self.counters["pipelines_created"] += 1
        self.counters[f"pipelines_created.{tech.name}"] += 1
        return pipe

    def compute_pipeline(self, shader: str):
        key = ("compute", shader)
        if key not in self._pipelines:
            module = self.shader_module(shader, with_common=False)
            self._pipelines[key] = self.device.create_compute_pipeline(
                label=shader, layout="auto", compute={"module": module, "entry_point": "cs_main"})
            self.counters["pipelines_created"] += 1
            self.counters[f"pipelines_created.{shader}"] += 1
        return self._pipelines[key]

    def sampler(self, tex: Texture):
        key = tex.sampler_key()
        if key not in self._samplers:
            self._samplers[key] = self.device.create_sampler(**tex.sampler_descriptor())
        return self._samplers[key]

    # -- resources ------------------------------------------------------------------
    def _buffer(self, data: np.ndarray, usage):
        import wgpu
        data = np.ascontiguousarray(data)
        buf = self.device.create_buffer_with_data(data=data, usage=usage | wgpu.BufferUsage.COPY_DST)
        self.counters["bytes_uploaded"] += data.nbytes
        return buf

    def texture_state(self, tex: Texture) -> TextureState:
        """Upload ``tex`` if it is new or changed; rebuild its bind group only then."""
        import wgpu
        st = self._textures.get(tex)
        if st is not None and st.version == tex.version and st.sampler_key == tex.sampler_key():
            return st
        if st is None or st.version != tex.version:
            gtex, nbytes = upload(self.device, tex, dict(self.device.limits))
            self.counters["bytes_uploaded"] += nbytes
            self.counters["texture_uploads"] += 1
        else:
            gtex = st.texture
        scale, offset = tex.coord_transform()
        params = np.zeros(8, np.float32)
        params[:3], params[4:7] = scale, offset
        pbuf = self._buffer(params, wgpu.BufferUsage.UNIFORM)
        bg = self.device.create_bind_group(
            layout=self._layouts["texture"][tex.dimension],
            entries=[{"binding": 0, "resource": {"buffer": pbuf}},
                     {"binding": 1, "resource": gtex.create_view()},
                     {"binding": 2, "resource": self.sampler(tex)}])
        self.counters["bind_groups_created"] += 1
        st = TextureState(tex.version, gtex, bg, tex.sampler_key())
        self._textures[tex] = st
        return st

    def _mesh_geometry(self, obj: SceneObject, st: ObjectState):
        import wgpu
        key = ("mesh", id(obj.mesh))
        if st.geometry_key == key:
            return
        prep = geometry.prepare_mesh(obj.mesh)
        V = wgpu.BufferUsage.VERTEX
        st.buffers = {"position": self._buffer(prep.positions_rel, V),
                      "normal": self._buffer(prep.normals, V),
                      "index": self._buffer(prep.triangles.astype(np.uint32), wgpu.BufferUsage.INDEX)}
        if prep.uvs is not None:
            st.buffers["uv"] = self._buffer(prep.uvs, V)
        st.index_count = prep.triangles.size
        st.radius = float(prep.radius)
        st.carve = np.array([*prep.carve_offset, prep.carve_scale], np.float32)
        st.geometry_key = key
        st.owner = obj.mesh

    def _generated_geometry(self, obj: SceneObject, st: ObjectState, tech,
                            pixels_per_unit: float | None = None) -> bool:
        """Run the technique's compute stage when its parameters (or, for automatic
        segments, the tessellation ``pixels_per_unit`` asks for) changed; True if it ran."""
        import wgpu
        from .techniques import torus as torus_mod
        if pixels_per_unit is None:
            plan = torus_mod.compute_plan(obj.params, self.device.limits)
        else:
            plan = torus_mod.compute_plan(obj.params, self.device.limits, pixels_per_unit)
        if st.geometry_key == ("compute", plan.key):
            return False
        B = wgpu.BufferUsage
        sizes = {"position": plan.vertex_count * 12, "normal": plan.vertex_count * 12,
                 "uv": plan.vertex_count * 8, "index": plan.index_count * 4}
        usage = {"position": B.VERTEX, "normal": B.VERTEX, "uv": B.VERTEX, "index": B.INDEX}
        st.buffers = {k: self.device.create_buffer(size=sizes[k], usage=usage[k] | B.STORAGE | B.COPY_SRC)
                      for k in sizes}
        params = self._buffer(plan.uniform, B.UNIFORM)
        pipe = self.compute_pipeline(tech.compute.shader)
        bg = self.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=[
            {"binding": 0, "resource": {"buffer": params}},
            {"binding": 1, "resource": {"buffer": st.buffers["position"]}},
            {"binding": 2, "resource": {"buffer": st.buffers["normal"]}},
            {"binding": 3, "resource": {"buffer": st.buffers["uv"]}},
            {"binding": 4, "resource": {"buffer": st.buffers["index"]}}])
        enc = self.device.create_command_encoder()
        cp = enc.begin_compute_pass(**({"timestamp_writes": self._timer.writes(1)} if self._timer else {}))
        cp.set_pipeline(pipe)
        cp.set_bind_group(0, bg)
        cp.dispatch_workgroups(*plan.workgroups)
        cp.end()
        if self._timer:
            self._timer.resolve(enc, 1)
            self._timed_slots.append(1)
        self.device.queue.submit([enc.finish()])
        self.counters["compute_passes"] += 1
        self.counters["passes_encoded"] += 1
        st.index_count = plan.index_count
        st.radius = plan.radius
        st.carve = np.array([*plan.carve_offset, plan.carve_scale], np.float32)
        st.geometry_key = ("compute", plan.key)
        return True

    @_gpu_faults
    def generate_geometry(self, obj: SceneObject) -> ObjectState:
        """Run ``obj``'s compute stage into fresh buffers, not cached (export, tests)."""
        st = ObjectState()
        self._generated_geometry(obj, st, techniques.get(obj.technique))
        return st

    @_gpu_faults
    def read_buffer(self, buf, dtype=np.uint8) -> np.ndarray:
        """A copy of a GPU buffer (created with COPY_SRC) as a flat ``dtype`` array."""
        data = self.device.queue.read_buffer(buf)
        self.counters["bytes_read_back"] += buf.size
        return np.frombuffer(data, dtype=dtype).copy()

    def object_state(self, obj: SceneObject) -> ObjectState:
        st = self._objects.get(obj)
        if st is None:
            st = ObjectState()
            self._objects[obj] = st
        return st

    def _write_uniform(self, slot: UniformSlot, data: bytes, layout: str):
        """Create ``slot``'s buffer and bind group on first use; write ``data`` only when
        it differs from what the buffer holds."""
        import wgpu
        if slot.buffer is None:
            slot.buffer = self.device.create_buffer(
                size=len(data), usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
            slot.bind_group = self.device.create_bind_group(
                layout=self._layouts[layout], entries=[{"binding": 0, "resource": {"buffer": slot.buffer}}])
            self.counters["bind_groups_created"] += 1
        if data != slot.data:
            self.device.queue.write_buffer(slot.buffer, 0, data)
            slot.data = data
            self.counters["uniform_writes"] += 1
            self.counters["bytes_uploaded"] += len(data)

    def camera_for(self, scene: Scene, radius: float, extent=None) -> Camera:
        """The camera for ``scene``: encloses a sphere of ``radius``; fits ``extent``
        (half-width, half-height of what is drawn; default: the sphere) in the view."""
        w, h = scene.size
        ex, ey = extent if extent is not None else (radius, radius)
        return Camera(radius=radius, projection=scene.projection, fovy=scene.fovy,
                      zoom=scene.zoom, aspect=w / h, frame=max(ey, ex * h / w))

    def _offscreen_target(self, size, msaa, color_format=COLOR_FORMAT):
        import wgpu
        key = (tuple(size), msaa, color_format)
        if self._target_key == key:
            return self._target
        w, h = size
        lim = self.device.limits.get("max-texture-dimension-2d", 8192)
        if max(w, h) > lim:
            raise BadInputError(f"image size {w}x{h} is over this device's limit of {lim} pixels per side")
        U = wgpu.TextureUsage
        color = self.device.create_texture(size=(w, h, 1), format=color_format,
                                           usage=U.RENDER_ATTACHMENT | U.COPY_SRC)
        t = {"color": color, "color_view": color.create_view()}
        if msaa > 1:
            ms = self.device.create_texture(size=(w, h, 1), format=color_format, sample_count=msaa,
                                            usage=U.RENDER_ATTACHMENT)
            t["msaa_view"] = ms.create_view()
            t["msaa"] = ms
        depth = self.device.create_texture(size=(w, h, 1), format=DEPTH_FORMAT, sample_count=msaa,
                                           usage=U.RENDER_ATTACHMENT)
        t["depth"] = depth
        t["depth_view"] = depth.create_view()
        row = (_PIXEL[color_format][0] * w + 255) // 256 * 256
        t["row_bytes"] = row
        t["readback"] = self.device.create_buffer(size=row * h + (256 if self._timer else 0),
                                                  usage=wgpu.BufferUsage.COPY_DST | wgpu.BufferUsage.MAP_READ)
        self._target, self._target_key = t, key
        return t

    # -- the graph --------------------------------------------------------------------
    build_graph = staticmethod(scene_passes)

    def plan(self, scene: Scene, readback: bool = True) -> Plan:
        """The compiled plan, cached by the graph's passes (a frame whose scene structure
        did not change reuses it; the passes are cheap to build, compiling less so)."""
        passes = self.build_graph(scene, readback)
        try:
            key = (readback, tuple(passes), tuple(tuple(sorted(p.params.items())) for p in passes))
            hash(key)
        except TypeError:  # a pass parameter that cannot be a key: compile every time
            key = None
        plan = self._plans.get(key) if self.skip_unchanged and key is not None else None
        if plan is None:
            plan = compile_graph(passes, ("image",) if readback else ("color",))
            if key is not None:
                self._plans[key] = plan
            self.counters["plans_compiled"] += 1
        return plan

    def _forget_frame_state(self):
        """For ``skip_unchanged=False``: drop the per-frame caches so this frame re-uploads
        textures and meshes, reruns compute stages, rewrites uniforms and rebuilds bind
        groups. Pipelines, shader modules and samplers stay (they are build-time state)."""
        self._textures.clear()
        for st in self._objects.values():
            st.geometry_key = None
            st.uniform = UniformSlot()
        self._frame = UniformSlot()

    # -- a frame ------------------------------------------------------------------------
    @_gpu_faults
    def render(self, scene: Scene, color_format: str = COLOR_FORMAT) -> np.ndarray:
        """Render ``scene`` offscreen; returns uint8 (H, W, 4), row 0 = top. With
        ``color_format=FLOAT_FORMAT`` (msaa 1 only): float32, the shaders' unclamped output."""
        if color_format not in _PIXEL or (color_format != COLOR_FORMAT and scene.msaa != 1):
            raise BadInputError(f"render target {color_format!r} with msaa {scene.msaa}: use "
                                f"{COLOR_FORMAT}, or {FLOAT_FORMAT} with msaa 1")
        t = self._offscreen_target(scene.size, scene.msaa, color_format)
        if scene.msaa > 1:
            color, resolve = t["msaa_view"], t["color_view"]
        else:
            color, resolve = t["color_view"], None
        self._timed_slots = []
        plan = self.plan(scene, readback=True)
        enc = self.encode(scene, plan, color, resolve, t["depth_view"], color_format,
                          timestamps=self._timer is not None)
        w, h = scene.size
        enc.copy_texture_to_buffer(
            {"texture": t["color"], "mip_level": 0, "origin": (0, 0, 0)},
            {"buffer": t["readback"], "offset": 0, "bytes_per_row": t["row_bytes"], "rows_per_image": h},
            (w, h, 1))
        tail = t["row_bytes"] * h
        if self._timer:
            self._timer.resolve(enc, 0)
            for slot in self._timed_slots:
                self._timer.copy(enc, slot, t["readback"], tail)
        self.device.queue.submit([enc.finish()])
        buf = t["readback"]
        buf.map_sync(1)  # MapMode.READ
        mem = buf.read_mapped(copy=False)  # a view of the mapping: one copy below
        raw = np.frombuffer(mem, np.uint8, tail).reshape(h, t["row_bytes"])
        bpp, dtype = _PIXEL[color_format]
        img = raw[:, :bpp * w].copy().view(dtype).reshape(h, w, 4)
        if self._timer:
            self.last_gpu_passes = self._timer.read(mem, tail, self._timed_slots)
            self.last_gpu_ms = sum(self.last_gpu_passes.values())
        del raw  # no array may point into the mapping once it is unmapped
        buf.unmap()
        self.counters["frames"] += 1
        return img

    def encode(self, scene: Scene, plan: Plan, color_view, resolve_view, depth_view, color_format,
               timestamps: bool = False):
        """Run the plan's uploads and compute stages, and record its draws into one render
        pass on a new command encoder (returned, not submitted). Compute stages run once
        the camera is known: a torus with automatic segments is tessellated for its size
        on screen (regenerated only when that grid changes). ``timestamps``: the render
        pass writes slot 0 of the pass timer (``render()`` resolves it)."""
        if not self.skip_unchanged:
            self._forget_frame_state()
        self.last_plan = plan
        from .techniques import torus as torus_mod
        draws, generate = [], []
        radius, ext = 1e-30, np.zeros(2)
        for p in plan.order:
            i = p.params.get("object")
            if p.kind == "upload" and i is not None and p.name.startswith("upload:mesh"):
                obj = scene.objects[i]
                if obj.mesh is None:
                    raise BadInputError(f"object {i} ({obj.technique}) has no mesh")
                self._mesh_geometry(obj, self.object_state(obj))
            elif p.kind == "upload" and p.name.startswith("upload:texture"):
                self.texture_state(scene.objects[i].texture)
            elif p.kind == "upload" and p.name.startswith("make:"):
                self.texture_state(default_texture(p.params["resource"]))
            elif p.kind == "compute":
                # run after the camera is known (automatic segments depend on it); the
                # framing radius R + r does not depend on the tessellation
                obj = scene.objects[i]
                st = self.object_state(obj)
                st.radius = float(sum(torus_mod.radii(obj.params)))
                generate.append((obj, st))
            elif p.kind == "draw" and i is not None:
                obj = scene.objects[i]
                st = self.object_state(obj)
                r = st.radius * float(obj.scale)
                radius = max(radius, r + float(np.linalg.norm(obj.offset)))
                ext = np.maximum(ext, np.abs(np.asarray(obj.offset, float)[:2]) + r)
                draws.append((obj, st))
        cam = self.camera_for(scene, radius, tuple(ext)) if draws else self.camera_for(scene, 1.0)
        for obj, st in generate:
            ppu = None
            if torus_mod.is_auto(obj.params):   # screen pixels per object-space unit
                s = float(obj.scale)
                ppu = s * torus_mod.pixels_per_unit(cam, scene.size[1], obj.offset, st.radius * s)
            self._generated_geometry(obj, st, techniques.get(obj.technique), ppu)
        self._write_uniform(self._frame, uniforms.frame_bytes(cam, scene.light), "frame")
        self.last_camera = cam
        enc = self.device.create_command_encoder()
        attach = {"view": color_view, "resolve_target": resolve_view,
                  "clear_value": (*scene.background, 1.0), "load_op": "clear", "store_op": "store"}
        rp = enc.begin_render_pass(
            color_attachments=[attach],
            depth_stencil_attachment={"view": depth_view, "depth_clear_value": 1.0,
                                      "depth_load_op": "clear", "depth_store_op": "discard"},
            **({"timestamp_writes": self._timer.writes(0)} if timestamps and self._timer else {}))
        if timestamps and self._timer:
            self._timed_slots.insert(0, 0)
        self.counters["passes_encoded"] += 1
        rp.set_bind_group(0, self._frame.bind_group)
        for obj, st in draws:
            tech = techniques.get(obj.technique)
            self._write_uniform(st.uniform, uniforms.object_bytes(obj, tech, st.carve, cam, scene.light),
                                "object")
            tex = self.texture_state(obj.texture or default_texture(tech.default_texture))
            constants = tech.constants_for(obj.params)
            if tech.lit:   # unlit scenes get a pipeline with the lighting compiled out
                constants["LIGHTING"] = 1 if scene.light.enabled else 0
                constants["SHININESS"] = uniforms.shininess_constant(scene.light) if scene.light.enabled else 0
            rp.set_pipeline(self.pipeline(tech, scene.msaa, constants, color_format,
                                          tech.entry_points_for(obj.params)))
            rp.set_bind_group(1, tex.bind_group)
            rp.set_bind_group(2, st.uniform.bind_group)
            for loc, attr in enumerate(tech.attributes):
                if attr not in st.buffers:
                    raise BadInputError(f"the {tech.name} technique needs per-vertex {attr}s, "
                                        f"which object {obj.technique} lacks")
                rp.set_vertex_buffer(loc, st.buffers[attr])
            rp.set_index_buffer(st.buffers["index"], "uint32")
            rp.draw_indexed(st.index_count)
            self.counters["draws"] += 1
        rp.end()
        return enc


_default_renderer: Renderer | None = None


def default_renderer() -> Renderer:
    global _default_renderer
    if _default_renderer is None:
        _default_renderer = Renderer()
    return _default_renderer
