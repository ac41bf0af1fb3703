"""The uv technique's error against its float64 truth, and its frame time, at 128, 256 and
512 px: the built-in crate at the benchmark view (rotate 20,-30,0) and a second view, at
LOD biases 0, -0.5 and -1 (the default), each interior RMS in levels (0..255) against
``render_reference`` at 4x4 rays per pixel (barycentric uv, the same texel filtering at
mip level 0, Phong), beside the frame time of the default render (median of 15, render +
readback) and carve's on its built-in scene in the same run (the ratio is the comparable
number). Writes bench/uv_error.md. Usage: python bench/uv_error.py [--out PATH]"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(HERE))

from wgpu_tex.api import make_objects, make_scene            # noqa: E402
from wgpu_tex.gpu.renderer import Renderer                   # noqa: E402
from wgpu_tex.truth.metrics import compare                   # noqa: E402
from wgpu_tex.truth.reference import render_reference        # noqa: E402

SIZES = (128, 256, 512)
BIASES = (0.0, -0.5, -1.0)      # -1: the default (techniques/uv.py)
VIEWS = {"benchmark view": (20.0, -30.0, 0.0), "(-35, 70, 20)": (-35.0, 70.0, 20.0)}


def frame_ms(r, scene, frames=15) -> float:
    for _ in range(2):
        r.render(scene)
    times = []
    for _ in range(frames):
        t0 = time.perf_counter()
        r.render(scene)
        times.append(time.perf_counter() - t0)
    return sorted(times)[frames // 2] * 1e3


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=HERE / "bench" / "uv_error.md")
    args = p.parse_args(argv)
    r = Renderer()
    rows = []
    for view, rot in VIEWS.items():
        for size in SIZES:
            scene = make_scene(make_objects("uv", rotate=rot), size=size)
            ref = render_reference(scene, samples=4)
            errs = {}
            for bias in BIASES:
                biased = make_scene(make_objects("uv", rotate=rot, lod_bias=bias), size=size)
                errs[bias] = compare(r.render(biased), ref.rgb, ref.coverage,
                                     background=scene.background)
            err = errs[-1.0]
            uv_ms = frame_ms(r, scene)
            carve = make_scene(make_objects("carve", rotate=(20.0, -30.0, 0.0)), size=size)
            carve_ms = frame_ms(r, carve)
            rows.append((view, size, [errs[b]["rms"] for b in BIASES], err["max"],
                         err["covered"], uv_ms, carve_ms))
            print(rows[-1], flush=True)
    lines = ["# uv: default-quality error against the float64 truth", "",
             f"Adapter: {r.gpu.summary()}. The built-in crate (`builtin:crate`), MSAA 4, "
             "default light; interior RMS over the pixels fully covered (eroded by one), "
             "truth at 4x4 rays per pixel; frame time: median of 15 renders with readback.", "",
             "| view | size | " + " | ".join(f"RMS bias {b:g}" for b in BIASES)
             + " | max (default) | pixels | uv ms | carve ms (same run) | uv / carve |",
             "|---|---|" + "---|" * len(BIASES) + "---|---|---|---|---|"]
    for view, size, rms, mx, n, uv_ms, carve_ms in rows:
        lines.append(f"| {view} | {size} | " + " | ".join(f"{e:.2f}" for e in rms)
                     + f" | {mx:.1f} | {n} | {uv_ms:.2f} | {carve_ms:.2f} | "
                     f"{uv_ms / carve_ms:.2f} |")
    from wgpu_tex.io.atomic import write_text
    write_text(args.out, "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
