"""Texture work done on the GPU rather than uploaded: a procedural volume written by its
compute shader, box-filtered mip chains (one compute pass per level, 2D and 3D), and
reading a texture's level 0 back to the host.

What to generate comes as plain data (``wgpu_tex.scene.textures.GeneratedTexels``: the
shader's entry point, the lattice values and their layout); the arithmetic is the
shaders' (``wgsl/solids_gen.wgsl``, ``wgsl/mip_gen.wgsl``), which follow the CPU's formulas term
for term. The textures made here are rgba8unorm with storage binding (every level a
compute pass writes) beside the sampled and copy usages.
"""
from __future__ import annotations

import numpy as np

from wgpu_tex.errors import BadInputError, GPUError

SOLID_SHADER = "solids_gen.wgsl"
MIP_SHADER = "mip_gen.wgsl"
WORKGROUP = 4                 # both shaders: @workgroup_size(4, 4, 4)
MAX_LAYERS = 12               # solids_gen.wgsl's Params.layers

# mip_gen.wgsl's declarations for a 2D texture, in place of its 3D block
_MIP_2D = """// -- dimension --
@group(0) @binding(1) var src: texture_2d<f32>;
@group(0) @binding(2) var chain: texture_storage_2d<rgba32float, write>;
@group(0) @binding(3) var level: texture_storage_2d<rgba8unorm, write>;
fn src_load(p: vec3u) -> vec4f { return textureLoad(src, p.xy, 0); }
fn dst_store(p: vec3u, v: vec4f, stored: vec4f) {
    textureStore(chain, p.xy, v);
    textureStore(level, p.xy, stored);
}
// -- end dimension --"""


def mip_source(dimension: str) -> str:
    """mip_gen.wgsl for 3D textures, or with the 2D declarations for 2D ones."""
    import re
    from wgpu_tex.gpu.shaders import shader_source
    src, _ = shader_source(MIP_SHADER, with_common=False)
    if dimension == "3d":
        return src
    out, n = re.subn(r"// -- dimension --.*?// -- end dimension --", lambda m: _MIP_2D, src,
                     flags=re.S)
    if n != 1:
        raise GPUError(f"{MIP_SHADER}: expected one '// -- dimension --' block, found {n}")
    return out


def level_sizes(size: tuple, levels: int) -> list[tuple]:
    """(w, h, d) of each of ``levels`` levels (WebGPU's: each axis max(1, n // 2))."""
    out = [tuple(int(s) for s in size)]
    for _ in range(levels - 1):
        out.append(tuple(max(1, s // 2) for s in out[-1]))
    return out


def level_count(size: tuple, dimension: str) -> int:
    """The full chain's length down to 1 texel on every axis."""
    longest = max(size[:3] if dimension == "3d" else size[:2])
    return int(longest).bit_length()


def create_texture(device, label: str, size: tuple, dimension: str, levels: int,
                   fmt: str = "rgba8unorm"):
    """A texture compute passes write (storage) and draws sample, copyable both ways."""
    import wgpu
    U = wgpu.TextureUsage
    return device.create_texture(
        label=label, size=size, dimension=dimension, format=fmt, mip_level_count=levels,
        usage=U.TEXTURE_BINDING | U.STORAGE_BINDING | U.COPY_DST | U.COPY_SRC)


def _groups(size: tuple) -> tuple:
    return tuple(-(-int(s) // WORKGROUP) for s in size)


def _pipeline(r, key: tuple, make):
    if key not in r._pipelines:
        r._pipelines[key] = make()
        r.counters["pipelines_created"] += 1
        r.counters[f"pipelines_created.{key[0]}"] += 1
    return r._pipelines[key]


def check_size(device, size: tuple, dimension: str, what: str) -> None:
    """Refuse a texture over the device's limit per side, naming the limit."""
    key = f"max-texture-dimension-{dimension}"
    limit = dict(device.limits).get(key, 2048 if dimension == "3d" else 8192)
    if max(size) > limit:
        w, h, d = size
        raise BadInputError(f"{what} is {w}x{h}x{d}, over this device's {dimension} limit "
                            f"of {limit} texels per side")


def encode_solid(r, enc, gen, gtex) -> None:
    """Record the compute pass writing level 0 of ``gtex`` with generator ``gen`` (its
    ``entry_point``, ``size`` (X, Y, Z), ``lattice`` flat float32, ``layers`` rows of
    (offset, nx, ny, nz))."""
    import wgpu
    B = wgpu.BufferUsage
    layers = np.asarray(gen.layers, np.uint32).reshape(-1, 4)
    if len(layers) > MAX_LAYERS:
        raise BadInputError(f"{gen.entry_point}: at most {MAX_LAYERS} lattices, got {len(layers)}")
    uniform = np.zeros((1 + MAX_LAYERS, 4), np.uint32)
    uniform[0, :3] = gen.size
    uniform[0, 3] = max(gen.size)
    uniform[1:1 + len(layers)] = layers
    device = r.device

    def make():
        module = r.shader_module(SOLID_SHADER, with_common=False)
        return device.create_compute_pipeline(label=gen.entry_point, layout="auto",
                                              compute={"module": module,
                                                       "entry_point": gen.entry_point})
    pipe = _pipeline(r, ("solid", gen.entry_point), make)
    lattice = np.ascontiguousarray(gen.lattice, np.float32)
    bg = device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=[
        {"binding": 0, "resource": {"buffer": r.buffer(uniform, B.UNIFORM)}},
        {"binding": 1, "resource": {"buffer": r.buffer(lattice, B.STORAGE)}},
        {"binding": 2, "resource": gtex.create_view(base_mip_level=0, mip_level_count=1)}])
    cp = enc.begin_compute_pass(label=f"{gen.entry_point} volume")
    cp.set_pipeline(pipe)
    cp.set_bind_group(0, bg)
    cp.dispatch_workgroups(*_groups(gen.size))
    cp.end()
    r.counters["compute_passes"] += 1
    r.counters["passes_encoded"] += 1
    r.counters["volumes_generated"] += 1


def _mip_pipeline(r, dimension: str):
    import wgpu
    device = r.device
    S = wgpu.ShaderStage

    def make():
        module = device.create_shader_module(label=f"mip {dimension}",
                                             code=mip_source(dimension))
        r.counters["shader_modules"] += 1
        layout = device.create_bind_group_layout(entries=[
            {"binding": 0, "visibility": S.COMPUTE, "buffer": {"type": "uniform"}},
            {"binding": 1, "visibility": S.COMPUTE,
             "texture": {"sample_type": "unfilterable-float", "view_dimension": dimension}},
            {"binding": 2, "visibility": S.COMPUTE,
             "storage_texture": {"access": "write-only", "format": "rgba32float",
                                 "view_dimension": dimension}},
            {"binding": 3, "visibility": S.COMPUTE,
             "storage_texture": {"access": "write-only", "format": "rgba8unorm",
                                 "view_dimension": dimension}}])
        pipe = device.create_compute_pipeline(
            label=f"mip {dimension}", layout=device.create_pipeline_layout(bind_group_layouts=[layout]),
            compute={"module": module, "entry_point": "cs_mip"})
        pipe.wgpu_tex_layout = layout
        return pipe
    return _pipeline(r, ("mip", dimension), make)


def encode_mips(r, enc, gtex, size: tuple, dimension: str, levels: int) -> None:
    """Record one compute pass per level 1.. ``levels``-1 of ``gtex`` (level 0 written):
    the box filter of ``wgsl/mip_gen.wgsl``, each level from the float level before it (kept
    in a scratch rgba32float chain, as the CPU keeps its float32 one)."""
    import wgpu
    if levels < 2:
        return
    sizes = level_sizes(size, levels)
    pipe = _mip_pipeline(r, dimension)
    chain = create_texture(r.device, "mip chain (float)", sizes[1], dimension, levels - 1,
                           "rgba32float")
    B = wgpu.BufferUsage

    def view(tex, level):
        return tex.create_view(base_mip_level=level, mip_level_count=1)
    for k in range(1, levels):
        src_size, dst_size = sizes[k - 1], sizes[k]
        params = np.array([*src_size, 1 if k == 1 else 0, *dst_size, 0], np.uint32)
        bg = r.device.create_bind_group(layout=pipe.wgpu_tex_layout, entries=[
            {"binding": 0, "resource": {"buffer": r.buffer(params, B.UNIFORM)}},
            {"binding": 1, "resource": view(gtex, 0) if k == 1 else view(chain, k - 2)},
            {"binding": 2, "resource": view(chain, k - 1)},
            {"binding": 3, "resource": view(gtex, k)}])
        cp = enc.begin_compute_pass(label=f"mip level {k}")
        cp.set_pipeline(pipe)
        cp.set_bind_group(0, bg)
        cp.dispatch_workgroups(*_groups(dst_size))
        cp.end()
        r.counters["compute_passes"] += 1
        r.counters["passes_encoded"] += 1
    r.counters["mip_chains_generated"] += 1


def read_slabs(r, gtex, size: tuple, max_bytes: int = 8 << 20):
    """Level 0 of a 3D rgba8unorm texture, a slab of z slices at a time: yields uint8
    (d, H, W, 4) arrays, front to back, each read back through a buffer of at most about
    ``max_bytes`` (one slice if a slice is larger), so that the host holds one slab and
    never the whole volume."""
    import wgpu
    w, h, d = size
    row = -(-4 * w // 256) * 256
    step = max(1, min(d, max_bytes // (row * h)))
    buf = r.device.create_buffer(size=row * h * step,
                                 usage=wgpu.BufferUsage.COPY_DST | wgpu.BufferUsage.MAP_READ)
    try:
        for z0 in range(0, d, step):
            n = min(step, d - z0)
            enc = r.device.create_command_encoder()
            enc.copy_texture_to_buffer(
                {"texture": gtex, "mip_level": 0, "origin": (0, 0, z0)},
                {"buffer": buf, "offset": 0, "bytes_per_row": row, "rows_per_image": h},
                (w, h, n))
            r.device.queue.submit([enc.finish()])
            buf.map_sync(wgpu.MapMode.READ, 0, row * h * n)
            data = np.frombuffer(buf.read_mapped(0, row * h * n, copy=False), np.uint8)
            out = data.reshape(n, h, row)[:, :, :4 * w].reshape(n, h, w, 4).copy()
            del data                        # the view of the mapping goes before the unmap
            buf.unmap()
            r.counters["bytes_read_back"] += out.nbytes
            yield out
    finally:
        buf.destroy()


def read_level(r, gtex, size: tuple, level: int = 0, region: tuple | None = None) -> np.ndarray:
    """A copy of one level of an rgba8unorm texture: uint8 (D, H, W, 4) for 3D sizes (the
    depth axis dropped for a 2D texture: (H, W, 4)); ``region`` (w, h, d) from the origin
    only (a benchmark waits for the GPU by reading one texel)."""
    import wgpu
    w, h, d = region or level_sizes(size, level + 1)[level]
    row = -(-4 * w // 256) * 256
    buf = r.device.create_buffer(size=row * h * d,
                                 usage=wgpu.BufferUsage.COPY_DST | wgpu.BufferUsage.MAP_READ)
    enc = r.device.create_command_encoder()
    enc.copy_texture_to_buffer({"texture": gtex, "mip_level": level, "origin": (0, 0, 0)},
                               {"buffer": buf, "offset": 0, "bytes_per_row": row,
                                "rows_per_image": h}, (w, h, d))
    r.device.queue.submit([enc.finish()])
    buf.map_sync(wgpu.MapMode.READ)
    data = np.frombuffer(buf.read_mapped(), np.uint8).reshape(d, h, row)[:, :, :4 * w]
    out = data.reshape(d, h, w, 4).copy()
    buf.unmap()
    r.counters["bytes_read_back"] += out.nbytes
    return out if gtex.dimension == "3d" else out[0]
