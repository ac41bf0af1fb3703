"""The renderer: the GPU state that outlives a frame, and the entry points of a frame.

``render(scene)`` (offscreen, image returned) and ``render_to(scene, view, format)`` (a
window's texture) take the same path: the view step (``wgpu_tex.scene.view``), the
frame's passes (``wgpu_tex.graph.frame``), the compiled plan (cached by the passes), and
``wgpu_tex.gpu.executor`` running it. ``render_submit(scene)`` (and
``render_outputs_submit``) stops after the submit and returns a :class:`PendingFrame`
whose ``result()`` reads the pixels back later, so the next frame can be encoded and
submitted while this one draws (each frame in flight has its own readback buffer).

This class owns what the passes reuse across frames, keyed by what defines each thing:
shader modules, pipelines, samplers, bind group layouts, uploaded textures (by texture
version; generated ones shared by their generator's key), uploaded mesh geometry (weakly
keyed by the Mesh: objects sharing a mesh share its buffers), per-object uniform buffers
and generated geometry (weakly keyed by their object), the attachments and readback
buffers (``targets``), and the GPU timer. ``counters`` records the work done so tests and
benchmarks can read it.

Benchmark hooks: ``Renderer(timestamps=True)`` times the render pass (and a compute pass)
of ``render()`` on the GPU (``last_gpu_ms``, ``last_gpu_passes``);
``Renderer(skip_unchanged=False)`` turns per-frame skipping off (every frame re-uploads,
recomputes, rewrites and rebinds) for comparison; ``Renderer(cull_back_faces=False)``
draws both sides of every surface, even where the view step found that no back face
can show (``ObjectView.cull_back_faces``).
"""
from __future__ import annotations

import collections
import functools
import os
import weakref
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Sequence

import numpy as np

from wgpu_tex.errors import BadInputError, GPUError
from wgpu_tex.graph import Plan, compile_graph
from wgpu_tex.graph.frame import Output, frame_passes
from wgpu_tex.gpu import descriptors, executor, reshade, texgen
from wgpu_tex.gpu.device import get_gpu
from wgpu_tex.gpu.shaders import shader_source, wgsl_dir  # noqa: F401 (re-exported)
from wgpu_tex.gpu.targets import PIXEL, Targets
from wgpu_tex.gpu.timers import PassTimer
from wgpu_tex.gpu.uploads import upload
from wgpu_tex.scene.view import FrameView, frame_view

if TYPE_CHECKING:
    import wgpu
    from wgpu_tex.scene import Scene

COLOR_FORMAT = "rgba8unorm"
FLOAT_FORMAT = "rgba32float"   # render(scene, FLOAT_FORMAT): unclamped output, NaN/Inf visible
HALF_FORMAT = "rgba16float"    # multisampled float colour: straight alpha without 8-bit loss
MSAA_FORMATS = (COLOR_FORMAT, HALF_FORMAT)
PLAN_CACHE_SIZE = 64
AUX_SHADER = "aux.wgsl"       # the engine's normal/depth shader
IDS_SHADER = "ids.wgsl"       # the engine's object-id shader
FLUSH_UPLOAD_BYTES = 8 << 20   # a mesh this big is uploaded in its own submit (flush_uploads)
# on a software adapter, an object's first frame cuts a draw of more triangles than this
# into submits of this many (or more: executor.MAX_DRAW_PIECES), at most two in flight
# (executor.indexed_draws): the adapter's rasterizer then holds the binned triangles of
# two pieces, not of the whole draw (lavapipe queues them all for its threads otherwise:
# +100 MiB at 1 M triangles drawn at 512x512; bench/scale.md). Its later frames draw
# whole: lavapipe drains its queue at each cut (6-9 ms a piece at 512x512), which a
# one-shot render's single frame can spare and a loop's frames cannot.
SOFTWARE_DRAW_CHUNK = 1 << 16


@dataclass
class UniformSlot:
    """A uniform buffer, its bind group, and the bytes last written to it."""

    buffer: object = None
    bind_group: object = None
    data: bytes = b""


@dataclass
class ObjectState:
    """GPU state of one scene object, kept across frames."""

    geometry_key: tuple | None = None               # what the buffers were made from
    buffers: dict = field(default_factory=dict)     # attribute name / "index" -> GPUBuffer
    index_count: int = 0
    unit_box: np.ndarray = field(default_factory=lambda: np.array([0, 0, 0, 1], np.float32))
    box: tuple | None = None    # the uploaded mesh's (lo, hi), model units; None: generated
    plan: object = None         # the compute stage's plan of generated geometry; None: uploaded
    uniform: UniformSlot = field(default_factory=UniformSlot)   # common.wgsl's Object
    cut_frame: int | None = None   # the frame run whose draws of it were cut (its first)


@dataclass
class MeshBuffers:
    """A mesh's uploaded arrays, shared by every object drawing that mesh."""

    buffers: dict
    index_count: int
    unit_box: np.ndarray
    box: tuple


@dataclass
class TextureState:
    version: int
    texture: object
    bind_group: object
    sampler_key: tuple
    size: tuple = (1, 1, 1)
    levels: int = 1
    mips_pending: bool = False    # levels 1.. are still to be made by compute passes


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


class PendingFrame:
    """A frame submitted to the GPU whose pixels are still to come: ``result()`` waits
    for them (once; later calls return the same value). Frames may be collected in any
    order; ``plan`` and ``view`` are the frame's own."""

    def __init__(self, renderer, run, pick):
        self._renderer, self._run, self._pick = renderer, run, pick
        self.plan, self.view = run.plan, run.view
        self._value = None

    @_gpu_faults
    def result(self):
        if self._run is not None:
            self._value = self._pick(executor.collect(self._run))
            self._run = None
        return self._value

    @property
    def done(self) -> bool:
        return self._run is None


class Renderer:
    """Renders :class:`~wgpu_tex.scene.Scene` objects offscreen (``render``) or into a
    window's texture (``render_to``).

    ``timestamps``: time the GPU passes of ``render()`` (when the device has the
    timestamp-query feature); ``skip_unchanged=False``: redo all per-frame work;
    ``cull_back_faces=False``: draw both sides of every surface; ``draw_chunk``: how many
    triangles a piece of a bigger draw has in an object's first frame (it is cut into
    submits, at most two in flight: bounded memory on a software rasterizer, the same
    pixels; later frames draw whole, for speed); ``"auto"``:
    ``SOFTWARE_DRAW_CHUNK`` on a CPU adapter, none (one submit per frame) on a GPU."""

    def __init__(self, gpu=None, *, timestamps: bool = False, skip_unchanged: bool = True,
                 cull_back_faces: bool = True, draw_chunk: int | None | str = "auto"):
        self.gpu = gpu or get_gpu()
        self.device = self.gpu.device
        self.counters = collections.Counter()
        self._shaders: dict[tuple, object] = {}
        self._pipelines: dict[tuple, object] = {}
        self._samplers: dict[tuple, object] = {}
        # keyed weakly by the Texture / SceneObject: a state (and its GPU objects) goes
        # when its object does, so building new objects every frame does not leak
        self._textures: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
        # a generated texture's texels by their generator's key: another texture object
        # asking for the same texels (a batch's jobs on different models) shares them
        self._generated: weakref.WeakValueDictionary = weakref.WeakValueDictionary()
        self._objects: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
        self._meshes: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()   # Mesh -> MeshBuffers
        self.targets = Targets(self.device, self.counters)
        self.frame_uniforms = UniformSlot()   # common.wgsl's Frame
        self._layouts = self._make_layouts()
        self.last_plan: Plan | None = None
        self.last_view: FrameView | None = None
        self.skip_unchanged = bool(skip_unchanged)
        self.cull_back_faces = bool(cull_back_faces)
        if draw_chunk == "auto":
            draw_chunk = _auto_draw_chunk(self.gpu)
        if draw_chunk is not None and int(draw_chunk) < 1:
            raise ValueError(f"draw_chunk must be a positive number of triangles or None, "
                             f"not {draw_chunk!r}")
        self.draw_chunk = None if draw_chunk is None else int(draw_chunk)
        self._plans: OrderedDict = OrderedDict()
        self.timer = (PassTimer(self.device)
                      if timestamps and "timestamp-query" in self.device.features else None)
        self.last_gpu_ms: float | None = None          # GPU time of the last render()
        self.last_gpu_passes: dict[str, float] = {}    # per pass, ms

    @property
    def last_camera(self):
        return self.last_view.camera if self.last_view else None

    # -- layouts, shaders, pipelines ----------------------------------------------
    def _make_layouts(self) -> dict:
        dev = self.device
        groups = {name: dev.create_bind_group_layout(entries=entries)
                  for name, entries in descriptors.BIND_GROUP_LAYOUTS.items()}
        pl = {key: dev.create_pipeline_layout(bind_group_layouts=[groups[g] for g in names])
              for key, names in descriptors.PIPELINE_LAYOUTS.items()}
        self.empty_bind_group = dev.create_bind_group(layout=groups["empty"], entries=[])
        return {"frame": groups["frame"], "object": groups["object"],
                "texture": {dim: groups[f"texture_{dim}"] for dim in ("2d", "3d")},
                "pipeline": pl}

    def _render_pipeline(self, desc: dict):
        """A wgpu render pipeline from a plain descriptor of ``wgpu_tex.gpu.descriptors``
        (its shader named by file, its layout by key)."""
        desc = dict(desc)
        module = self.shader_module(desc["vertex"]["module"])
        desc["vertex"] = {**desc["vertex"], "module": module}
        desc["fragment"] = {**desc["fragment"], "module": module}
        desc["layout"] = self._layouts["pipeline"][desc["layout"]]
        return self.device.create_render_pipeline(**desc)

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

    def pipeline(self, tech, msaa: int, constants: dict, color_format: str = COLOR_FORMAT,
                 entry_points=("vs_main", "fs_main"), cull_back_faces: bool = False,
                 stencil: bool = False):
        """The render pipeline of ``tech`` for these samples, constants, colour format,
        entry points and face culling (built once, then cached by exactly those).
        ``stencil``: for selective shading's redraw (``wgpu_tex.gpu.reshade``): a
        depth-stencil attachment whose stencil test passes only at the marked pixels."""
        key = (tech.name, tech.shader, msaa, tuple(sorted(constants.items())), color_format,
               tuple(entry_points), bool(cull_back_faces)) + (("stencil",) if stencil else ())
        if key in self._pipelines:
            return self._pipelines[key]
        desc = descriptors.draw_pipeline(tech, msaa, constants, color_format, entry_points,
                                         cull_back_faces)
        if stencil:
            desc["depth_stencil"] = reshade.stencil_state()
        try:
            pipe = self._render_pipeline(desc)
        except GPUError:
            raise
        except Exception as exc:
            raise GPUError(f"could not build the {tech.name} pipeline: {exc}") from None
        self._pipelines[key] = pipe
        self.counters["pipelines_created"] += 1
        self.counters[f"pipelines_created.{tech.name}"] += 1
        return pipe

    def aux_pipeline(self, color_format: str, tech=None, entry_points=None,
                     constants: dict | None = None, cull_back_faces: bool = False):
        """The aux pipeline: normals and camera-aligned z of any object with positions
        and normals, single-sample; the engine's ``wgsl/aux.wgsl``, or ``tech``'s shader
        with its aux ``entry_points`` and override ``constants``; back faces culled as
        the colour draw culls them."""
        constants = dict(constants or {})
        cull = bool(cull_back_faces)
        key = ("aux", color_format, cull) if tech is None else (
            "aux", color_format, tech.name, tech.shader, tuple(entry_points),
            tuple(sorted(constants.items())), cull)
        if key not in self._pipelines:
            self._pipelines[key] = self._render_pipeline(self.aux_pipeline_descriptor(
                color_format, tech, entry_points, constants, cull))
            self.counters["pipelines_created"] += 1
            self.counters["pipelines_created.aux"] += 1
        return self._pipelines[key]

    def ids_pipeline(self, color_format: str, cull_back_faces: bool = False, tech=None,
                     entry_points=None, constants: dict | None = None):
        """The object-id pipeline into an unsigned-integer target, single-sample, back
        faces culled as the colour draw culls them: ``wgsl/ids.wgsl`` (positions only; the
        id is the draw's instance index), or ``tech``'s shader with its ids
        ``entry_points`` (position and normal; the id in ``constants``' OBJECT_ID)."""
        cull = bool(cull_back_faces)
        constants = dict(constants or {})
        key = ("ids", color_format, cull) if tech is None else (
            "ids", color_format, tech.name, tech.shader, tuple(entry_points),
            tuple(sorted(constants.items())), cull)
        if key not in self._pipelines:
            attributes = ("position",) if tech is None else ("position", "normal")
            self._pipelines[key] = self._render_pipeline(descriptors.render_pipeline(
                IDS_SHADER if tech is None else tech.shader, "aux", attributes, 1, constants,
                color_format, entry_points or ("vs_main", "fs_main"), cull, "ids pipeline"))
            self.counters["pipelines_created"] += 1
            self.counters["pipelines_created.ids"] += 1
        return self._pipelines[key]

    @staticmethod
    def aux_pipeline_descriptor(color_format: str, tech=None, entry_points=None,
                                constants: dict | None = None,
                                cull_back_faces: bool = False) -> dict:
        """The plain descriptor of :meth:`aux_pipeline`."""
        return descriptors.render_pipeline(
            AUX_SHADER if tech is None else tech.shader, "aux", ("position", "normal"), 1,
            dict(constants or {}), color_format, entry_points or ("vs_main", "fs_main"),
            bool(cull_back_faces), "aux pipeline")

    def compute_pipeline(self, stage):
        key = ("compute", stage.shader, stage.entry_point)
        if key not in self._pipelines:
            module = self.shader_module(stage.shader, with_common=False)
            self._pipelines[key] = self.device.create_compute_pipeline(
                label=stage.shader, layout="auto",
                compute={"module": module, "entry_point": stage.entry_point})
            self.counters["pipelines_created"] += 1
            self.counters[f"pipelines_created.{stage.shader}"] += 1
        return self._pipelines[key]

    def sampler(self, tex):
        key = tex.sampler_key()
        if key not in self._samplers:
            self._samplers[key] = self.device.create_sampler(**tex.sampler_descriptor())
        return self._samplers[key]

    # -- resources ------------------------------------------------------------------
    def buffer(self, data: np.ndarray, usage):
        import wgpu
        data = np.ascontiguousarray(data)
        buf = self.device.create_buffer_with_data(data=data, usage=usage | wgpu.BufferUsage.COPY_DST)
        self.counters["bytes_uploaded"] += data.nbytes
        return buf

    def flush_uploads(self) -> None:
        """Submit the copies of the buffers made so far and wait for them, so that the
        staging memory wgpu holds for each (a second copy of its data, in host memory on a
        software adapter) is freed now rather than after the frame that first draws them:
        a big mesh's staging copy is then not alive during its draw (at 4 M triangles on
        lavapipe, 50-80 MiB less peak RSS; bench/scale.md)."""
        self.submit_and_wait([])

    def submit_and_wait(self, command_buffers: list) -> None:
        """Submit ``command_buffers`` and wait until the device has run them."""
        self.device.queue.submit(command_buffers)
        wait = getattr(self.device, "_poll_wait", None)   # wgpu-py's blocking device poll
        if wait is not None:
            wait()

    def submit_for_index(self, command_buffers: list):
        """Submit ``command_buffers``; returns what :meth:`wait_for` waits on: wgpu-native's
        index of this submission (None where wgpu-py's backend does not give it: then
        ``wait_for`` waits for everything submitted)."""
        native = _native()
        if native is None or not getattr(self.device.queue, "_internal", None):
            self.device.queue.submit(command_buffers)
            return None
        libf, ffi = native
        ids = ffi.new("WGPUCommandBuffer[]", [cb._internal for cb in command_buffers])
        return libf.wgpuQueueSubmitForIndex(self.device.queue._internal, len(command_buffers), ids)

    def wait_for(self, index) -> None:
        """Block until submission ``index`` (from :meth:`submit_for_index`) has run."""
        native = _native()
        if index is None or native is None:
            self.submit_and_wait([])
            return
        libf, ffi = native
        libf.wgpuDevicePoll(self.device._internal, True, ffi.new("WGPUSubmissionIndex *", index))

    def texture_state(self, tex, encoder=None, mips: bool = True) -> TextureState:
        """Make ``tex`` on the GPU if it is new or changed -- uploaded, or generated by
        its compute shader (recorded into ``encoder``) -- and rebuild its bind group only
        then. Levels made on the GPU (``tex.gpu_mips()``, a generated texture) are left
        pending with ``mips=False`` (a frame's mip-chain pass makes them: ``make_mips``);
        without an encoder the work is submitted at once."""
        import wgpu
        st = self._textures.get(tex)
        if st is not None and st.version == tex.version and st.sampler_key == tex.sampler_key():
            return st
        own = encoder is None
        enc = self.device.create_command_encoder() if own else encoder
        shared_key = None
        if st is None or st.version != tex.version:
            gen = tex.generator()
            size = tuple(tex.size)
            made = None
            if gen is not None:
                levels = texgen.level_count(size, "3d") if tex.uses_mipmaps() else 1
                shared_key = (gen.key, levels)
                made = self._generated.get(shared_key)
            if made is not None:
                gtex, size, levels = made.texture, made.size, made.levels
                self.counters["textures_shared"] += 1
            elif gen is not None:
                texgen.check_size(self.device, size, "3d", f"volume {tex.label!r}")
                gtex = texgen.create_texture(self.device, tex.label, size, "3d", levels)
                texgen.encode_solid(self, enc, gen, gtex)
            else:
                gtex, nbytes, levels = upload(self.device, tex, dict(self.device.limits),
                                              gpu_mips=tex.gpu_mips())
                self.counters["bytes_uploaded"] += nbytes
                size = tuple(gtex.size)
            if made is None:
                self.counters["texture_uploads"] += 1
            pending = (made.mips_pending if made is not None else
                       levels > 1 and (gen is not None or tex.gpu_mips()))
        else:
            gtex, size, levels, pending = st.texture, st.size, st.levels, st.mips_pending
        pbuf = self.buffer(descriptors.texture_params(tex), wgpu.BufferUsage.UNIFORM)
        bg = self.device.create_bind_group(
            layout=self._layouts["texture"][tex.dimension],
            entries=[{"binding": 0, "resource": {"buffer": pbuf}},
                     {"binding": 1, "resource": gtex.create_view()},
                     {"binding": 2, "resource": self.sampler(tex)}])
        self.counters["bind_groups_created"] += 1
        st = TextureState(tex.version, gtex, bg, tex.sampler_key(), size, levels, pending)
        self._textures[tex] = st
        if shared_key is not None:
            self._generated[shared_key] = st
        if mips:
            self.make_mips(st, enc)
        if own:
            self.device.queue.submit([enc.finish()])
        return st

    def make_mips(self, st: TextureState, encoder) -> None:
        """Record the compute passes of ``st``'s pending mip levels (none: nothing)."""
        if st.mips_pending:
            texgen.encode_mips(self, encoder, st.texture, st.size, st.texture.dimension,
                               st.levels)
            st.mips_pending = False

    @_gpu_faults
    def read_texture(self, tex, level: int = 0) -> np.ndarray:
        """Level ``level`` of ``tex`` as made on the GPU (made now if need be): uint8
        (D, H, W, 4) for a 3D texture, (H, W, 4) for a 2D one."""
        st = self.texture_state(tex)
        return texgen.read_level(self, st.texture, st.size, level)

    def read_texture_slabs(self, tex, max_bytes: int = 8 << 20):
        """Level 0 of 3D texture ``tex`` as made on the GPU (made now if need be), in
        slabs of z slices: uint8 (d, H, W, 4) arrays of at most about ``max_bytes``."""
        st = self.texture_state(tex)
        return texgen.read_slabs(self, st.texture, st.size, max_bytes)

    def mesh_geometry(self, mesh, prep, st: ObjectState) -> bool:
        """Point ``st``'s buffers at the uploaded arrays of ``mesh`` (``prep``, its
        prepared arrays), uploading them only the first time any object draws this mesh;
        True if they were uploaded."""
        import wgpu
        key = ("mesh", mesh)
        if st.geometry_key == key:
            return False
        up = self._meshes.get(mesh)
        uploaded = up is None
        if uploaded:
            V = wgpu.BufferUsage.VERTEX
            bufs = {"position": self.buffer(prep.positions_rel, V),
                    "normal": self.buffer(prep.normals, V),
                    "index": self.buffer(prep.triangles.astype(np.uint32, copy=False),
                                         wgpu.BufferUsage.INDEX)}
            if prep.uvs is not None:
                bufs["uv"] = self.buffer(prep.uvs, V)
            if prep.colors is not None:
                bufs["color"] = self.buffer(prep.colors, V)
            up = self._meshes[mesh] = MeshBuffers(
                bufs, prep.triangles.size, np.array([*prep.box_offset, prep.box_scale], np.float32),
                (prep.lo, prep.hi))
            self.counters["mesh_uploads"] += 1
            if sum(b.size for b in bufs.values()) >= FLUSH_UPLOAD_BYTES:
                self.flush_uploads()
            from wgpu_tex.scene.geometry import closed_outward, release_arrays
            closed_outward(mesh)        # decided while the arrays are here, then kept
            release_arrays(mesh, prep)  # the GPU buffers hold them now: no second copy
        st.buffers = dict(up.buffers)
        st.index_count, st.unit_box, st.box = up.index_count, up.unit_box, up.box
        st.plan = None
        st.geometry_key = key
        return uploaded

    def encode_compute(self, enc, stage, dispatch, st: ObjectState, timer_slot=None):
        """Record ``stage`` writing fresh output buffers of ``dispatch``'s sizes into ``st``."""
        import wgpu
        B = wgpu.BufferUsage
        st.buffers = {
            name: self.device.create_buffer(
                label=name, size=dispatch.buffer_bytes[name],
                usage=(B.INDEX if name == "index" else B.VERTEX) | B.STORAGE | B.COPY_SRC)
            for name in stage.outputs}
        params = self.buffer(dispatch.uniform, B.UNIFORM)
        pipe = self.compute_pipeline(stage)
        entries = [{"binding": 0, "resource": {"buffer": params}}]
        entries += [{"binding": k + 1, "resource": {"buffer": st.buffers[name]}}
                    for k, name in enumerate(stage.outputs)]
        bg = self.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=entries)
        timing = {"timestamp_writes": self.timer.writes(timer_slot)} if timer_slot is not None else {}
        cp = enc.begin_compute_pass(**timing)
        cp.set_pipeline(pipe)
        cp.set_bind_group(0, bg)
        cp.dispatch_workgroups(*dispatch.workgroups)
        cp.end()
        self.counters["compute_passes"] += 1
        self.counters["passes_encoded"] += 1
        st.index_count = dispatch.index_count
        st.unit_box = np.array([0, 0, 0, 1], np.float32)
        st.box, st.plan = None, dispatch
        st.geometry_key = ("compute", dispatch.key)

    @_gpu_faults
    def generate_geometry(self, obj) -> ObjectState:
        """Run ``obj``'s compute stage into fresh buffers, not cached (export, tests)."""
        from wgpu_tex import techniques
        stage = techniques.get(obj.technique).compute
        if stage is None:
            raise BadInputError(f"the {obj.technique} technique has no compute stage")
        st = ObjectState()
        enc = self.device.create_command_encoder()
        self.encode_compute(enc, stage, stage.plan(obj.params, self.device.limits, None), st)
        self.device.queue.submit([enc.finish()])
        return st

    @_gpu_faults
    def read_buffer(self, buf, dtype=np.uint8) -> np.ndarray:
        """A copy of a GPU buffer (created with COPY_SRC) as a flat ``dtype`` array."""
        data = self.device.queue.read_buffer(buf)
        self.counters["bytes_read_back"] += buf.size
        return np.frombuffer(data, dtype=dtype).copy()

    def object_state(self, obj) -> ObjectState:
        st = self._objects.get(obj)
        if st is None:
            st = ObjectState()
            self._objects[obj] = st
        return st

    def write_uniform(self, slot: UniformSlot, data: bytes, layout: str):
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

    # -- plans ------------------------------------------------------------------------
    def plan(self, scene, output: Output = Output()) -> Plan:
        """The compiled plan of a frame of ``scene``, cached by its passes (a frame whose
        scene structure, size and output did not change reuses it)."""
        passes, outputs = frame_passes(scene, output)
        key = (tuple(passes), outputs)
        plan = self._plans.get(key) if self.skip_unchanged else None
        if plan is None:
            plan = compile_graph(passes, outputs)
            self._plans[key] = plan
            while len(self._plans) > PLAN_CACHE_SIZE:
                self._plans.popitem(last=False)
            self.counters["plans_compiled"] += 1
        else:
            self._plans.move_to_end(key)
        return plan

    def _forget_frame_state(self):
        """For ``skip_unchanged=False``: drop the per-frame caches so this frame re-uploads
        textures and meshes, reruns compute stages, rewrites uniforms and rebuilds bind
        groups. Pipelines, shader modules and samplers stay (they are build-time state)."""
        self._textures.clear()
        self._generated.clear()
        self._meshes.clear()
        for st in self._objects.values():
            st.geometry_key = None
            st.uniform = UniformSlot()
        self.frame_uniforms = UniformSlot()

    # -- a frame ------------------------------------------------------------------------
    def _frame(self, scene, output: Output, external: dict):
        return executor.collect(self._submit(scene, output, external))

    def _submit(self, scene, output: Output, external: dict):
        if not self.skip_unchanged:
            self._forget_frame_state()
        view = frame_view(scene)
        plan = self.plan(scene, output)
        self.last_plan, self.last_view = plan, view
        return executor.submit(self, plan, scene, view, external)

    @_gpu_faults
    def render(self, scene: Scene, color_format: str = COLOR_FORMAT) -> np.ndarray:
        """Render ``scene`` offscreen; returns uint8 (H, W, 4), row 0 = top. With
        ``color_format=FLOAT_FORMAT`` (msaa 1 only): float32, the shaders' unclamped output."""
        return self.render_submit(scene, color_format).result()

    @_gpu_faults
    def render_submit(self, scene: Scene, color_format: str = COLOR_FORMAT) -> PendingFrame:
        """``render`` up to the submit: the returned frame's ``result()`` is the image."""
        return self.render_outputs_submit(scene, ("color",), color_format, pick="color")

    OUTPUTS = ("color", "coverage", "depth", "normal", "ids")
    HOST_IMAGES = {"color": "image", "coverage": "coverage", "depth": "linear_depth",
                   "normal": "normals", "ids": "object_ids",
                   "marks": "reshade_marks"}   # each output's host image
    # diagnostics beside OUTPUTS: "marks", selective shading's marked pixels ((H, W, 4)
    # uint8: r 255 where marked, g the MSAA samples' spread, b the departure from the
    # neighbours, 0..1 as 0..255), for a scene with selective shading on
    DIAGNOSTICS = ("marks",)

    @_gpu_faults
    def render_outputs(self, scene: Scene, outputs: Sequence[str] = ("color",),
                       color_format: str = COLOR_FORMAT) -> dict[str, np.ndarray]:
        """Render ``scene`` offscreen producing only ``outputs`` (any of color, coverage,
        depth, normal, ids); returns {name: array}: color (H, W, 4) uint8 (float32 with
        FLOAT_FORMAT; its alpha is the coverage when coverage is asked for), coverage
        (H, W) float32 in [0, 1], depth (H, W) float32 linear eye-space depth (inf where
        empty), normal (H, W, 3) float32 camera-space unit normals (0 where empty), ids
        (H, W) uint16: i + 1 where scene object i shows, 0 where none does."""
        return self.render_outputs_submit(scene, outputs, color_format).result()

    @_gpu_faults
    def render_outputs_submit(self, scene: Scene, outputs: Sequence[str] = ("color",),
                              color_format: str = COLOR_FORMAT, *,
                              pick: str | None = None) -> PendingFrame:
        """``render_outputs`` up to the submit: the returned frame's ``result()`` is the
        {name: array} dict (only output ``pick`` when given)."""
        wanted = tuple(outputs)
        unknown = [o for o in wanted if o not in self.OUTPUTS + self.DIAGNOSTICS]
        if "marks" in wanted and not getattr(scene, "selective", 0):
            raise BadInputError("output marks: the scene has selective shading off")
        if unknown or not wanted:
            raise BadInputError(f"outputs must be some of {', '.join(self.OUTPUTS)}, got "
                                f"{', '.join(map(repr, unknown)) or 'none'}")
        if color_format not in PIXEL or (color_format not in MSAA_FORMATS and scene.msaa != 1):
            raise BadInputError(f"render target {color_format!r} with msaa {scene.msaa}: use "
                                f"{' or '.join(MSAA_FORMATS)}, or {FLOAT_FORMAT} with msaa 1")
        output = Output(color_format, readback=True, color="color" in wanted,
                        coverage="coverage" in wanted, depth="depth" in wanted,
                        normal="normal" in wanted, ids="ids" in wanted,
                        marks="marks" in wanted)
        run = self._submit(scene, output, {})
        self.counters["frames"] += 1
        names = {name: self.HOST_IMAGES[name] for name in wanted}
        if pick is not None:
            return PendingFrame(self, run, lambda got: got[names[pick]])
        return PendingFrame(self, run, lambda got: {n: got[h] for n, h in names.items()})

    @_gpu_faults
    def render_to(self, scene: Scene, color_view: wgpu.GPUTextureView,
                  color_format: str) -> Plan:
        """Render ``scene`` into ``color_view`` (a window's current texture, of
        ``color_format``); nothing is read back. Returns the plan it ran."""
        self._frame(scene, Output(color_format, readback=False), {"color": color_view})
        return self.last_plan


_default_renderer: Renderer | None = None


DRAW_CHUNK_ENV = "WGPU_TEX_DRAW_CHUNK"    # triangles; 0: never cut (overrides "auto")


def _auto_draw_chunk(gpu) -> int | None:
    """``draw_chunk="auto"``: ``WGPU_TEX_DRAW_CHUNK`` if set (0: none), else
    ``SOFTWARE_DRAW_CHUNK`` on a CPU adapter and none on a GPU."""
    raw = os.environ.get(DRAW_CHUNK_ENV, "").strip()
    if raw:
        try:
            value = int(raw)
        except ValueError:
            raise BadInputError(f"{DRAW_CHUNK_ENV} must be a number of triangles (0: draws "
                                f"are never cut), not {raw!r}") from None
        if value < 0:
            raise BadInputError(f"{DRAW_CHUNK_ENV} must be 0 or more, not {value}")
        return value or None
    return SOFTWARE_DRAW_CHUNK if gpu.adapter_type.upper() == "CPU" else None


def _native():
    """wgpu-py's wgpu-native bindings (its function table and cffi), for the two calls its
    public API lacks (a submission's index, a poll that waits for one); None elsewhere."""
    try:
        from wgpu.backends.wgpu_native._api import ffi, libf
    except ImportError:
        return None
    return libf, ffi


def default_renderer() -> Renderer:
    """The process-wide renderer of the API and the command line (made on first use)."""
    global _default_renderer
    if _default_renderer is None:
        _default_renderer = Renderer()
    return _default_renderer
