"""The floor: the least a wgpu-py program does to draw the frames the benchmarks time.

One pipeline, one uniform (a model-view-projection matrix and the carve transform), one
texture with a linear sampler (clamp for 3D, repeat for 2D), indexed triangles with depth test into an
``rgba8unorm`` target (plus an MSAA target when ``msaa`` is 4), a copy into a mappable
buffer and the map/read/unmap. No lighting, no render graph, no caches to consult. A 3D
texture is sampled at ``tc = p * s + o`` computed in the vertex stage (the carve mapping);
a 2D texture at per-vertex texture coordinates (given, or the sphere-map normal lookup
``((1 + nx) / 2, (1 - ny) / 2)`` from the normals, as a mirror would use). A texture
given as a list of mip levels is sampled with linear mipmap filtering and ``lod_bias``
added to the hardware's level (what the renderer's shaders do).

It imports nothing from wgpu_tex (the script mode borrows wgpu_tex only to build the same
mesh and texture data the one-shot ``wgpu-tex render TECHNIQUE`` uses).

``floor_frame_times(...)`` times frames; ``Floor`` is the program as an object (the
benchmark harness interleaves its frames with the renderer's). As a script it renders one
frame and writes a PNG, for the cold-start comparison::

    python wgpu_tex/harness/floor.py --png x.png [--technique carve|mirror|torus] [--size 512] [--msaa 4]
"""
from __future__ import annotations

import argparse
import os
import struct
import sys
import time
import zlib

import numpy as np

_HEADER = """
override LOD_BIAS: f32 = 0.0;
struct U { mvp: mat4x4f, carve: vec4f };
@group(0) @binding(0) var<uniform> u: U;
@group(0) @binding(2) var samp: sampler;
"""
WGSL_3D = _HEADER + """
@group(0) @binding(1) var tex: texture_3d<f32>;
struct VO { @builtin(position) clip: vec4f, @location(0) tc: vec3f };
@vertex fn vs_main(@location(0) p: vec3f) -> VO {
    var o: VO;
    o.clip = u.mvp * vec4f(p, 1.0);
    o.tc = p * u.carve.w + u.carve.xyz;
    return o;
}
@fragment fn fs_main(i: VO) -> @location(0) vec4f {
    return vec4f(textureSampleBias(tex, samp, i.tc, LOD_BIAS).rgb, 1.0);
}
"""
WGSL_2D = _HEADER + """
@group(0) @binding(1) var tex: texture_2d<f32>;
struct VO { @builtin(position) clip: vec4f, @location(0) tc: vec2f };
@vertex fn vs_main(@location(0) p: vec3f, @location(1) uv: vec2f) -> VO {
    var o: VO;
    o.clip = u.mvp * vec4f(p, 1.0);
    o.tc = uv;
    return o;
}
@fragment fn fs_main(i: VO) -> @location(0) vec4f {
    return vec4f(textureSampleBias(tex, samp, i.tc, LOD_BIAS).rgb, 1.0);
}
"""


def _perspective(fovy_deg, aspect, near, far):
    f = 1.0 / np.tan(np.radians(fovy_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = far / (near - far), near * far / (near - far)
    m[3, 2] = -1.0
    return m


def default_mvp(positions, triangles, aspect=1.0, fovy=40.0) -> np.ndarray:
    """A camera on +z framing the referenced vertices' bounding sphere (centred)."""
    used = positions[np.unique(triangles)]
    lo, hi = used.min(0), used.max(0)
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-6)
    dist = radius * 1.05 / np.sin(np.radians(fovy) / 2)
    view = np.eye(4)
    view[:3, 3] = -(lo + hi) / 2
    view[2, 3] -= dist
    far = dist + 1.5 * radius
    return _perspective(fovy, aspect, max(dist - 1.5 * radius, far * 1e-4), far) @ view


def carve_vec(positions, triangles) -> np.ndarray:
    """(offset xyz, scale) with p * scale + offset = (p - lo) / max extent, over the
    referenced vertices."""
    used = positions[np.unique(triangles)]
    lo, hi = used.min(0).astype(np.float64), used.max(0).astype(np.float64)
    ext = float((hi - lo).max()) or 1.0
    return np.array([*(-lo / ext), 1.0 / ext])


def sphere_map_uv(normals) -> np.ndarray:
    n = np.asarray(normals, np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    return np.stack([0.5 + 0.5 * n[:, 0], 0.5 - 0.5 * n[:, 1]], 1).astype(np.float32)


def _rgba(texture) -> np.ndarray:
    t = np.asarray(texture, np.uint8)
    if t.shape[-1] == 3:
        t = np.concatenate([t, np.full(t.shape[:-1] + (1,), 255, np.uint8)], -1)
    return np.ascontiguousarray(t)


def timestamp_period(device) -> float:
    """Nanoseconds per timestamp tick (wgpu-py 0.32 has no wrapper; wgpu-native has
    ``wgpuQueueGetTimestampPeriod``); 1.0 when it cannot be read."""
    try:
        from wgpu.backends.wgpu_native._api import libf
        return float(libf.wgpuQueueGetTimestampPeriod(device.queue._internal)) or 1.0
    except Exception:
        return 1.0


def request_device():
    import wgpu
    adapter = wgpu.gpu.request_adapter_sync(power_preference="high-performance")
    feats = ["timestamp-query"] if "timestamp-query" in adapter.features else []
    return adapter.request_device_sync(required_features=feats)


class Floor:
    """The minimal program, built once: ``frame()`` draws and reads back one image."""

    def __init__(self, positions, normals, triangles, texture, size, msaa=1, *,
                 texcoords=None, mvp=None, device=None, timestamps=True, lod_bias=0.0):
        import wgpu
        self.device = dev = device or request_device()
        w, h = (size, size) if np.isscalar(size) else tuple(size)
        self.size = (int(w), int(h))
        positions = np.ascontiguousarray(positions, np.float32)
        triangles = np.ascontiguousarray(triangles, np.uint32)
        levels = [_rgba(t) for t in texture] if isinstance(texture, (list, tuple)) else [_rgba(texture)]
        tex = levels[0]
        is3d = tex.ndim == 4
        B, T = wgpu.BufferUsage, wgpu.TextureUsage
        self.vbufs = [dev.create_buffer_with_data(data=positions, usage=B.VERTEX)]
        layouts = [{"array_stride": 12, "step_mode": "vertex",
                    "attributes": [{"format": "float32x3", "offset": 0, "shader_location": 0}]}]
        if not is3d:
            uv = sphere_map_uv(normals) if texcoords is None else texcoords
            self.vbufs.append(dev.create_buffer_with_data(
                data=np.ascontiguousarray(uv, np.float32), usage=B.VERTEX))
            layouts.append({"array_stride": 8, "step_mode": "vertex",
                            "attributes": [{"format": "float32x2", "offset": 0, "shader_location": 1}]})
        self.ibuf = dev.create_buffer_with_data(data=triangles, usage=B.INDEX)
        self.count = triangles.size
        if is3d:
            d, th, tw = tex.shape[:3]
        else:
            (th, tw), d = tex.shape[:2], 1
        gtex = dev.create_texture(size=(tw, th, d), dimension="3d" if is3d else "2d",
                                  format="rgba8unorm", mip_level_count=len(levels),
                                  usage=T.TEXTURE_BINDING | T.COPY_DST)
        for level, img in enumerate(levels):
            lh, lw = img.shape[-3:-1]
            dev.queue.write_texture({"texture": gtex, "mip_level": level}, img,
                                    {"bytes_per_row": 4 * lw, "rows_per_image": lh},
                                    (lw, lh, img.shape[0] if is3d else 1))
        wrap = "clamp-to-edge" if is3d else "repeat"   # tiled 2D coordinates run past 1
        sampler = dev.create_sampler(mag_filter="linear", min_filter="linear", address_mode_u=wrap,
                                     address_mode_v=wrap, address_mode_w=wrap,
                                     mipmap_filter="linear" if len(levels) > 1 else "nearest")
        self.ubuf = dev.create_buffer(size=80, usage=B.UNIFORM | B.COPY_DST)
        self.carve = carve_vec(positions, triangles)
        self.set_mvp(default_mvp(positions, triangles, w / h) if mvp is None else mvp)
        module = dev.create_shader_module(code=WGSL_3D if is3d else WGSL_2D)
        self.pipeline = dev.create_render_pipeline(
            layout="auto",
            vertex={"module": module, "entry_point": "vs_main", "buffers": layouts,
                    "constants": {"LOD_BIAS": float(lod_bias)}},
            primitive={"topology": "triangle-list", "cull_mode": "none"},
            depth_stencil={"format": "depth32float", "depth_write_enabled": True,
                           "depth_compare": "less"},
            multisample={"count": msaa},
            fragment={"module": module, "entry_point": "fs_main", "constants": {"LOD_BIAS": float(lod_bias)},
                      "targets": [{"format": "rgba8unorm"}]})
        self.bind_group = dev.create_bind_group(
            layout=self.pipeline.get_bind_group_layout(0),
            entries=[{"binding": 0, "resource": {"buffer": self.ubuf}},
                     {"binding": 1, "resource": gtex.create_view()},
                     {"binding": 2, "resource": sampler}])
        self.color = dev.create_texture(size=(w, h, 1), format="rgba8unorm",
                                        usage=T.RENDER_ATTACHMENT | T.COPY_SRC)
        self.color_view = self.color.create_view()
        self.msaa_view = None
        if msaa > 1:
            self.msaa_view = dev.create_texture(
                size=(w, h, 1), format="rgba8unorm", sample_count=msaa,
                usage=T.RENDER_ATTACHMENT).create_view()
        self.depth_view = dev.create_texture(size=(w, h, 1), format="depth32float",
                                             sample_count=msaa,
                                             usage=T.RENDER_ATTACHMENT).create_view()
        self.row = (4 * w + 255) // 256 * 256
        self.timestamps = timestamps and "timestamp-query" in dev.features
        self.readback = dev.create_buffer(size=self.row * h + (256 if self.timestamps else 0),
                                          usage=B.COPY_DST | B.MAP_READ)
        if self.timestamps:
            self.query_set = dev.create_query_set(type="timestamp", count=2)
            self.resolve = dev.create_buffer(size=256, usage=B.QUERY_RESOLVE | B.COPY_SRC)
            self.period_ns = timestamp_period(dev)
        self.last_gpu_ms = None

    def set_mvp(self, mvp):
        data = np.concatenate([np.asarray(mvp, np.float64).T.ravel(), self.carve])
        self.device.queue.write_buffer(self.ubuf, 0, data.astype(np.float32).tobytes())

    def frame(self) -> np.ndarray:
        """Draw, copy to the readback buffer, map and read; uint8 (H, W, 4)."""
        import wgpu
        w, h = self.size
        enc = self.device.create_command_encoder()
        target = self.msaa_view or self.color_view
        extra = {}
        if self.timestamps:
            extra["timestamp_writes"] = {"query_set": self.query_set,
                                         "beginning_of_pass_write_index": 0,
                                         "end_of_pass_write_index": 1}
        rp = enc.begin_render_pass(
            color_attachments=[{"view": target, "resolve_target": self.color_view if self.msaa_view else None,
                                "clear_value": (0.1, 0.1, 0.12, 1.0), "load_op": "clear",
                                "store_op": "store"}],
            depth_stencil_attachment={"view": self.depth_view, "depth_clear_value": 1.0,
                                      "depth_load_op": "clear", "depth_store_op": "discard"},
            **extra)
        rp.set_pipeline(self.pipeline)
        rp.set_bind_group(0, self.bind_group)
        for loc, buf in enumerate(self.vbufs):
            rp.set_vertex_buffer(loc, buf)
        rp.set_index_buffer(self.ibuf, "uint32")
        rp.draw_indexed(self.count)
        rp.end()
        enc.copy_texture_to_buffer({"texture": self.color},
                                   {"buffer": self.readback, "bytes_per_row": self.row,
                                    "rows_per_image": h}, (w, h, 1))
        if self.timestamps:
            enc.resolve_query_set(self.query_set, 0, 2, self.resolve, 0)
            enc.copy_buffer_to_buffer(self.resolve, 0, self.readback, self.row * h, 16)
        self.device.queue.submit([enc.finish()])
        self.readback.map_sync(wgpu.MapMode.READ)
        raw = self.readback.read_mapped()
        self.readback.unmap()
        if self.timestamps:
            t0, t1 = np.frombuffer(raw, np.uint64, 2, self.row * h)
            self.last_gpu_ms = float(t1 - t0) * self.period_ns / 1e6 if t1 >= t0 else None
        img = np.frombuffer(raw, np.uint8, self.row * h).reshape(h, self.row)
        return img[:, :4 * w].reshape(h, w, 4)


def floor_frame_times(positions, normals, triangles, texture, size, msaa, frames, *,
                      warmup=2, **kw) -> list[float]:
    """Wall milliseconds of ``frames`` floor frames (draw + submit + readback), after
    ``warmup`` untimed ones. Keywords go to :class:`Floor` (texcoords, mvp, device)."""
    fl = Floor(positions, normals, triangles, texture, size, msaa, **kw)
    for _ in range(warmup):
        fl.frame()
    times = []
    for _ in range(frames):
        t0 = time.perf_counter()
        fl.frame()
        times.append((time.perf_counter() - t0) * 1e3)
    return times


def write_png(path, img: np.ndarray) -> None:
    """A plain RGBA8 PNG (zlib from the standard library; no imaging package)."""
    h, w = img.shape[:2]
    rows = np.concatenate([np.zeros((h, 1), np.uint8), img.reshape(h, w * 4)], 1)

    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + chunk(b"IEND", b""))
    from wgpu_tex.io.atomic import write_bytes   # after the frame: not in the timed start
    write_bytes(path, png)


def _techniques():
    """wgpu_tex.techniques, importable when this file is run as a script too."""
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    from wgpu_tex import techniques
    return techniques


def default_inputs(technique: str):
    """The built-in mesh and texture (mip chain) ``wgpu-tex render TECHNIQUE`` uses:
    (positions, normals, triangles, texture levels, texcoords, lod bias)."""
    techniques = _techniques()
    from wgpu_tex.scene import procedural as resources
    from wgpu_tex.scene.textures import mip_chain, to_rgba8
    tech = techniques.get(technique)
    bias = tech.constants_for({}).get("LOD_BIAS", 0.0)
    if tech.compute is not None:        # the torus's generated grid
        g = tech.bench_geometry({})
        return (g.positions, g.normals, g.triangles, mip_chain(to_rgba8(resources.brick_texture())),
                g.uvs, bias)
    if not tech.lit:                    # the mirror: the sphere and the hills probe
        pos, tri = resources.icosphere(4)
        return pos, pos, tri, mip_chain(to_rgba8(resources.hills_probe(256))), None, bias
    pos, tri = resources.torus_knot_mesh()
    return pos, None, tri, mip_chain(to_rgba8(resources.marble_volume(128))), None, bias


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="the floor: one pipeline, one frame, one PNG")
    p.add_argument("--png", required=True, help="output PNG")
    benchmarked = _techniques().benchmarked()
    p.add_argument("--technique", choices=benchmarked, default=benchmarked[0])
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--msaa", type=int, choices=(1, 4), default=4)
    a = p.parse_args(argv)
    if not os.environ.get("XDG_RUNTIME_DIR"):  # as wgpu_tex.gpu.device does: quiet Mesa
        d = os.path.join("/tmp", f"wgpu_tex-xdg-{os.getuid()}")
        os.makedirs(d, mode=0o700, exist_ok=True)
        os.environ["XDG_RUNTIME_DIR"] = d
    pos, nrm, tri, tex, uv, bias = default_inputs(a.technique)
    fl = Floor(pos, nrm, tri, tex, a.size, a.msaa, texcoords=uv, timestamps=False, lod_bias=bias)
    write_png(a.png, fl.frame())
    return 0


if __name__ == "__main__":
    sys.exit(main())
