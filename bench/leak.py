"""Leak check: render many frames the way a long-running viewer or benchmark does, and
record the process's RSS and wgpu's live object counts (``wgpu.diagnostics.object_counts``)
every ``--every`` frames; report the growth after the warm-up.

Each frame draws one scene with a carved knot, a mirror sphere and a torus side by side,
all rotating; every 10th frame the torus radii change (the compute shader regenerates its
geometry), and every 100th frame the mirror object is replaced by a new one (the API
pattern of building objects per frame). Nothing may grow after warm-up.

    python bench/leak.py [--frames 10000] [--size 64] [--every 1000] [--out bench/leak_report.md]
"""
from __future__ import annotations

import argparse
import gc
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def wgpu_counts() -> dict:
    import wgpu
    gc.collect()
    d = wgpu.diagnostics.object_counts.get_dict()
    out = {k: v["count"] for k, v in d.items() if k != "total"}
    out["total"] = d["total"]["count"]
    out["resource_mem_MB"] = d["total"].get("resource_mem", 0) / 2**20
    return out


def run(frames: int, size: int, every: int, progress=print):
    from wgpu_tex.api import builtin_mesh, layout_row, make_object, make_scene
    from wgpu_tex.gpu.renderer import Renderer
    r = Renderer()
    sphere = builtin_mesh("sphere")
    objs = layout_row([make_object("carve"), make_object("mirror", sphere), make_object("torus")])
    scene = make_scene(objs, size=(3 * size, size), msaa=1)
    del objs   # the scene alone holds the objects, so a replaced one can go
    rows = []
    t0 = time.perf_counter()
    for i in range(frames + 1):
        angle = (i * 1.7) % 360.0
        for k, obj in enumerate(scene.objects):
            obj.rotation = (20.0, angle + 40 * k, 0.0)
        if i % 10 == 0:
            torus = scene.objects[2]
            torus.params = dict(torus.params, radii=(1.0, 0.3 + 0.01 * ((i // 10) % 10)))
        if i % 100 == 0 and i:
            old = scene.objects[1]
            new = make_object("mirror", sphere, rotate=old.rotation)
            new.scale, new.offset = old.scale, old.offset
            scene.objects[1] = new
            del old, new
        r.render(scene)
        if i % every == 0:
            row = {"frame": i, "seconds": time.perf_counter() - t0, "rss_MB": rss_mb(),
                   **wgpu_counts()}
            rows.append(row)
            progress(f"frame {i:6d}  {row['seconds']:7.1f} s  RSS {row['rss_MB']:7.1f} MB  "
                     f"wgpu objects {row['total']}  GPU resources {row['resource_mem_MB']:.1f} MB")
    return r, rows


def report(rows, adapter: str, size: int) -> str:
    warm, last = rows[1] if len(rows) > 1 else rows[0], rows[-1]
    kinds = [k for k in rows[0] if k not in ("frame", "seconds", "rss_MB", "total", "resource_mem_MB")]
    changing = [k for k in kinds if len({row.get(k, 0) for row in rows}) > 1]
    lines = [f"# Leak check: {last['frame']} frames", "",
             f"Adapter: {adapter}. Scene: carve + mirror + torus, {3 * size}x{size}, msaa 1, "
             "rotating; torus regenerated every 10 frames, mirror object replaced every 100.",
             "",
             "| frame | time (s) | RSS (MB) | wgpu objects | GPU resource memory (MB) |"
             + "".join(f" {k} |" for k in changing),
             "|---:|---:|---:|---:|---:|" + "---:|" * len(changing)]
    for row in rows:
        lines.append(f"| {row['frame']} | {row['seconds']:.1f} | {row['rss_MB']:.1f} | "
                     f"{row['total']} | {row['resource_mem_MB']:.2f} |"
                     + "".join(f" {row.get(k, 0)} |" for k in changing))
    lines += ["", f"Growth from frame {warm['frame']} (after warm-up) to {last['frame']}: "
              f"RSS {last['rss_MB'] - warm['rss_MB']:+.1f} MB, wgpu objects "
              f"{last['total'] - warm['total']:+d}, GPU resource memory "
              f"{last['resource_mem_MB'] - warm['resource_mem_MB']:+.2f} MB."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=10000)
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--every", type=int, default=1000)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "leak_report.md"))
    args = ap.parse_args(argv)
    r, rows = run(args.frames, args.size, args.every)
    text = report(rows, r.gpu.summary(), args.size)
    print(text)
    from wgpu_tex.io.atomic import write_text
    write_text(args.out, text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
