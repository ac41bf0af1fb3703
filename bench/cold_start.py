"""Cold start of a one-shot render, next to the floor script, and per-frame skipping.

1. Whole-process wall time of ``python -m wgpu_tex render TECHNIQUE -o x.png`` and of the
   minimal floor script ``python wgpu_tex/harness/floor.py --technique TECHNIQUE --png y.png``
   (request adapter and device, build one pipeline, render one frame, write a PNG), run
   alternately ``--runs`` times each with warm caches; medians and their ratio.
2. The same with cold caches: every run gets a fresh, empty ``XDG_CACHE_HOME``, so the
   procedural marble and Mesa's on-disk shader cache (llvmpipe keeps compiled shaders
   there) start empty. wgpu-py 0.32 has no pipeline-cache API, so the renderer itself
   persists no pipelines; these two caches are what "warm" means here.
3. Where one render's time goes, phase by phase, in a fresh process (warm caches).
4. A 100-frame rotation with per-frame skipping on and off (``Renderer(skip_unchanged=
   False)`` re-uploads textures and meshes, reruns the torus compute, rewrites uniforms
   and rebuilds bind groups every frame).

    PYTHONPATH=. .venv/bin/python bench/cold_start.py [--runs 5] [--json bench/cold_start.json]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
TECHNIQUES = ("carve", "mirror", "torus")

PHASES = r"""
import time, json, sys
t = [time.perf_counter()]; names = []
def mark(n): t.append(time.perf_counter()); names.append(n)
import numpy, wgpu; mark("import numpy, wgpu")
import wgpu_tex.apps.cli; mark("import wgpu_tex (cli and its subcommand modules)")
from wgpu_tex.gpu.device import get_gpu; gpu = get_gpu(); mark("adapter + device")
from wgpu_tex.api import make_object, make_scene
obj = make_object(sys.argv[1]); mark("model + texture data")
from wgpu_tex.gpu.renderer import Renderer
r = Renderer(gpu); sc = make_scene([obj]); r.render(sc); mark("first render (pipelines, uploads, draw)")
r.render(sc); mark("second render")
from wgpu_tex.io import save_image; save_image(sys.argv[2], r.render(sc)); mark("third render + PNG")
print(json.dumps(dict(zip(names, [round((b - a) * 1e3, 1) for a, b in zip(t, t[1:])]))))
"""


def _env(cache_home=None) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    if cache_home:
        env["XDG_CACHE_HOME"] = cache_home
    return env


def _timed(cmd, env) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, cwd=REPO, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.PIPE)
    return time.perf_counter() - t0


def commands(tech: str, out: Path):
    py = sys.executable
    return ([py, "-m", "wgpu_tex", "render", tech, "-o", str(out / f"ours_{tech}.png")],
            [py, str(REPO / "wgpu_tex" / "harness" / "floor.py"), "--technique", tech, "--png",
             str(out / f"floor_{tech}.png")])


def cold_start(techniques, runs: int, cold_runs: int, log=print) -> dict:
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for tech in techniques:
            ours, floor = commands(tech, out)
            env = _env()
            _timed(ours, env)
            _timed(floor, env)                       # warm the caches
            t_ours, t_floor = [], []
            for i in range(runs):                    # alternate the order run by run
                pair = [(ours, t_ours), (floor, t_floor)]
                for cmd, acc in (pair if i % 2 == 0 else pair[::-1]):
                    acc.append(_timed(cmd, env))
            c_ours, c_floor = [], []
            for i in range(cold_runs):
                for cmd, acc in ((ours, c_ours), (floor, c_floor)):
                    with tempfile.TemporaryDirectory() as cache:
                        acc.append(_timed(cmd, _env(cache)))
            r = {"warm": {"ours_s": statistics.median(t_ours), "floor_s": statistics.median(t_floor),
                          "ours_all": t_ours, "floor_all": t_floor},
                 "cold_cache": {"ours_s": statistics.median(c_ours), "floor_s": statistics.median(c_floor),
                                "ours_all": c_ours, "floor_all": c_floor}}
            r["ratio_warm"] = r["warm"]["ours_s"] / r["warm"]["floor_s"]
            r["ratio_cold"] = r["cold_cache"]["ours_s"] / r["cold_cache"]["floor_s"]
            r["ours_cold_vs_warm"] = r["cold_cache"]["ours_s"] / r["warm"]["ours_s"]
            ph = subprocess.run([sys.executable, "-c", PHASES, tech, str(out / "phases.png")],
                                env=env, cwd=REPO, check=True, capture_output=True, text=True)
            r["phases_ms"] = json.loads(ph.stdout.strip().splitlines()[-1])
            res[tech] = r
            log(f"{tech}: warm ours {r['warm']['ours_s']:.2f} s, floor {r['warm']['floor_s']:.2f} s, "
                f"ratio {r['ratio_warm']:.2f} (target <= 1.3); cold cache ours "
                f"{r['cold_cache']['ours_s']:.2f} s, floor {r['cold_cache']['floor_s']:.2f} s, "
                f"ratio {r['ratio_cold']:.2f}; ours cold/warm {r['ours_cold_vs_warm']:.2f}")
            log("   phases (ms): " + ", ".join(f"{k} {v}" for k, v in r["phases_ms"].items()))
    return res


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", type=int, default=5, help="warm runs per command (default 5)")
    p.add_argument("--cold-runs", type=int, default=2, help="cold-cache runs per command (default 2)")
    p.add_argument("--rotation-frames", type=int, default=100)
    p.add_argument("--techniques", nargs="+", choices=TECHNIQUES, default=list(TECHNIQUES))
    p.add_argument("--json", default=None, help="write the results here")
    a = p.parse_args(argv)
    sys.path.insert(0, str(REPO))
    from wgpu_tex.harness import benchmark
    from wgpu_tex.gpu.device import get_gpu
    result = {"meta": benchmark.meta(get_gpu()), "runs": a.runs, "cold_runs": a.cold_runs,
              "cold_start": cold_start(a.techniques, a.runs, a.cold_runs), "rotation": []}
    if a.rotation_frames:
        for tech in a.techniques:
            rot = benchmark.rotation_benchmark(tech, frames=a.rotation_frames)
            result["rotation"].append(rot)
            print(f"rotation {tech}: {rot['frames']} frames {rot['size']}px msaa {rot['msaa']}: "
                  f"skipping on {rot['skip']['median_ms']:.1f} ms/frame, off "
                  f"{rot['no_skip']['median_ms']:.1f} ms/frame, off/on {rot['no_skip_vs_skip']:.2f}")
            per = rot["no_skip"]["counters_per_frame"]
            print(f"   per frame with skipping off: {per.get('bytes_uploaded', 0) / 1e6:.2f} MB uploaded, "
                  f"{per.get('texture_uploads', 0):.0f} texture uploads, "
                  f"{per.get('bind_groups_created', 0):.0f} bind groups; on: "
                  f"{rot['skip']['counters_per_frame'].get('bytes_uploaded', 0) / 1e3:.2f} kB uploaded")
    if a.json:
        from wgpu_tex.io.atomic import write_text
        write_text(a.json, json.dumps(result, indent=1))
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
