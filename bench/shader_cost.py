"""Where the carve frame's GPU time goes: the render pass timed (GPU timestamps) with
variants of the carve shader swapped in, interleaved with the floor, at 1024 px on the
bunny. Each variant keeps carve's bindings and renderer path, so the differences are the
shader's: what the vertex stage hands the fragment stage (varyings) and the lighting. The
"before" variant is the shader this project shipped until the lighting moved into texture
space (world-space varyings, uniform branches, pow() for the specular exponent).

    PYTHONPATH=. .venv/bin/python bench/shader_cost.py [--size 1024] [--frames 12]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from wgpu_tex.harness import benchmark
from wgpu_tex.gpu import renderer  # noqa: E402

_BINDINGS = """
override LOD_BIAS: f32 = 0.0;
@group(1) @binding(0) var<uniform> texp: TexParams;
@group(1) @binding(1) var volume: texture_3d<f32>;
@group(1) @binding(2) var volume_sampler: sampler;
"""
_SAMPLE = "textureSampleBias(volume, volume_sampler, in.tc * texp.scale.xyz + texp.offset.xyz, LOD_BIAS).rgb"
_VS3 = """
struct VertexOut { @builtin(position) clip: vec4f, @location(0) tc: vec3f,
                   @location(1) normal: vec3f, @location(2) world_pos: vec3f };
@vertex fn vs_main(@location(0) position: vec3f, @location(1) normal: vec3f) -> VertexOut {
    var out: VertexOut;
    let world = object.model * vec4f(position, 1.0);
    out.clip = frame.view_proj * world;
    out.tc = position * object.carve.w + object.carve.xyz;
    out.normal = (object.normal_mat * vec4f(normal, 0.0)).xyz;
    out.world_pos = world.xyz;
    return out;
}
"""
_WORLD_POW_PHONG = """
fn to_eye_world_branch(world_pos: vec3f) -> vec3f {
    if (frame.eye.w > 0.5) { return safe_normalize(frame.eye.xyz - world_pos, -frame.view_dir.xyz); }
    return -frame.view_dir.xyz;
}
fn phong_world_pow(base: vec3f, normal: vec3f, world_pos: vec3f) -> vec3f {
    if (LIGHTING == 0u || frame.light_dir.w < 0.5) { return base; }
    let v = to_eye_world_branch(world_pos);
    var n = safe_normalize(normal, v);
    if (dot(n, v) < 0.0) { n = -n; }
    let l = frame.light_dir.xyz;
    let ndl = dot(n, l);
    var specular = 0.0;
    if (ndl > 0.0) { specular = pow(max(dot(reflect(-l, n), v), 0.0), frame.phong.w); }
    return base * (frame.phong.x + frame.phong.y * max(ndl, 0.0)) + vec3f(frame.phong.z * specular);
}
"""
SHIPPED = "shipped carve.wgsl (Phong in texture space)"
VARIANTS = {
    SHIPPED: None,
    "before: world-space Phong, pow() (3 varyings)": _BINDINGS + _VS3 + _WORLD_POW_PHONG + """
@fragment fn fs_main(in: VertexOut) -> @location(0) vec4f {
    return vec4f(phong_world_pow(""" + _SAMPLE + """, in.normal, in.world_pos), 1.0);
}
""",
    "texture only (1 varying)": _BINDINGS + """
struct VertexOut { @builtin(position) clip: vec4f, @location(0) tc: vec3f };
@vertex fn vs_main(@location(0) position: vec3f, @location(1) normal: vec3f) -> VertexOut {
    var out: VertexOut;
    out.clip = frame.view_proj * (object.model * vec4f(position, 1.0));
    out.tc = position * object.carve.w + object.carve.xyz;
    return out;
}
@fragment fn fs_main(in: VertexOut) -> @location(0) vec4f { return vec4f(""" + _SAMPLE + """, 1.0); }
""",
    "3 varyings, no lighting": _BINDINGS + _VS3 + """
@fragment fn fs_main(in: VertexOut) -> @location(0) vec4f {
    return vec4f(""" + _SAMPLE + """ + 1e-9 * (in.normal + in.world_pos), 1.0);
}
""",
    "ambient + diffuse only": _BINDINGS + _VS3 + """
@fragment fn fs_main(in: VertexOut) -> @location(0) vec4f {
    let n = normalize(in.normal);
    let d = abs(dot(n, frame.light_dir.xyz));
    return vec4f(""" + _SAMPLE + """ * (frame.phong.x + frame.phong.y * d), 1.0);
}
""",
}


def run(size: int, frames: int, repeats: int = 3) -> dict:
    from wgpu_tex.gpu.device import get_gpu
    gpu = get_gpu()
    floor = benchmark.load_floor()
    orig = renderer.shader_source
    current = {"src": None}

    def patched(name, with_common=True):
        if name == "carve.wgsl" and current["src"] is not None:
            common = orig("common.wgsl", False)[0]
            return common + "\n" + current["src"], common.count("\n") + 1
        return orig(name, with_common)

    renderer.shader_source = patched
    try:
        wl = benchmark.make_workload("carve", model=str(benchmark.BUNNY) if benchmark.BUNNY.is_file() else None)
        cont = {}
        for name, src in VARIANTS.items():
            current["src"] = src
            cont[name] = benchmark.Ours(gpu, wl, size, 1)
        current["src"] = None
        cont["shipped, lighting off (compiled out)"] = benchmark.Ours(gpu, wl, size, 1, light=False)
        cam = cont[SHIPPED].renderer.last_camera
        cont["floor"] = benchmark.FloorContender(floor, gpu.device, wl, size, 1, cam.view_proj())
        out = {"meta": benchmark.meta(gpu), "size": size, "model": wl.model,
               "triangles": wl.triangles, "repeats": []}
        for _ in range(repeats):
            raw = benchmark.time_rounds(cont, 2, frames, frames, 0.0)
            fl = raw["floor"]["gpu_ms"]
            out["repeats"].append({k: {"gpu_ms": float(np.median(r["gpu_ms"])),   # paired, per round
                                       "vs_floor": float(np.median(np.divide(r["gpu_ms"], fl)))}
                                   for k, r in raw.items()})
        return out
    finally:
        renderer.shader_source = orig


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--size", type=int, default=1024)
    p.add_argument("--frames", type=int, default=15)
    p.add_argument("--json", default=str(HERE / "shader_cost.json"))
    a = p.parse_args(argv)
    res = run(a.size, a.frames)
    print(f"{res['meta']['adapter']}; carve, {res['model']} ({res['triangles']:,} triangles), "
          f"{a.size}px, GPU ms (render pass) and ratio to the floor, {len(res['repeats'])} repeats")
    for name in res["repeats"][0]:
        cells = "  ".join(f"{r[name]['gpu_ms']:7.1f} ({r[name]['vs_floor']:.2f})" for r in res["repeats"])
        print(f"  {name:<48} {cells}")
    from wgpu_tex.io.atomic import write_text
    write_text(a.json, json.dumps(res, indent=1))
    print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
