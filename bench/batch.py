"""Throughput of ``wgpu-tex batch`` against one ``wgpu-tex render`` process per image.

The jobs: every technique x ``--views`` turns about y with the built-in models, at
``--size`` px. Timed, same run, whole-process wall clock, one after the other:

1. ``separate``: one ``python -m wgpu_tex render`` process per job;
2. ``batch``: one ``python -m wgpu_tex batch`` process for all jobs;
3. ``batch --jobs 2``: two spawned worker processes, each with its own device;
4. ``dask``: ``--executor dask --jobs 2``, a local cluster of two workers (if installed);
5. one more job in a warm batch (the Python API in this process: parse, scene, render,
   PNG, rename), per technique, with the built-in models whatever ``--model`` says, next
   to the floor program's frame time for the same models and size (the floor writes no
   PNG: the PNG write alone is timed too).

Every mode's images are compared with the separate renders' (they must be identical).

    PYTHONPATH=. .venv/bin/python bench/batch.py [--views 8] [--size 256] [--json bench/batch.json]
    PYTHONPATH=. .venv/bin/python bench/batch.py --views 20 --size 512 --model ../shared/data/models/bunny.t --json bench/batch_60.json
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

import numpy as np

REPO = Path(__file__).resolve().parent.parent
TECHNIQUES = ("carve", "mirror", "torus")


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _timed(cmd, cwd) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, env=_env(), cwd=cwd, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.PIPE)
    return time.perf_counter() - t0


def jobs(views: int):
    """(technique, rotate argument, output name) of the shorthand's jobs."""
    from wgpu_tex.apps.turntable import turntable_rotations
    return [(t, ",".join(repr(float(a)) for a in rot), f"{t}_{v}.png")
            for t in TECHNIQUES for v, rot in enumerate(turntable_rotations((0, 0, 0), views))]


MODEL: list[str] = []    # --model: e.g. the bunny for carve and mirror (torus makes its own)


def batch_cmd(out: str, views: int, size: int, *extra):
    models = ["--models", *MODEL] if MODEL else []
    return [sys.executable, "-m", "wgpu_tex", "batch", *TECHNIQUES, *models, "--views",
            str(views), "-o", f"{out}/{{technique}}_{{view}}.png", "--set", f"size={size}",
            "--quiet", *extra]


def identical(a: Path, b: Path) -> bool:
    from wgpu_tex.io import load_image
    names = sorted(p.name for p in a.iterdir())
    return names == sorted(p.name for p in b.iterdir()) and all(
        np.array_equal(load_image(a / n), load_image(b / n)) for n in names)


def floor_ms(size: int) -> dict:
    from wgpu_tex.bench.floor import default_inputs, floor_frame_times
    out = {}
    for tech in TECHNIQUES:
        pos, nrm, tri, tex, uv, bias = default_inputs(tech)
        out[tech] = statistics.median(floor_frame_times(pos, nrm, tri, tex, (size, size), 4, 20,
                                                        texcoords=uv, lod_bias=bias))
    return out


def run(views: int, size: int, log=print) -> dict:
    from wgpu_tex.gpu.device import get_gpu
    n = len(TECHNIQUES) * views
    res = {"adapter": get_gpu().summary(), "jobs": n, "size": size, "cpus": os.cpu_count(),
           "model": MODEL[0] if MODEL else "built-in",
           "load_average": [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None}
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        _timed(batch_cmd("warm", views, size), cwd)     # warm the caches (marble, shaders)
        t0 = time.perf_counter()
        for tech, rot, name in jobs(views):
            model = ["--model", MODEL[0]] if MODEL and tech != "torus" else []
            subprocess.run([sys.executable, "-m", "wgpu_tex", "render", tech, "--size", str(size),
                            f"--rotate={rot}", "-o", f"separate/{name}", *model], env=_env(), cwd=cwd,
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        modes = {"separate": time.perf_counter() - t0}
        log(f"separate: {modes['separate']:.1f} s")
        runs = {"batch": (), "batch --jobs 2": ("--jobs", "2")}
        try:
            import distributed  # noqa: F401
            runs["dask local cluster, 2 workers"] = ("--executor", "dask", "--jobs", "2")
        except ImportError:
            log("dask distributed not installed: no cluster run")
        same = {}
        for k, (mode, extra) in enumerate(runs.items()):
            modes[mode] = _timed(batch_cmd(f"m{k}", views, size, *extra), cwd)
            same[mode] = identical(cwd / "separate", cwd / f"m{k}")
            log(f"{mode}: {modes[mode]:.1f} s, identical to separate: {same[mode]}")
        per_image, png = in_process_ms(views, size, cwd)
    res["seconds"] = {m: round(s, 2) for m, s in modes.items()}
    res["images_per_s"] = {m: round(n / s, 2) for m, s in modes.items()}
    res["ratio_to_separate"] = {m: round(modes["separate"] / s, 2) for m, s in modes.items()}
    res["identical_to_separate"] = same
    fl = floor_ms(size)
    res["batch_ms_per_image_in_process"] = {t: round(v, 1) for t, v in per_image.items()}
    res["png_write_ms"] = round(png, 1)
    res["floor_frame_ms"] = {t: round(v, 1) for t, v in fl.items()}
    res["per_image_over_floor"] = {t: round(per_image[t] / fl[t], 2) for t in TECHNIQUES}
    return res


def in_process_ms(views: int, size: int, cwd: Path):
    """Per technique: median wall ms of one more job in a warm batch (parse, scene, render,
    PNG, rename), by the Python API in this process; and the median PNG write alone."""
    from wgpu_tex.apps.batch import batch
    from wgpu_tex.io import save_image
    per = {}
    for tech, rot, name in jobs(max(views, 4)):
        row = {"technique": tech, "size": size, "rotate": rot}   # the floor's models
        list(batch([dict(row, output=str(cwd / "warm2" / name))]))
        times = []
        for k in range(5):
            t0 = time.perf_counter()
            list(batch([dict(row, output=str(cwd / f"api{k}" / name))]))
            times.append((time.perf_counter() - t0) * 1e3)
        per.setdefault(tech, []).append(statistics.median(times))
    from wgpu_tex.io import load_image
    img = load_image(cwd / "warm2" / name)
    png = []
    for k in range(10):
        t0 = time.perf_counter()
        save_image(cwd / f"png{k}.png", img)
        png.append((time.perf_counter() - t0) * 1e3)
    return {t: statistics.median(v) for t, v in per.items()}, statistics.median(png)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--views", type=int, default=8, help="views per technique (default 8: 24 jobs)")
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--model", default=None, help="mesh for carve and mirror (default: built-in)")
    p.add_argument("--json", default=None, help="write the results here")
    a = p.parse_args(argv)
    if a.model:
        MODEL[:] = [os.path.abspath(a.model)]
    result = run(a.views, a.size)
    print(json.dumps(result, indent=1))
    if a.json:
        tmp = Path(a.json).with_suffix(".json.tmp")
        tmp.write_text(json.dumps(result, indent=1) + "\n")
        os.replace(tmp, a.json)
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
