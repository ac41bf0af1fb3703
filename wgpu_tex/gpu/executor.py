"""Runs a compiled plan: one step per pass kind, in the plan's order, on one encoder.

Each pass kind of ``wgpu_tex.graph`` has a step here. Queue work (texture and mesh
uploads, uniform writes) happens as its pass runs; encoder work (compute passes, the
render pass, resolve, the readback copy) is recorded in order and submitted once at the
end (:func:`submit`), each readback's map asked for right then; :func:`collect` (later,
after other frames were submitted if the caller likes) waits for the maps, copies the
images out, gives the readback buffers back and runs the host passes (coverage, depth,
normals: arithmetic on what came back), in plan order. Consecutive draws into the same
attachments share one wgpu render pass: the first clears, and a resolve pass that reads
its colour attachment becomes that render pass's resolve target (WebGPU resolves at the
end of a render pass); the depth is kept only if a later pass reads it. Nothing here
names a technique: the techniques' data (``wgpu_tex.techniques``) says what to bind.
"""
from __future__ import annotations

import numpy as np

from wgpu_tex import techniques
from wgpu_tex.errors import BadInputError, GPUError
from wgpu_tex.gpu import descriptors, uniforms
from wgpu_tex.gpu.targets import TIMESTAMP_BYTES, read_image, start_map
from wgpu_tex.scene import geometry

DRAW_SLOT, COMPUTE_SLOT = 0, 1    # PassTimer slots
# a draw cut into pieces (Renderer.draw_chunk) is cut into at most this many: each piece's
# submit costs a render pass and a wait, and past about this many the binned triangles of
# two pieces in flight are a small share of what the mesh's own arrays hold
MAX_DRAW_PIECES = 16
AUX_ATTRIBUTES = ("position", "normal")   # what wgsl/aux.wgsl takes
RENDER_KINDS = ("draw", "draw-aux", "clear")  # recorded into the open render pass
QUEUE_KINDS = ("make-texture", "upload-texture", "upload-mesh", "frame-uniforms")
HOST_KINDS = ("coverage", "linear-depth", "normals")     # run on the host after the submit
# the object-id output: its draws go into the open render pass, its channel pick on the host
RENDER_KINDS += ("draw-ids",)
HOST_KINDS += ("object-ids",)


class FrameRun:
    """The state of one plan's execution: the encoder, the open render pass, the
    textures the passes produced (by resource name), and the outputs."""

    def __init__(self, renderer, plan, scene, view, external: dict):
        self.r = renderer
        self.plan, self.scene, self.view = plan, scene, view
        self.external = external
        self.encoder = renderer.device.create_command_encoder()
        self.textures: dict[str, object] = {}
        self.render_pass = None
        self.pass_writes = None
        self.resolved: set = set()
        self.cleared: set = set()
        self.timed: list[int] = []
        self.timestamps = renderer.timer is not None and bool(plan.find("readback"))
        self.readbacks: list[tuple] = []     # (buffer, bytes per row, host image, timestamps)
        self.mappings: list = []             # each readback's map promise, after the submit
        self.host: list[tuple] = []          # (index, pass) of the host passes, run by collect
        self.outputs: dict[str, object] = {}
        self.in_flight = None                # the last piece of a cut draw submitted
        self.pieces_submitted = 0
        renderer.counters["frame_runs"] += 1
        self.serial = renderer.counters["frame_runs"]

    def view_of(self, attachment):
        if attachment.name in self.external:
            return self.external[attachment.name]
        return self.r.targets.texture(attachment)[1]

    def end_render_pass(self):
        if self.render_pass is not None:
            self.render_pass.end()
            self.render_pass = self.pass_writes = None

    def split(self, p, index, last: bool):
        """End the open render pass and submit what is recorded; wait for the submit
        before it (so that at most two pieces of a draw are in flight, and the device
        draws one while the next is recorded and set up); open a render pass of ``p``'s
        attachments in a new encoder, which loads what the last one stored (an indexed
        draw cut into pieces: ``indexed_draws``), and resolves its samples only if it
        draws the ``last`` piece (a later draw into it resolves them again anyway)."""
        self.end_render_pass()
        submitted = self.r.submit_for_index([self.encoder.finish()])
        if self.pieces_submitted:
            self.r.wait_for(self.in_flight)
        self.in_flight = submitted
        self.pieces_submitted += 1
        self.encoder = self.r.device.create_command_encoder()
        self.r.counters["draw_submits"] += 1
        return _render_pass(self, p, index, resolve=last)


STEPS = {}


def step(kind: str):
    def register(fn):
        STEPS[kind] = fn
        return fn
    return register


def execute(renderer, plan, scene, view, external: dict | None = None) -> dict:
    """Run ``plan`` for ``scene`` seen as ``view``; returns the host outputs by name.
    ``external`` maps attachment names to views supplied by the caller (a window)."""
    return collect(submit(renderer, plan, scene, view, external))


def submit(renderer, plan, scene, view, external: dict | None = None) -> FrameRun:
    """Record ``plan``'s GPU work, submit it and ask for its readbacks' maps; the frame's
    outputs come from :func:`collect` of the returned run. The host passes read only
    what came back and ``view``, so the scene may change in between."""
    run = FrameRun(renderer, plan, scene, view, dict(external or {}))
    for index, p in enumerate(plan.order):
        fn = STEPS.get(p.kind)
        if fn is None:
            raise GPUError(f"pass {p.name!r} has kind {p.kind!r}, which no executor step runs")
        if p.kind in HOST_KINDS:
            run.host.append((index, p))
            continue
        if p.kind not in RENDER_KINDS and p.kind not in QUEUE_KINDS:
            run.end_render_pass()
        fn(run, p, index)
    run.end_render_pass()
    if run.readbacks and run.timed:     # the timestamps travel behind the first image
        buf, row, image, _ = run.readbacks[0]
        for slot in run.timed:
            renderer.timer.resolve(run.encoder, slot)
            renderer.timer.copy(run.encoder, slot, buf, row * image.size[1])
    renderer.device.queue.submit([run.encoder.finish()])
    run.encoder = None
    run.mappings = [start_map(rb[0]) for rb in run.readbacks]
    return run


def collect(run: FrameRun) -> dict:
    """The outputs of a :func:`submit`-ted frame: its images read back (waiting for the
    GPU if need be; its readback buffers given back) and its host passes run."""
    try:
        for k, (readback, mapping) in enumerate(zip(run.readbacks, run.mappings)):
            _map_readback(run, *readback, mapping, timed=run.timed if k == 0 else ())
    finally:
        for buf, row, image, timestamps in run.readbacks:
            if buf.map_state == "mapped":
                buf.unmap()
            if buf.map_state == "unmapped":
                run.r.targets.release(image, timestamps, buf, row)
        run.readbacks, run.mappings = [], []
    for index, p in run.host:
        STEPS[p.kind](run, p, index)
    return run.outputs


def _map_readback(run, buf, row, image, timestamps, mapping, timed=()):
    img, mem = read_image(buf, row, image, mapping)
    if timed:
        passes = run.r.timer.read(mem, row * image.size[1], timed)
        run.r.last_gpu_passes = passes
        run.r.last_gpu_ms = sum(passes.values())
    del mem
    buf.unmap()
    run.outputs[image.name] = img


# -- queue work ---------------------------------------------------------------------
def _texture(run, p, tex, mips: bool = False):
    """Make ``tex``: its level 0, and its other levels too with ``mips`` (else a mip-chain
    pass after this one makes those it left pending)."""
    run.textures[p.writes[0].name] = run.r.texture_state(tex, run.encoder, mips=mips)


@step("make-texture")
def _make_texture(run, p, index):
    """A default texture, whole (it has no mip-chain pass of its own)."""
    _texture(run, p, techniques.default_texture(p.subject), mips=True)


@step("upload-texture")
def _upload_texture(run, p, index):
    _texture(run, p, run.scene.objects[p.subject].texture)


@step("upload-mesh")
def _upload_mesh(run, p, index):
    obj = run.scene.objects[p.subject]
    if obj.mesh is None:
        raise BadInputError(f"object {p.subject} ({obj.technique}) has no mesh")
    run.r.mesh_geometry(obj.mesh, geometry.prepared(obj.mesh), run.r.object_state(obj))


@step("frame-uniforms")
def _frame_uniforms(run, p, index):
    run.r.write_uniform(run.r.frame_uniforms,
                        uniforms.frame_bytes(run.view.gpu_camera, run.scene.light), "frame")


# -- encoder work -------------------------------------------------------------------
@step("generate-texture")
def _generate_texture(run, p, index):
    """The object's texture written by its compute shader (when not made already)."""
    _texture(run, p, run.scene.objects[p.subject].texture)


@step("mip-chain")
def _mip_chain(run, p, index):
    """One compute pass per level of the texture the pass reads, when they are still to
    be made (uploaded levels, or ones made by an earlier frame: nothing to do)."""
    st = run.textures[p.reads[0].name]
    run.r.make_mips(st, run.encoder)
    run.textures[p.writes[0].name] = st


@step("compute")
def _compute(run, p, index):
    """The object's compute stage, sized for this view; skipped when the geometry it
    would make is what the object's buffers hold."""
    obj = run.scene.objects[p.subject]
    stage = techniques.get(obj.technique).compute
    st = run.r.object_state(obj)
    dispatch = stage.plan(obj.params, run.r.device.limits,
                          run.view.objects[p.subject].pixels_per_unit)
    if st.geometry_key == ("compute", dispatch.key):
        return
    slot = COMPUTE_SLOT if run.timestamps else None
    run.r.encode_compute(run.encoder, stage, dispatch, st, slot)
    if slot is not None:
        run.timed.append(slot)


def _render_pass(run, p, index, resolve: bool = True):
    """The render pass ``p`` records into: the open one if it has ``p``'s attachments,
    else a new one (clearing what this frame has not drawn into yet), which resolves its
    colour where the plan has a resolve pass of it, unless ``resolve`` is False."""
    if run.render_pass is not None and run.pass_writes == p.writes:
        return run.render_pass
    run.end_render_pass()
    color, depth = p.writes
    resolve = (next((q for q in run.plan.find("resolve") if q.reads[0] == color), None)
               if resolve else None)
    # a renderer that cuts big draws into submits keeps the depth for the next piece (on
    # the software adapters it cuts on, the depth is in host memory either way)
    keep_depth = (run.r.draw_chunk is not None or
                  any(depth in q.reads for q in _after_render_pass(run.plan.order, index)))
    attach = {"view": run.view_of(color),
              "resolve_target": run.view_of(resolve.writes[0]) if resolve else None,
              "clear_value": color.clear,
              "load_op": "load" if color in run.cleared else "clear", "store_op": "store"}
    depth_attach = {"view": run.view_of(depth), "depth_clear_value": 1.0,
                    "depth_load_op": "load" if depth in run.cleared else "clear",
                    "depth_store_op": "store" if keep_depth else "discard"}
    timing = {}
    if run.timestamps and DRAW_SLOT not in run.timed:
        timing = {"timestamp_writes": run.r.timer.writes(DRAW_SLOT)}
        run.timed.insert(0, DRAW_SLOT)
    run.render_pass = run.encoder.begin_render_pass(
        color_attachments=[attach], depth_stencil_attachment=depth_attach, **timing)
    run.pass_writes = p.writes
    run.cleared.update((color, depth))
    if resolve is not None:
        run.resolved.add(resolve.name)
    run.r.counters["passes_encoded"] += 1
    return run.render_pass


def _after_render_pass(order, index):
    """The passes after the render pass that the pass at ``index`` opens: it spans the
    following draws into the same attachments and any queue work between them."""
    writes = order[index].writes
    end = index + 1
    while end < len(order) and (order[end].kind in QUEUE_KINDS or
                                (order[end].kind in RENDER_KINDS and order[end].writes == writes)):
        end += 1
    return order[end:]


@step("clear")
def _clear(run, p, index):
    _render_pass(run, p, index)


def _draw_object(run, p, index, pipeline, group1, attributes, lacks: str):
    """Record one object's draw of pass ``p``: its Object uniform (written only when it
    changed), ``pipeline``, bind groups (frame, ``group1``, object), the vertex buffers of
    ``attributes`` in location order, and the indexed draw."""
    r, scene = run.r, run.scene
    obj = scene.objects[p.subject]
    tech = techniques.get(obj.technique)
    st = r.object_state(obj)
    rp = _render_pass(run, p, index)
    ov = run.view.objects[p.subject]
    r.write_uniform(st.uniform, uniforms.object_bytes(obj, tech, st.unit_box, run.view.gpu_camera,
                                                      scene.light, (ov.rotation, ov.offset, ov.scale),
                                                      st.box, st.plan),
                    "object")
    for attr in attributes:
        if attr not in st.buffers:
            raise BadInputError(f"{lacks} per-vertex {attr}s, which object {p.subject} "
                                f"({tech.name}) lacks")
    indexed_draws(run, p, index, rp, pipeline, (r.frame_uniforms.bind_group, group1,
                                                st.uniform.bind_group),
                  [st.buffers[attr] for attr in attributes], st)


def _bind(rp, pipeline, groups, vertex_buffers, st):
    rp.set_pipeline(pipeline)
    for k, group in enumerate(groups):
        rp.set_bind_group(k, group)
    for loc, buf in enumerate(vertex_buffers):
        rp.set_vertex_buffer(loc, buf)
    rp.set_index_buffer(st.buffers["index"], "uint32")


def indexed_draws(run, p, index, rp, pipeline, groups, vertex_buffers, st, first_instance=0):
    """Bind and draw ``st``'s triangles in render pass ``rp`` of pass ``p``: one draw, or,
    in the object's first frame when the renderer cuts draws (``Renderer.draw_chunk``;
    renderer.SOFTWARE_DRAW_CHUNK says why the first only) and this one is bigger, pieces
    of ``draw_chunk`` triangles (more where that would make over ``MAX_DRAW_PIECES``),
    each submitted (at most two in flight: :meth:`FrameRun.split`) before the next is
    recorded into a render pass that loads what the last one stored. The pieces draw the
    triangles in their order, with the same depth test and blending: the same pixels."""
    chunk = run.r.draw_chunk
    count = st.index_count
    if st.cut_frame is None:
        st.cut_frame = run.serial          # the object's first frame (all its draws in it)
    if chunk is None or run.timestamps or st.cut_frame != run.serial:
        step = count
    else:       # pieces of draw_chunk triangles, or more where that would make too many
        step = 3 * max(chunk, -(-count // (3 * MAX_DRAW_PIECES)))
    for first in range(0, count, step):
        if first:
            rp = run.split(p, index, last=first + step >= count)
        _bind(rp, pipeline, groups, vertex_buffers, st)
        rp.draw_indexed(min(step, count - first), 1, first, 0, first_instance)
    if count > step:
        run.r.counters["draw_chunks"] += -(-count // step)


def _culls(run, p) -> bool:
    """Whether the draw of pass ``p`` culls back faces: its object's view says none can
    show (``ObjectView.cull_back_faces``) and the renderer culls at all."""
    return run.r.cull_back_faces and run.view.objects[p.subject].cull_back_faces


@step("draw")
def _draw(run, p, index):
    """One object with its technique's pipeline, reading the texture its pass names."""
    scene = run.scene
    obj = scene.objects[p.subject]
    tech = techniques.get(obj.technique)
    texture = next(res for res in p.reads if res.name in run.textures)
    constants = descriptors.draw_constants(tech, obj.params, scene.light)
    color = p.writes[0]
    pipeline = run.r.pipeline(tech, color.samples, constants, color.format,
                              tech.entry_points_for(obj.params),
                              _culls(run, p))
    _draw_object(run, p, index, pipeline, run.textures[texture.name].bind_group,
                 tech.attributes, f"the {tech.name} technique needs")
    run.r.counters["draws"] += 1


@step("resolve")
def _resolve(run, p, index):
    """Done by the render pass that drew the source, if it did; else a render pass that
    only loads the samples and resolves them."""
    if p.name in run.resolved:
        return
    src, dst = p.reads[0], p.writes[0]
    rp = run.encoder.begin_render_pass(color_attachments=[{
        "view": run.view_of(src), "resolve_target": run.view_of(dst),
        "load_op": "load", "store_op": "store"}])
    rp.end()
    run.r.counters["passes_encoded"] += 1


@step("readback")
def _readback(run, p, index):
    color, image = p.reads[0], p.writes[0]
    if color.name in run.external:
        raise GPUError(f"pass {p.name!r} cannot read back the caller's {color.name}")
    tex = run.r.targets.texture(color)[0]
    timestamps = run.r.timer is not None and not run.readbacks
    buf, row = run.r.targets.readback(image, timestamps)
    w, h = image.size
    run.encoder.copy_texture_to_buffer(
        {"texture": tex, "mip_level": 0, "origin": (0, 0, 0)},
        {"buffer": buf, "offset": 0, "bytes_per_row": row, "rows_per_image": h}, (w, h, 1))
    run.readbacks.append((buf, row, image, timestamps))


@step("draw-aux")
def _draw_aux(run, p, index):
    """One object into the aux attachments: its normal and its camera-aligned z, with the
    engine's aux shader, or its technique's aux entry points where it has them (a
    surface the draw changes, such as a cut's cap)."""
    obj = run.scene.objects[p.subject]
    tech = techniques.get(obj.technique)
    own = tech.aux_entry_points(obj.params) if tech.aux_entry_points else None
    pipeline = run.r.aux_pipeline(p.writes[0].format, tech if own else None, own,
                                  tech.constants_for(obj.params) if own else {},
                                  _culls(run, p))
    _draw_object(run, p, index, pipeline, run.r.empty_bind_group,
                 AUX_ATTRIBUTES, "depth and normal outputs need")
    run.r.counters["draws.aux"] += 1


# -- host work after the submit -----------------------------------------------------
@step("coverage")
def _coverage(run, p, index):
    """The colour image's alpha (cleared to 0, 1 where drawn, resolved: coverage)."""
    img = run.outputs[p.reads[0].name]
    alpha = img[..., 3]
    run.outputs[p.writes[0].name] = (alpha.astype(np.float32) / 255.0 if alpha.dtype == np.uint8
                                     else np.clip(alpha, 0.0, 1.0).astype(np.float32))


def _aux_covered(aux):
    return np.any(aux[..., :3] != 0.0, axis=-1)


@step("linear-depth")
def _linear_depth(run, p, index):
    """Eye-space depth along the view axis: the eye's distance minus the camera-aligned
    z; inf where no object is."""
    aux = run.outputs[p.reads[0].name]
    depth = ((np.float64(run.view.gpu_camera.distance) - aux[..., 3]) * run.view.unit
             ).astype(np.float32)
    depth[~_aux_covered(aux)] = np.inf
    run.outputs[p.writes[0].name] = depth


@step("normals")
def _normals(run, p, index):
    """Camera-space unit normals; zero where no object is."""
    aux = run.outputs[p.reads[0].name]
    n = aux[..., :3].astype(np.float32)
    run.outputs[p.writes[0].name] = np.where(_aux_covered(aux)[..., None], n, 0.0).astype(np.float32)


# -- the object-id output ------------------------------------------------------------
@step("draw-ids")
def _draw_ids(run, p, index):
    """One object into the id attachment: its id (object i: i + 1) is its draw's first
    instance, which the engine's ids shader writes (positions only), or the OBJECT_ID
    override of its technique's ids entry points where it has them (a cut model)."""
    r = run.r
    obj = run.scene.objects[p.subject]
    tech = techniques.get(obj.technique)
    st = r.object_state(obj)
    rp = _render_pass(run, p, index)
    ov = run.view.objects[p.subject]
    r.write_uniform(st.uniform, uniforms.object_bytes(obj, tech, st.unit_box, run.view.gpu_camera,
                                                      run.scene.light, (ov.rotation, ov.offset, ov.scale),
                                                      st.box, st.plan),
                    "object")
    own = tech.ids_entry_points(obj.params) if tech.ids_entry_points else None
    if own:      # the technique's own: where its draw discards (a cut), so do its ids
        constants = {**tech.constants_for(obj.params), "OBJECT_ID": p.subject + 1}
        pipeline = r.ids_pipeline(p.writes[0].format, _culls(run, p), tech, own, constants)
    else:
        pipeline = r.ids_pipeline(p.writes[0].format, _culls(run, p))
    attributes = AUX_ATTRIBUTES if own else ("position",)
    for attr in attributes:
        if attr not in st.buffers:
            raise BadInputError(f"object ids need per-vertex {attr}s, which object "
                                f"{p.subject} ({tech.name}) lacks")
    indexed_draws(run, p, index, rp, pipeline, (r.frame_uniforms.bind_group, r.empty_bind_group,
                                                st.uniform.bind_group),
                  [st.buffers[attr] for attr in attributes], st, first_instance=p.subject + 1)
    r.counters["draws.ids"] += 1


@step("object-ids")
def _object_ids(run, p, index):
    """The id attachment's first channel: (H, W) uint16, 0 where no object is."""
    run.outputs[p.writes[0].name] = np.ascontiguousarray(run.outputs[p.reads[0].name][..., 0])


assert TIMESTAMP_BYTES >= 16 * 2  # two timed slots of (begin, end) u64 pairs fit
