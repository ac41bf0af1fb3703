"""Scale: one-shot cost of drawing a big mesh file against reading it with trimesh alone.

For each size (default 0.1, 1 and 4 million triangles) a closed torus grid is written as
binary PLY (trimesh's export), then, each in a fresh process, interleaved, ``--repeats``
times: ``wgpu-tex render carve --model FILE --size 512`` (one shot: interpreter start,
load, prepare, GPU upload, draw, PNG) and ``trimesh.load(FILE)`` alone. Reported: wall
time (the parent's clock around the child) and peak RSS (the child's /proc/self/status
VmHWM at exit), and their ratios. ``--baseline-src DIR`` adds the same render from another
source tree (e.g. ``git archive HEAD | tar -x -C DIR``: the code before a change).
PyVista (a peer reader) is not installed here, so it is not measured. Writes bench/scale.md.

    .venv/bin/python bench/scale.py [--sizes 0.1,1,4] [--repeats 2] [--baseline-src DIR]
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

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

_HWM = ("def _hwm():\n"
        "    for line in open('/proc/self/status'):\n"
        "        if line.startswith('VmHWM'):\n"
        "            return int(line.split()[1]) / 1024.0\n")

RENDER = _HWM + """
import atexit, json, sys
atexit.register(lambda: print('SCALE ' + json.dumps({'rss_mib': _hwm()}), flush=True))
sys.argv = ['wgpu-tex', 'render', 'carve', '--model', sys.argv[1], '--size', '512',
            '-o', sys.argv[2]]
from wgpu_tex.apps.cli import run
run()
"""

LOAD = _HWM + """
import json, sys
import trimesh
m = trimesh.load(sys.argv[1])
print('SCALE ' + json.dumps({'rss_mib': _hwm(), 'faces': len(m.faces)}), flush=True)
"""


def torus_ply(path: Path, n_triangles: float) -> int:
    """A closed torus grid of about ``n_triangles`` triangles, written as binary PLY."""
    import numpy as np
    import trimesh
    n = max(8, int(round((n_triangles / 2.0) ** 0.5)))
    m = max(8, int(round(n_triangles / (2.0 * n))))
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    psi, phi = 2 * np.pi * i.ravel() / n, 2 * np.pi * j.ravel() / m
    ring = 1.0 + 0.35 * np.cos(psi)
    v = np.stack([ring * np.cos(phi), ring * np.sin(phi), 0.35 * np.sin(psi)], 1)

    def vid(a, b):
        return (a % n) * m + (b % m)

    a, b = vid(i, j).ravel(), vid(i + 1, j).ravel()
    c, d = vid(i + 1, j + 1).ravel(), vid(i, j + 1).ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    tm = trimesh.Trimesh(v, faces, process=False)
    if tm.volume < 0:
        tm.faces = tm.faces[:, ::-1]
    tm.export(path)
    return len(faces)


def _child(code: str, args, src: Path | None = None) -> dict:
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src) + os.pathsep + env.get("PYTHONPATH", "")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                          text=True, env=env, cwd=str(src or ROOT))
    wall = time.perf_counter() - t0
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("SCALE ")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"child failed ({proc.returncode}): {proc.stderr[-2000:]}")
    out = json.loads(lines[-1][6:])
    out["wall_s"] = wall
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="0.1,1,4", help="million triangles, comma-separated")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--baseline-src", type=Path, default=None,
                    help="another source tree to time the same render with (before a change)")
    ap.add_argument("--out", type=Path, default=HERE / "scale.md")
    args = ap.parse_args(argv)
    sizes = [float(s) for s in args.sizes.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for size in sizes:
            ply = tmp / f"torus_{size:g}M.ply"
            n_tris = torus_ply(ply, size * 1e6)
            runs = {"render": [], "load": [], "baseline": []}
            for r in range(args.repeats):          # interleaved, order alternating
                order = ["render", "load"] + (["baseline"] if args.baseline_src else [])
                if r % 2:
                    order.reverse()
                for kind in order:
                    if kind == "load":
                        runs[kind].append(_child(LOAD, [ply]))
                    else:
                        src = args.baseline_src if kind == "baseline" else None
                        runs[kind].append(_child(RENDER, [ply, tmp / "out.png"], src))
            med = {k: {f: statistics.median(x[f] for x in v) for f in ("wall_s", "rss_mib")}
                   for k, v in runs.items() if v}
            rows.append((size, n_tris, ply.stat().st_size, med))
            print(size, n_tris, json.dumps(med), flush=True)
    lines = ["# Scale: one-shot render of a big mesh file vs trimesh.load alone", "",
             f"`.venv/bin/python bench/scale.py --sizes {args.sizes} --repeats "
             f"{args.repeats}{' --baseline-src DIR' if args.baseline_src else ''}`: a closed "
             "torus grid per size, binary PLY; every number the median of the repeats, each "
             "run in a fresh process (wall time from the parent, including interpreter "
             "start; peak RSS = the child's VmHWM). render = `wgpu-tex render carve --model "
             "FILE --size 512` (load, prepare, upload, draw on lavapipe, PNG); load = "
             "`trimesh.load(FILE)` alone. PyVista is not installed here: no PyVista peer.",
             ""]
    head = "| triangles | file MB | render s | render MiB | load s | load MiB | s ratio | MiB ratio |"
    sep = "|---:|---:|---:|---:|---:|---:|---:|---:|"
    if args.baseline_src:
        head += " before s | before MiB |"
        sep += "---:|---:|"
    lines += [head, sep]
    for size, n_tris, nbytes, med in rows:
        r, ld = med["render"], med["load"]
        line = (f"| {n_tris:,} | {nbytes / 1e6:.1f} | {r['wall_s']:.2f} | {r['rss_mib']:.0f} | "
                f"{ld['wall_s']:.2f} | {ld['rss_mib']:.0f} | {r['wall_s'] / ld['wall_s']:.2f} | "
                f"{r['rss_mib'] / ld['rss_mib']:.2f} |")
        if "baseline" in med:
            line += f" {med['baseline']['wall_s']:.2f} | {med['baseline']['rss_mib']:.0f} |"
        lines.append(line)
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
