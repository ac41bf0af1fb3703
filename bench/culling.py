"""Back-face culling of closed surfaces, per frame: this renderer with and without it,
and the moderngl port (wgpu_tex/harness/gl_peer.py) with and without the same culling,
interleaved frame by frame in one process (the order rotating each round), on the torus
of the peers benchmark and the built-in knot (carve) and sphere (mirror), 1024 px, msaa 1
and 4. Prints and writes the medians of wall and process CPU time per frame as ratios to
this renderer with culling (above 1: slower than it), and how many pixels culling changed.

    PYTHONPATH=. .venv/bin/python bench/culling.py [--rounds 8] [--json bench/culling.json]
"""
import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main(argv=None) -> int:
    from wgpu_tex import make_object, make_scene
    from wgpu_tex.harness.benchmark import meta
    from wgpu_tex.harness.gl_peer import ModernGLPeer, scene_inputs
    from wgpu_tex.harness.peers import _scene_for
    from wgpu_tex.gpu import renderer as rmod
    from wgpu_tex.gpu.device import get_gpu
    from wgpu_tex.io.atomic import write_text
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--rounds", type=int, default=8)
    p.add_argument("--size", type=int, default=1024)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    gpu = get_gpu()
    cases = []
    for tech in ("torus", "carve", "mirror"):
        for msaa in (1, 4):
            scene = (_scene_for(tech, a.size, msaa, None)[1] if tech == "torus" else
                     make_scene([make_object(tech, rotate=(30.0, 40.0, 10.0))], size=a.size, msaa=msaa))
            on, off = rmod.Renderer(gpu), rmod.Renderer(gpu, cull_back_faces=False)
            inputs = scene_inputs(scene)
            gl_on, gl_off = ModernGLPeer(inputs), ModernGLPeer(replace(inputs, cull_back_faces=False))
            runs = {"culled": lambda: on.render(scene), "unculled": lambda: off.render(scene),
                    "moderngl culled": gl_on.frame, "moderngl unculled": gl_off.frame}
            images = {k: np.asarray(f()) for k, f in runs.items()}
            times = {k: [] for k in runs}
            names = list(runs)
            for i in range(a.rounds):
                for k in names[i % len(names):] + names[:i % len(names)]:
                    c0, t0 = time.process_time(), time.perf_counter()
                    runs[k]()
                    times[k].append((time.perf_counter() - t0, time.process_time() - c0))
            med = {k: np.median(np.array(v), 0) for k, v in times.items()}
            diff = np.abs(images["culled"].astype(int) - images["unculled"].astype(int)).max(-1)
            case = {"technique": tech, "msaa": msaa, "culled_ms": round(float(med["culled"][0]) * 1e3, 2),
                    "vs_culled": {k: {"wall": round(float(v[0] / med["culled"][0]), 3),
                                      "cpu": round(float(v[1] / med["culled"][1]), 3)}
                                  for k, v in med.items() if k != "culled"},
                    "pixels_changed": int((diff > 0).sum()), "largest_change": int(diff.max())}
            cases.append(case)
            print(f"{tech:<6} msaa {msaa}: culled {case['culled_ms']:.1f} ms; " + "; ".join(
                f"{k} {v['wall']:.2f} (CPU {v['cpu']:.2f})" for k, v in case["vs_culled"].items())
                + f"; culling changed {case['pixels_changed']} pixels (at most {case['largest_change']} levels)",
                flush=True)
    if a.json:
        write_text(a.json, json.dumps({"meta": meta(gpu), "rounds": a.rounds, "size": a.size,
                                       "cases": cases}, indent=1))
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
