"""Where the web page and the offscreen render can differ: the two software rasterisers
(lavapipe here through wgpu-py, SwiftShader in headless Chromium through WebGPU) probed
with one WGSL shader on a 1x1 target, 4x MSAA.

- coverage: a rectangle whose right edge sweeps the pixel in steps of 1/32 px; the
  resolved red is the share of the 4 samples it covers, so the steps show the samples'
  x positions and how finely vertices are snapped;
- shading: green is the fragment's x where it is shaded (0.5: the pixel centre);
- depth: a flat quad, then one sloping across it by 0.1 per pixel, 0.001 nearer at the
  centre: per-sample depth leaves 2 of 4 samples to each, depth at the centre 4 to one.

    PYTHONPATH=. .venv/bin/python bench/web_raster.py [--json bench/web_raster.json]
"""
import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

STEPS = 32
SHADER = """
@group(0) @binding(0) var<uniform> u: vec4f;   // x: edge (px) or 0/1: which depth quad; y: mode
struct VO { @builtin(position) pos: vec4f, @location(0) x: f32 };
@vertex fn vs(@builtin(vertex_index) i: u32) -> VO {
  let right = select(3.0, 2.0 * u.x - 1.0, u.y < 0.5);
  var p = array<vec2f, 6>(vec2f(-3.0, -3.0), vec2f(right, -3.0), vec2f(right, 3.0),
                          vec2f(-3.0, -3.0), vec2f(right, 3.0), vec2f(-3.0, 3.0));
  let px = (p[i].x + 1.0) / 2.0;
  let z = select(0.5, 0.5 + 0.1 * (px - 0.5) - 0.001, u.y > 0.5 && u.x > 0.5);
  var o: VO;
  o.pos = vec4f(p[i], z, 1.0);
  o.x = px;
  return o;
}
@fragment fn fs(v: VO) -> @location(0) vec4f {
  if (u.y > 0.5) { return select(vec4f(1.0, 0.0, 0.0, 1.0), vec4f(0.0, 1.0, 0.0, 1.0), u.x > 0.5); }
  return vec4f(1.0, v.x, 0.0, 1.0);
}
"""

# the same probe in the page: draws(list of [u.x, u.y] per draw, one pass) -> resolved RGBA
PAGE = """<!doctype html><html><body><script>
window.probe = async (runs) => {
  const dev = await (await navigator.gpu.requestAdapter()).requestDevice();
  const mod = dev.createShaderModule({code: SHADER});
  const pipe = dev.createRenderPipeline({layout: "auto", vertex: {module: mod, entryPoint: "vs"},
    fragment: {module: mod, entryPoint: "fs", targets: [{format: "rgba16float"}]},
    multisample: {count: 4},
    depthStencil: {format: "depth32float", depthWriteEnabled: true, depthCompare: "less"}});
  const U = GPUTextureUsage, out = [];
  const ms = dev.createTexture({size: [1, 1], format: "rgba16float", sampleCount: 4, usage: U.RENDER_ATTACHMENT});
  const dp = dev.createTexture({size: [1, 1], format: "depth32float", sampleCount: 4, usage: U.RENDER_ATTACHMENT});
  const rs = dev.createTexture({size: [1, 1], format: "rgba16float", usage: U.RENDER_ATTACHMENT | U.COPY_SRC});
  for (const draws of runs) {
    const enc = dev.createCommandEncoder();
    const rp = enc.beginRenderPass({colorAttachments: [{view: ms.createView(), resolveTarget: rs.createView(),
      loadOp: "clear", storeOp: "store", clearValue: [0, 0, 0, 0]}], depthStencilAttachment: {view: dp.createView(),
      depthClearValue: 1, depthLoadOp: "clear", depthStoreOp: "store"}});
    rp.setPipeline(pipe);
    for (const d of draws) {
      const ub = dev.createBuffer({size: 16, usage: GPUBufferUsage.UNIFORM | GPUBufferUsage.COPY_DST});
      dev.queue.writeBuffer(ub, 0, new Float32Array([d[0], d[1], 0, 0]));
      rp.setBindGroup(0, dev.createBindGroup({layout: pipe.getBindGroupLayout(0), entries: [{binding: 0, resource: {buffer: ub}}]}));
      rp.draw(6);
    }
    rp.end();
    const rb = dev.createBuffer({size: 256, usage: GPUBufferUsage.COPY_DST | GPUBufferUsage.MAP_READ});
    enc.copyTextureToBuffer({texture: rs}, {buffer: rb, bytesPerRow: 256}, [1, 1, 1]);
    dev.queue.submit([enc.finish()]);
    await rb.mapAsync(GPUMapMode.READ);
    out.push(Array.from(new Uint16Array(rb.getMappedRange().slice(0, 8))));
    rb.unmap();
  }
  return out;
};
</script></body></html>"""


def runs() -> list:
    """The probe's passes: the coverage sweep, then the two depth quads."""
    return [[[k / STEPS, 0.0]] for k in range(STEPS + 1)] + [[[0.0, 1.0], [1.0, 1.0]]]


def native(passes) -> list:
    import wgpu
    from wgpu_tex.gpu.device import get_gpu
    dev = get_gpu().device
    mod = dev.create_shader_module(code=SHADER)
    pipe = dev.create_render_pipeline(
        layout="auto", vertex={"module": mod, "entry_point": "vs"},
        fragment={"module": mod, "entry_point": "fs", "targets": [{"format": "rgba16float"}]},
        multisample={"count": 4},
        depth_stencil={"format": "depth32float", "depth_write_enabled": True,
                       "depth_compare": "less"})
    U = wgpu.TextureUsage
    ms = dev.create_texture(size=(1, 1, 1), format="rgba16float", sample_count=4,
                            usage=U.RENDER_ATTACHMENT)
    dp = dev.create_texture(size=(1, 1, 1), format="depth32float", sample_count=4,
                            usage=U.RENDER_ATTACHMENT)
    rs = dev.create_texture(size=(1, 1, 1), format="rgba16float",
                            usage=U.RENDER_ATTACHMENT | U.COPY_SRC)
    out = []
    for draws in passes:
        enc = dev.create_command_encoder()
        rp = enc.begin_render_pass(
            color_attachments=[{"view": ms.create_view(), "resolve_target": rs.create_view(),
                                "load_op": "clear", "store_op": "store",
                                "clear_value": (0, 0, 0, 0)}],
            depth_stencil_attachment={"view": dp.create_view(), "depth_clear_value": 1.0,
                                      "depth_load_op": "clear", "depth_store_op": "store"})
        rp.set_pipeline(pipe)
        for x, mode in draws:
            ub = dev.create_buffer_with_data(data=np.array([x, mode, 0, 0], np.float32),
                                             usage=wgpu.BufferUsage.UNIFORM)
            rp.set_bind_group(0, dev.create_bind_group(
                layout=pipe.get_bind_group_layout(0),
                entries=[{"binding": 0, "resource": {"buffer": ub}}]))
            rp.draw(6)
        rp.end()
        dev.queue.submit([enc.finish()])
        data = dev.queue.read_texture({"texture": rs}, {"bytes_per_row": 256}, (1, 1, 1))
        out.append(np.frombuffer(data, np.uint16)[:4].tolist())
    return out


def browser(passes, folder: Path) -> list:
    from playwright.sync_api import sync_playwright
    page_path = folder / "web_raster_probe.html"
    page_path.write_text(PAGE.replace("SHADER", json.dumps(SHADER)))
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=shutil.which("chromium"), headless=True,
                               args=["--no-sandbox", "--enable-unsafe-webgpu",
                                     "--disable-background-networking", "--no-first-run"])
        page = b.new_page()
        page.goto(page_path.resolve().as_uri())
        got = page.evaluate("(runs) => window.probe(runs)", passes)
        b.close()
    return got


def summary(raw) -> dict:
    vals = np.array(raw, np.uint16).view(np.float16).astype(float)
    sweep, depth = vals[:-1], vals[-1]
    cover = sweep[:, 0]
    edges = [k / STEPS for k in range(STEPS + 1)]
    steps = [edges[k] for k in range(1, len(edges)) if cover[k] > cover[k - 1] + 0.1]
    shaded = sorted({round(float(g / c), 4) for c, g in zip(cover, sweep[:, 1]) if c > 0})
    return {"coverage": [round(float(c), 4) for c in cover],
            "first_edge_covering_each_sample": steps, "shaded_at_x": shaded,
            "depth_quads_red_green": [round(float(depth[0]), 4), round(float(depth[1]), 4)]}


def main(argv=None) -> int:
    import tempfile
    from wgpu_tex.io.atomic import write_text
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--json", default=None, help="write the results here")
    args = p.parse_args(argv)
    passes = runs()
    with tempfile.TemporaryDirectory() as tmp:
        got = {"lavapipe (wgpu-py)": summary(native(passes)),
               "SwiftShader (headless Chromium)": summary(browser(passes, Path(tmp)))}
    for name, s in got.items():
        print(f"{name}:\n  the edge covers a sample from x = {s['first_edge_covering_each_sample']}"
              f" (samples at 0.125, 0.375, 0.625, 0.875: the first x past each, in 1/{STEPS} px)"
              f"\n  shaded at x = {s['shaded_at_x']}\n  depth quads (red, green share): "
              f"{s['depth_quads_red_green']} (0.5, 0.5: per-sample depth)")
    if args.json:
        write_text(args.json, json.dumps(got, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
