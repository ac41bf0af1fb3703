"""Scale: the cost of drawing a big mesh file, against reading it with trimesh alone and
against PyVista (VTK) reading and drawing it offscreen; per-frame time; a batch's memory.

1. One shot. For each size (default 0.1, 1, 4 and 8 million triangles) a closed torus grid
   is written as binary PLY (trimesh's export), then, each in a fresh process,
   interleaved, ``--repeats`` times: ``wgpu-tex render carve --model FILE --size 512``
   (interpreter start, load, prepare, GPU upload, draw, PNG), ``trimesh.load(FILE)``
   alone, and PyVista's ``pv.read(FILE)`` + an offscreen 512x512 ``Plotter.screenshot``
   (VTK's EGL window: ``pv.OFF_SCREEN = True``). Wall time (the parent's clock around
   the child), peak RSS (the child's VmHWM at exit), and the ratios.
2. Per frame. In one process per renderer and size: the model loaded once, then
   ``--frames`` frames at 512x512 each turned 10 degrees more about y, each read back to
   a host array (wgpu-tex: ``Renderer.render``; PyVista: the camera's azimuth, ``render()`` and
   ``screenshot(return_img=True)``); the median after the first.
3. A batch: ``--batch-models`` torus PLYs (``--batch-triangles`` each, shapes varied) and
   ``--batch-jobs`` jobs over them, model after model, one ``wgpu-tex batch`` process
   with ``WGPU_TEX_BATCH_CACHE=--batch-budget``; its RSS sampled every 0.2 s. With
   ``--baseline-src DIR`` (e.g. ``git archive HEAD | tar -x -C DIR``: the code before a
   change) the same batch from that tree too.

Writes bench/scale.json, bench/scale.md and bench/scale.png (log-log time and memory
against triangles; the batch's RSS over time). PyVista and VTK are the ``peers`` extra
(``pip install -e .[peers]``); without them the PyVista columns are left out.

    .venv/bin/python bench/scale.py [--sizes 0.1,1,4,8] [--repeats 2] [--frames 6]
        [--batch-models 20 --batch-jobs 200] [--baseline-src DIR] [--skip oneshot,frames,batch]
"""
from __future__ import annotations

import argparse
import csv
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

# the floors, in the same run: the bare device alone (wgpu's adapter and device on the
# first adapter device.py picks), and the same render of the built-in knot (the renderer's
# fixed cost: device, pipelines and their JIT, the marble texture, a frame)
DEVICE = _HWM + """
import json
from wgpu_tex.gpu.device import get_gpu
get_gpu()
print('SCALE ' + json.dumps({'rss_mib': _hwm()}), flush=True)
"""

FLOOR = _HWM + """
import atexit, json, sys
atexit.register(lambda: print('SCALE ' + json.dumps({'rss_mib': _hwm()}), flush=True))
sys.argv = ['wgpu-tex', 'render', 'carve', '--size', '512', '-o', sys.argv[2]]
from wgpu_tex.apps.cli import run
run()
"""

IMPORT = _HWM + """
import json
import trimesh
print('SCALE ' + json.dumps({'rss_mib': _hwm()}), flush=True)
"""

LOAD = _HWM + """
import json, sys
import trimesh
m = trimesh.load(sys.argv[1])
print('SCALE ' + json.dumps({'rss_mib': _hwm(), 'faces': len(m.faces)}), flush=True)
"""

PYVISTA = _HWM + """
import json, sys
import pyvista as pv
pv.OFF_SCREEN = True
mesh = pv.read(sys.argv[1])
plotter = pv.Plotter(off_screen=True, window_size=(512, 512))
plotter.add_mesh(mesh)
plotter.screenshot(sys.argv[2])
print('SCALE ' + json.dumps({'rss_mib': _hwm(), 'faces': int(mesh.n_cells),
                             'window': plotter.ren_win.GetClassName()}), flush=True)
"""

FRAMES_WGPU = _HWM + """
import json, sys, time
import wgpu_tex
from wgpu_tex.gpu.renderer import default_renderer
objs = wgpu_tex.make_objects('carve', sys.argv[1])
scene = wgpu_tex.make_scene(objs, size=512)
r = default_renderer()
times = []
for k in range(int(sys.argv[2])):
    objs[0].rotation = (0.0, 10.0 * k, 0.0)
    t0 = time.perf_counter()
    img = r.render(scene)
    times.append(time.perf_counter() - t0)
print('SCALE ' + json.dumps({'rss_mib': _hwm(), 'frames': times, 'shape': img.shape}), flush=True)
"""

FRAMES_PYVISTA = _HWM + """
import json, sys, time
import pyvista as pv
pv.OFF_SCREEN = True
plotter = pv.Plotter(off_screen=True, window_size=(512, 512))
plotter.add_mesh(pv.read(sys.argv[1]))
times = []
for k in range(int(sys.argv[2])):
    plotter.camera.azimuth = 10.0 * k
    t0 = time.perf_counter()
    plotter.render()
    img = plotter.screenshot(return_img=True)
    times.append(time.perf_counter() - t0)
print('SCALE ' + json.dumps({'rss_mib': _hwm(), 'frames': times, 'shape': img.shape}), flush=True)
"""


def torus_ply(path: Path, n_triangles: float, tube: float = 0.35) -> int:
    """A closed torus grid of about ``n_triangles`` triangles (tube radius ``tube``, ring
    radius 1), written as binary PLY."""
    import numpy as np
    import trimesh
    n = max(8, int(round((n_triangles / 2.0) ** 0.5)))
    m = max(8, int(round(n_triangles / (2.0 * n))))
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    psi, phi = 2 * np.pi * i.ravel() / n, 2 * np.pi * j.ravel() / m
    ring = 1.0 + tube * np.cos(psi)
    v = np.stack([ring * np.cos(phi), ring * np.sin(phi), tube * np.sin(psi)], 1)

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


def _env(src: Path | None) -> dict:
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _child(code: str, args, src: Path | None = None, env: dict | None = None) -> dict:
    import resource
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                          text=True, env={**_env(src), **(env or {})}, cwd=str(src or ROOT))
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("SCALE ")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"child failed ({proc.returncode}): {proc.stderr[-2000:]}")
    out = json.loads(lines[-1][6:])
    out["wall_s"] = wall
    out["cpu_s"] = cpu
    return out


def have_pyvista() -> bool:
    try:
        import pyvista  # noqa: F401
        import vtk  # noqa: F401
    except ImportError:
        return False
    return True


# kind -> (child code, extra environment); "inline": the same render with lavapipe
# rasterizing on the thread that submits (LP_NUM_THREADS=0: no scenes queued for its
# rasterizer threads), which bounds what its binning holds at the cost of its threads;
# "uncut": the draw not cut into pieces (WGPU_TEX_DRAW_CHUNK=0); "glibc": glibc's own heap
# policy (WGPU_TEX_MAP_THRESHOLD=0): what each of the two measures does, in the same runs
ONE_SHOT_RUNS = {"render": (RENDER, None), "load": (LOAD, None), "pyvista": (PYVISTA, None),
                 "inline": (RENDER, {"LP_NUM_THREADS": "0"}), "device": (DEVICE, None),
                 "floor": (FLOOR, None), "import": (IMPORT, None),
                 "uncut": (RENDER, {"WGPU_TEX_DRAW_CHUNK": "0"}),
                 "glibc": (RENDER, {"WGPU_TEX_MAP_THRESHOLD": "0"})}
ONE_SHOT_FLOORS = ("inline", "device", "floor", "import", "uncut", "glibc")


def one_shot(sizes, repeats, tmp: Path, peers: bool) -> list:
    rows = []
    for size in sizes:
        ply = tmp / f"torus_{size:g}M.ply"
        n_tris = torus_ply(ply, size * 1e6)
        kinds = ["render", "load"] + (["pyvista"] if peers else []) + list(ONE_SHOT_FLOORS)
        runs = {k: [] for k in kinds}
        for r in range(repeats):          # interleaved, order alternating
            for kind in (kinds if r % 2 == 0 else kinds[::-1]):
                code, env = ONE_SHOT_RUNS[kind]
                runs[kind].append(_child(code, [ply, tmp / f"out_{kind}.png"], env=env))
        med = {k: {f: statistics.median(x[f] for x in v) for f in ("wall_s", "cpu_s", "rss_mib")}
               for k, v in runs.items()}
        rows.append({"millions": size, "triangles": n_tris, "file_bytes": ply.stat().st_size,
                     "load_avg_1min": os.getloadavg()[0], **med})
        print("one-shot", size, n_tris, json.dumps(med), flush=True)
        ply.unlink()
    return rows


def per_frame(sizes, frames, tmp: Path, peers: bool) -> list:
    rows = []
    for size in sizes:
        ply = tmp / f"torus_{size:g}M.ply"
        n_tris = torus_ply(ply, size * 1e6)
        row = {"millions": size, "triangles": n_tris}
        for kind, code in (("wgpu_tex", FRAMES_WGPU), ("pyvista", FRAMES_PYVISTA)):
            if kind == "pyvista" and not peers:
                continue
            out = _child(code, [ply, frames])
            row[kind] = {"frame_s": statistics.median(out["frames"][1:]),
                         "first_s": out["frames"][0], "rss_mib": out["rss_mib"]}
        rows.append(row)
        print("per-frame", size, json.dumps(row), flush=True)
        ply.unlink()
    return rows


def _sample_rss(cmd, env, cwd) -> tuple[list, float, int]:
    """Run ``cmd``, sampling its VmRSS every 0.2 s: ([(t, MiB)], wall, returncode)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    samples = []
    while proc.poll() is None:
        try:
            for line in open(f"/proc/{proc.pid}/status"):
                if line.startswith("VmRSS"):
                    samples.append((time.perf_counter() - t0, int(line.split()[1]) / 1024.0))
        except OSError:
            pass
        time.sleep(0.2)
    err = proc.stderr.read()
    if proc.returncode != 0:
        raise RuntimeError(f"batch failed ({proc.returncode}): {err[-2000:]}")
    return samples, time.perf_counter() - t0, proc.returncode


def batch_memory(n_models, n_jobs, triangles, budget, tmp: Path, baseline: Path | None):
    folder = tmp / "batch"
    folder.mkdir()
    models = []
    for k in range(n_models):
        name = f"m{k:02d}.ply"
        mix = ((k * 7) % n_models) / max(1, n_models - 1)     # sizes shuffled, no trend
        n = torus_ply(folder / name, triangles * (0.75 + 0.5 * mix),
                      tube=0.2 + 0.3 * k / max(1, n_models - 1))
        models.append((name, n))
    per = max(1, n_jobs // n_models)
    with open(folder / "jobs.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["technique", "model", "size", "msaa", "rotate", "output"])
        for j in range(n_jobs):
            name = models[min(j // per, n_models - 1)][0]
            w.writerow(["carve", name, 128, 1, f"0,{(j % per) * 36},0", f"out/{j:03d}.png"])
    out = {"models": n_models, "jobs": n_jobs, "triangles": [n for _, n in models],
           "budget": budget, "runs": {}}
    for label, src in (("wgpu_tex", None), ("before", baseline)):
        if label == "before" and src is None:
            continue
        for png in (folder / "out").glob("*.png") if (folder / "out").exists() else ():
            png.unlink()
        env = _env(src)
        env["WGPU_TEX_BATCH_CACHE"] = budget
        samples, wall, _ = _sample_rss([sys.executable, "-m", "wgpu_tex", "batch",
                                        str(folder / "jobs.csv")], env, str(src or ROOT))
        written = len(list((folder / "out").glob("*.png")))
        out["runs"][label] = {"samples": samples, "wall_s": wall, "written": written,
                              "peak_mib": max(m for _, m in samples)}
        print("batch", label, f"{wall:.1f} s, peak {out['runs'][label]['peak_mib']:.0f} MiB, "
              f"{written} written", flush=True)
    return out


def plot(results, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    rows = results.get("one_shot", [])
    names = {"render": "wgpu-tex render (one shot)", "load": "trimesh.load alone",
             "pyvista": "PyVista read + offscreen screenshot"}
    for kind, style in (("render", "o-"), ("load", "s--"), ("pyvista", "^-.")):
        pts = [(r["triangles"], r[kind]) for r in rows if kind in r]
        if pts:
            x = [p[0] for p in pts]
            axes[0].plot(x, [p[1]["wall_s"] for p in pts], style, label=names[kind])
            axes[1].plot(x, [p[1]["rss_mib"] for p in pts], style, label=names[kind])
    bounded = [r for r in rows if "floor" in r]
    if bounded:     # the floor plus what trimesh holds for the mesh: the estimate
        axes[1].plot([r["triangles"] for r in bounded],
                     [r["floor"]["rss_mib"] + r["load"]["rss_mib"] - r["import"]["rss_mib"]
                      for r in bounded], "k:", label="renderer floor + mesh parsed (estimate)")
        axes[1].plot([r["triangles"] for r in bounded],
                     [1.5 * r["load"]["rss_mib"] for r in bounded], color="grey", ls="--",
                     lw=0.8, label="1.5 x trimesh.load")
    frames = results.get("per_frame", [])
    for kind, style in (("wgpu_tex", "o:"), ("pyvista", "^:")):
        pts = [(r["triangles"], r[kind]["frame_s"]) for r in frames if kind in r]
        if pts:
            axes[0].plot(*zip(*pts), style, label=f"{kind.replace('_', '-')} per frame")
    for ax, label in ((axes[0], "seconds"), (axes[1], "peak RSS, MiB")):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("triangles")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title("time (llvmpipe, 2 shared cores)")
    axes[1].set_title("peak memory")
    b = results.get("batch")
    if b:
        for label, run in b["runs"].items():
            t, m = zip(*run["samples"])
            axes[2].plot(t, m, label=f"{label.replace('_', '-')} ({run['written']} images)")
        axes[2].axhline(b["base_mib"] + b["budget_mib"], color="grey", ls="--",
                        label="start-up + cache budget")
        axes[2].set_xlabel("seconds")
        axes[2].set_ylabel("RSS, MiB")
        axes[2].set_title(f"batch: {b['jobs']} jobs over {b['models']} models")
        axes[2].legend(fontsize=8)
        axes[2].grid(True, alpha=0.3)
    fig.tight_layout()
    from wgpu_tex.io.atomic import atomic_path
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")


def _fmt(x, spec=".2f"):
    return "" if x is None else format(x, spec)


def _bounds_table(rows) -> list:
    """The one-shot memory and time against the floors measured in the same run."""
    out = ["What bounds the ratios, measured in the same runs: *device* = wgpu's adapter and "
           "device alone (no pipeline, no texture); *floor* = the same `render` of the "
           "built-in knot (the renderer's fixed cost: device, pipelines and lavapipe's JIT "
           "of them, the marble texture, one frame). Every render holds at least the "
           "floor, so *floor / load* is a hard lower bound on RSS / load on this adapter. "
           "*import* = `import trimesh` alone, so load - import is what trimesh holds for "
           "the mesh itself; *floor + parse* adds it to the floor: what a render that "
           "reads the file with trimesh (as wgpu-tex does) holds if the parse's peak meets "
           "the renderer's, an estimate rather than a bound (the parse's memory is freed "
           "before the device opens, which is how 8 M comes in under it). *inline* = the "
           "same render with `LP_NUM_THREADS=0` (lavapipe rasterizes on the submitting "
           "thread, so it queues no binned scenes for its rasterizer threads): what the "
           "queued scenes of a big draw add to the peak, against the time its threads "
           "save.", "",
           "| triangles | device MiB | floor MiB | floor / load | import MiB | floor + parse "
           "MiB | floor + parse / load | render MiB / load | inline MiB | inline MiB / load "
           "| floor s | inline s | inline s / load |", "|" + "---:|" * 13]
    for r in rows:
        ld, rd, il = r["load"], r["render"], r["inline"]
        parse = r["floor"]["rss_mib"] + ld["rss_mib"] - r["import"]["rss_mib"]
        out.append(
            f"| {r['triangles']:,} | {r['device']['rss_mib']:.0f} | "
            f"{r['floor']['rss_mib']:.0f} | {r['floor']['rss_mib'] / ld['rss_mib']:.2f} | "
            f"{r['import']['rss_mib']:.0f} | {parse:.0f} | "
            f"{parse / ld['rss_mib']:.2f} | {rd['rss_mib'] / ld['rss_mib']:.2f} | "
            f"{il['rss_mib']:.0f} | {il['rss_mib'] / ld['rss_mib']:.2f} | "
            f"{r['floor']['wall_s']:.2f} | {il['wall_s']:.2f} | "
            f"{il['wall_s'] / ld['wall_s']:.2f} |")
    return out + [""]


def _measures_table(rows) -> list:
    """The render against itself with each memory measure turned off, in the same runs."""
    out = ["What the two memory measures do, in the same runs: *uncut* = the same render "
           "with its draw in one piece (`WGPU_TEX_DRAW_CHUNK=0`; by default a CPU adapter's "
           "draw of over 65,536 triangles is cut into up to 16 submits, two in flight); "
           "*glibc* = with glibc's own heap policy (`WGPU_TEX_MAP_THRESHOLD=0`; by default "
           "the command maps blocks of 4 MiB or more on their own while the model loads, "
           "wgpu_tex/apps/heap.py).", "",
           "| triangles | render MiB | uncut MiB | glibc MiB | render MiB / load | uncut / "
           "load | glibc / load | render s | uncut s | glibc s | render s / load | uncut s / "
           "load | glibc s / load |", "|" + "---:|" * 13]
    for r in rows:
        ld = r["load"]
        runs = [r["render"], r["uncut"], r["glibc"]]
        out.append(f"| {r['triangles']:,} | " +
                   " | ".join(f"{x['rss_mib']:.0f}" for x in runs) + " | " +
                   " | ".join(f"{x['rss_mib'] / ld['rss_mib']:.2f}" for x in runs) + " | " +
                   " | ".join(f"{x['wall_s']:.2f}" for x in runs) + " | " +
                   " | ".join(f"{x['wall_s'] / ld['wall_s']:.2f}" for x in runs) + " |")
    return out + [""]


def markdown(results, args) -> str:
    # the frame count the per-frame part ran with (its own argv: it may have been skipped now)
    fargv = results.get("argv_frames", args.argv)
    n_frames = (int(fargv[fargv.index("--frames") + 1]) if "--frames" in fargv
                else args.frames)

    def cmd(part):
        return ("`.venv/bin/python bench/scale.py "
                f"{' '.join(results.get('argv_' + part, args.argv))}`")

    lines = ["# Scale: big meshes, one shot and per frame, against trimesh and PyVista; a "
             "batch's memory", "",
             f"Made by `bench/scale.py` (each part's command under its heading) on "
             f"{results.get('adapter', 'llvmpipe')}, 2 shared CPU cores (other renders "
             "running beside it: the ratios, each measured in the same run, are what to "
             "read). Every number is the median of the repeats, each run in a fresh process, "
             "interleaved. Model: a closed torus grid, binary PLY. render = `wgpu-tex "
             "render carve --model FILE --size 512`; load = `trimesh.load(FILE)` alone; "
             "PyVista = `pv.read(FILE)` + an offscreen 512x512 screenshot (VTK "
             f"{results.get('vtk', '?')}, {results.get('pyvista_window', 'EGL')}; installed "
             "with the `peers` extra: `pip install -e .[peers]`).", ""]
    rows = results.get("one_shot", [])
    if rows:
        lines += ["## One shot", "", cmd("oneshot"), "",
                  "| triangles | file MB | render s | load s | PyVista s | render / load | "
                  "render / PyVista | render MiB | load MiB | PyVista MiB | MiB / load | "
                  "MiB / PyVista |", "|" + "---:|" * 12]
        for r in rows:
            rd, ld, pv = r["render"], r["load"], r.get("pyvista")
            lines.append(
                f"| {r['triangles']:,} | {r['file_bytes'] / 1e6:.1f} | {rd['wall_s']:.2f} | "
                f"{ld['wall_s']:.2f} | {_fmt(pv and pv['wall_s'])} | "
                f"{rd['wall_s'] / ld['wall_s']:.2f} | "
                f"{_fmt(pv and rd['wall_s'] / pv['wall_s'])} | {rd['rss_mib']:.0f} | "
                f"{ld['rss_mib']:.0f} | {_fmt(pv and pv['rss_mib'], '.0f')} | "
                f"{rd['rss_mib'] / ld['rss_mib']:.2f} | "
                f"{_fmt(pv and rd['rss_mib'] / pv['rss_mib'])} |")
        lines.append("")
        if all("floor" in r for r in rows):
            lines += _bounds_table(rows)
        if all("uncut" in r and "glibc" in r for r in rows):
            lines += _measures_table(rows)
        if all("load_avg_1min" in r for r in rows):
            lines += ["The machine's 1-minute load average after each size's runs: " +
                      ", ".join(f"{r['load_avg_1min']:.1f}" for r in rows) +
                      " (2 cores).", ""]
        elif results.get("one_shot_load"):
            lines += [results["one_shot_load"], ""]
        if all("cpu_s" in r["render"] for r in rows):
            lines += ["CPU time (user + system, all threads: lavapipe draws on every core) of "
                      "the same runs, less moved by the other jobs on the machine than wall "
                      "time:", "",
                      "| triangles | render CPU s | load CPU s | PyVista CPU s | render / load "
                      "| render / PyVista |", "|" + "---:|" * 6]
            for r in rows:
                rd, ld, pv = r["render"], r["load"], r.get("pyvista")
                lines.append(f"| {r['triangles']:,} | {rd['cpu_s']:.2f} | {ld['cpu_s']:.2f} | "
                             f"{_fmt(pv and pv['cpu_s'])} | {rd['cpu_s'] / ld['cpu_s']:.2f} | "
                             f"{_fmt(pv and rd['cpu_s'] / pv['cpu_s'])} |")
            lines.append("")
    frames = results.get("per_frame", [])
    if frames:
        lines += ["## Per frame", "", cmd("frames"), "",
                  f"One process per renderer and size, the model loaded once, {n_frames} "
                  "frames at 512x512 each turned 10 degrees about y and read back to a host "
                  "array; the median frame after the first (the first: its own column).", "",
                  "| triangles | wgpu-tex frame ms | PyVista frame ms | wgpu-tex / PyVista | "
                  "wgpu-tex first ms | PyVista first ms |", "|" + "---:|" * 6]
        for r in frames:
            w, p = r["wgpu_tex"], r.get("pyvista")
            lines.append(f"| {r['triangles']:,} | {w['frame_s'] * 1e3:.0f} | "
                         f"{_fmt(p and p['frame_s'] * 1e3, '.0f')} | "
                         f"{_fmt(p and w['frame_s'] / p['frame_s'])} | "
                         f"{w['first_s'] * 1e3:.0f} | {_fmt(p and p['first_s'] * 1e3, '.0f')} |")
        lines.append("")
    b = results.get("batch")
    if b:
        lines += ["## A batch's memory", "", cmd("batch"), "",
                  f"{b['jobs']} jobs (`carve`, 128x128, msaa 1) over {b['models']} torus "
                  f"models of {min(b['triangles']):,} to {max(b['triangles']):,} triangles "
                  f"({sum(b['triangles']):,} in all), model after model, in one `wgpu-tex "
                  f"batch` process; WGPU_TEX_BATCH_CACHE={b['budget']}. RSS sampled every "
                  "0.2 s. The budget bounds what the object cache keeps alive (3 bytes "
                  "per byte of a model's arrays, wgpu_tex.apps.object_cache); the job in "
                  "hand adds its own working set on top (its model's load and lavapipe's "
                  "draw), and the freed models' heap pages go back after each eviction.", "",
                  "| run | wall s | images | RSS after start-up MiB | peak RSS MiB | "
                  "start-up + budget MiB |", "|---|---:|---:|---:|---:|---:|"]
        for label, run in b["runs"].items():
            lines.append(f"| {label.replace('_', '-')} | {run['wall_s']:.1f} | "
                         f"{run['written']} | {b['base_mib']:.0f} | {run['peak_mib']:.0f} | "
                         f"{b['base_mib'] + b['budget_mib']:.0f} |")
        lines.append("")
    lines += ["![time and memory against triangles, log-log; the batch's RSS over time]"
              "(scale.png)", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="0.1,1,4,8", help="million triangles, comma-separated")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--frame-sizes", default=None, help="default: --sizes")
    ap.add_argument("--batch-models", type=int, default=20)
    ap.add_argument("--batch-jobs", type=int, default=200)
    ap.add_argument("--batch-triangles", type=float, default=400_000)
    ap.add_argument("--batch-budget", default="256M")
    ap.add_argument("--baseline-src", type=Path, default=None,
                    help="another source tree to run the batch with (before a change)")
    ap.add_argument("--skip", default="", help="any of oneshot,frames,batch")
    ap.add_argument("--out", type=Path, default=HERE / "scale.md")
    args = ap.parse_args(argv)
    args.argv = list(argv if argv is not None else sys.argv[1:])
    sizes = [float(s) for s in args.sizes.split(",")]
    frame_sizes = [float(s) for s in (args.frame_sizes or args.sizes).split(",")]
    skip = set(filter(None, args.skip.split(",")))
    peers = have_pyvista()
    results: dict = {"adapter": "llvmpipe (lavapipe)"}
    if peers:
        import pyvista
        import vtk
        results["vtk"] = vtk.vtkVersion.GetVTKVersion()
        results["pyvista"] = pyvista.__version__
    jpath = args.out.with_suffix(".json")
    if jpath.exists():      # parts skipped this time keep their last results
        results = {**json.loads(jpath.read_text()), **results}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if "oneshot" not in skip:
            results["one_shot"] = one_shot(sizes, args.repeats, tmp, peers)
            results["argv_oneshot"] = args.argv
        if "frames" not in skip:
            results["per_frame"] = per_frame(frame_sizes, args.frames, tmp, peers)
            results["argv_frames"] = args.argv
        if "batch" not in skip:
            results["argv_batch"] = args.argv
            from wgpu_tex.io.limits import parse_bytes
            b = batch_memory(args.batch_models, args.batch_jobs, args.batch_triangles,
                             args.batch_budget, tmp, args.baseline_src)
            b["base_mib"] = _startup_rss(tmp)
            b["budget_mib"] = parse_bytes(args.batch_budget) / 2**20
            results["batch"] = b
    results["argv"] = args.argv
    from wgpu_tex.io.atomic import write_text
    write_text(jpath, json.dumps(results, indent=1) + "\n")
    plot(results, args.out.with_suffix(".png"))
    write_text(args.out, markdown(results, args))
    print(args.out.read_text())
    return 0


STARTUP = _HWM + """
import json
import wgpu_tex
from wgpu_tex.gpu.renderer import default_renderer
wgpu_tex.render('carve', 'builtin:knot', size=128, msaa=1, renderer=default_renderer())
print('SCALE ' + json.dumps({'rss_mib': _hwm()}), flush=True)
"""


def _startup_rss(tmp: Path) -> float:
    """Peak RSS of a process that opened the device and drew one small built-in model:
    what a batch holds before any model of its own."""
    return _child(STARTUP, [])["rss_mib"]


if __name__ == "__main__":
    sys.exit(main())
