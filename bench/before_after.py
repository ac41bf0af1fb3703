"""Frame time of the techniques before and after a change, as ratios measured in one run.

Each tree (a checkout of the code before and one after) runs in its own process (two
versions of the package cannot share one), alternately, ROUNDS times: per round and
technique the median wall time of FRAMES frames (render and readback, after warm-up) of
the built-in scene at SIZE px, the fastest of them, and the Python calls one frame makes
(cProfile: free of the machine's noise). The report gives the after / before ratios over
the rounds, per technique, with the adapter's name. Usage:

    python bench/before_after.py BEFORE_TREE [AFTER_TREE] [--out bench/before_after.md]

(AFTER_TREE defaults to this checkout; e.g. ``git worktree add /tmp/before HEAD~3``.)
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(HERE))

CHILD = r'''
import json, sys, time
from wgpu_tex.api import make_object, make_scene
from wgpu_tex.gpu.renderer import Renderer
techs, size, frames = sys.argv[1].split(","), int(sys.argv[2]), int(sys.argv[3])
r = Renderer()
out = {"adapter": r.gpu.summary()}
for t in techs:
    rot = (0.0, 0.0, 0.0) if t == "mirror" else (20.0, -30.0, 0.0)
    scene = make_scene([make_object(t, rotate=rot)], size=size)
    for _ in range(3):
        r.render(scene)
    times = []
    for _ in range(frames):
        t0 = time.perf_counter()
        r.render(scene)
        times.append(time.perf_counter() - t0)
    times.sort()
    out[t] = times[len(times) // 2] * 1e3
    out[t + ":min"] = times[0] * 1e3
    import cProfile, pstats                       # Python calls per frame: noise-free
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(5):
        r.render(scene)
    prof.disable()
    out[t + ":calls"] = pstats.Stats(prof).total_calls / 5
print(json.dumps(out))
'''


def run_tree(tree: Path, techs, size, frames) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    res = subprocess.run([sys.executable, "-c", CHILD, ",".join(techs), str(size), str(frames)],
                         capture_output=True, text=True, env=env, cwd=tree, timeout=900)
    if res.returncode:
        raise SystemExit(f"{tree}: {res.stderr.strip()}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("before", type=Path)
    p.add_argument("after", type=Path, nargs="?", default=HERE)
    p.add_argument("--techniques", default="carve,mirror,torus")
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--frames", type=int, default=15)
    p.add_argument("--rounds", type=int, default=4)
    p.add_argument("--out", type=Path, default=HERE / "bench" / "before_after.md")
    args = p.parse_args(argv)
    techs = args.techniques.split(",")
    runs: dict = {"before": [], "after": []}
    for k in range(args.rounds):
        order = ("before", "after") if k % 2 == 0 else ("after", "before")
        for side in order:
            runs[side].append(run_tree(getattr(args, side), techs, args.size, args.frames))
            print(f"round {k + 1} {side}: " + ", ".join(f"{t} {runs[side][-1][t]:.2f} ms"
                                                      for t in techs), flush=True)
    adapter = runs["after"][0]["adapter"]
    lines = [f"# Frame time before and after ({args.size} px, {args.rounds} rounds of "
             f"{args.frames} frames, interleaved)", "",
             f"Adapter: {adapter}. Before: `{args.before}`; after: `{args.after}`. Wall time "
             "of render + readback: each round's median (and fastest) frame, then the median "
             "(and the fastest) over the rounds. The machine is shared: rounds of one side "
             "spread by about +-10 %, so a ratio within that band is no change.", "",
             "| technique | before ms (median) | after ms (median) | after / before | "
             "before ms (fastest) | after ms (fastest) | after / before | "
             "Python calls per frame, before | after |",
             "|---|---|---|---|---|---|---|---|---|"]
    for t in techs:
        b = statistics.median(r[t] for r in runs["before"])
        a = statistics.median(r[t] for r in runs["after"])
        bmin = min(r[t + ":min"] for r in runs["before"])
        amin = min(r[t + ":min"] for r in runs["after"])
        calls = [runs[side][0][t + ":calls"] for side in ("before", "after")]
        lines.append(f"| {t} | {b:.2f} | {a:.2f} | {a / b:.3f} | {bmin:.2f} | {amin:.2f} | "
                     f"{amin / bmin:.3f} | {calls[0]:.0f} | {calls[1]:.0f} |")
    from wgpu_tex.io.atomic import write_text
    write_text(args.out, "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
