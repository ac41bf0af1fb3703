"""Throughput of ``wgpu-tex batch`` against one ``wgpu-tex render`` process per image, and
a batch's time per image against the floor program's frame for the same jobs.

The jobs: carve, mirror and torus x ``--views`` turns about y, carve and mirror on
``--model`` (default the built-in models), torus with its own geometry, at ``--size`` px,
msaa 4 (the command's default). One run:

1. whole-process wall clock, the separate renders split in three parts interleaved with
   the others (so a change of machine load falls on every mode):
   ``separate`` (one ``python -m wgpu_tex render`` process per job), ``batch`` (one
   ``python -m wgpu_tex batch`` process), ``batch --jobs 2`` (two spawned worker
   processes, each with its own device), ``dask`` (``--executor dask --jobs 2``: a local
   cluster of two workers; images sent back and written by the driver); every mode's
   images compared with the separate renders' (they must be identical);
2. in this process, per technique, ``--rounds`` rounds over the same jobs of: the batch's
   job without its write (parse, scene object, render, readback), right after it the
   renderer alone drawing the same frame (``Renderer.render`` of a built scene), then the
   floor's frame (draw + readback) with the same uploaded triangles, texture levels, LOD
   bias and that job's model-view-projection, then the floor's frame followed by the PNG
   write (``io.save_image``: encode, temporary file, rename); then all the technique's
   jobs through the batch with their PNGs (a writer thread encodes and writes while the
   next job renders) and the floor's frame-then-PNG for the same jobs. Odd rounds take
   the four per-job steps in the reverse order. The target (:data:`TARGET`): per image,
   the batch with its PNG within 1.15x of the floor's frame then PNG;
3. worker memory over a long batch (``--memory-jobs``, small carve jobs on a dask
   LocalCluster of two worker processes, every result sent back): each worker's RSS
   sampled as the results come in, and its growth after the warm-up.

    PYTHONPATH=. .venv/bin/python bench/batch.py --views 20 --size 512 --model ../shared/data/models/bunny.t --json bench/batch_60.json
    PYTHONPATH=. .venv/bin/python bench/batch.py [--views 8] [--size 256] [--memory-jobs 400] [--json bench/batch.json --md bench/batch.md]
"""
from __future__ import annotations

import argparse
import functools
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
TARGET = 1.15     # per image: the batch with its PNG over the floor's frame then PNG


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _run(cmd, cwd):
    subprocess.run(cmd, env=_env(), cwd=cwd, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.PIPE)


def _timed(cmd, cwd) -> float:
    t0 = time.perf_counter()
    _run(cmd, cwd)
    return time.perf_counter() - t0


def _load() -> list | None:
    return [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None


def jobs(views: int, model: str | None, size: int):
    """(technique, ``render`` options, output name) of the shorthand's jobs."""
    from wgpu_tex.apps.turntable import turntable_rotations
    out = []
    for t in TECHNIQUES:
        extra = ["--model", model] if model and t != "torus" else []
        for v, rot in enumerate(turntable_rotations((0, 0, 0), views)):
            r = ",".join(repr(float(a)) for a in rot)
            out.append((t, ["--size", str(size), f"--rotate={r}", *extra], f"{t}_{v}.png"))
    return out


def batch_cmd(out: str, views: int, size: int, model: str | None, *extra):
    models = ["--models", model] if model else []
    return [sys.executable, "-m", "wgpu_tex", "batch", *TECHNIQUES, *models, "--views",
            str(views), "-o", f"{out}/{{technique}}_{{view}}.png", "--set", f"size={size}",
            "--quiet", *extra]


def identical(a: Path, b: Path) -> bool:
    from wgpu_tex.io import load_image
    names = sorted(p.name for p in a.iterdir())
    return names == sorted(p.name for p in b.iterdir()) and all(
        np.array_equal(load_image(a / n), load_image(b / n)) for n in names)


def processes(views: int, size: int, model: str | None, cwd: Path, log=print) -> dict:
    """Part 1: whole-process seconds of each mode, and whether its images equal the
    separate renders'."""
    todo = jobs(views, model, size)
    n = len(todo)
    _run(batch_cmd("warm", views, size, model), cwd)     # warm the caches (marble, shaders)
    runs = {"batch": (), "batch --jobs 2": ("--jobs", "2")}
    try:
        import distributed  # noqa: F401
        runs["dask local cluster, 2 workers"] = ("--executor", "dask", "--jobs", "2")
    except ImportError:
        log("dask distributed not installed: no cluster run")
    (cwd / "separate").mkdir()           # render, unlike batch, makes no folders
    thirds = [todo[k::3] for k in range(3)]
    secs = {"separate": 0.0}
    for k, (mode, extra) in enumerate(runs.items()):
        t0 = time.perf_counter()
        for tech, opts, name in thirds[k]:
            _run([sys.executable, "-m", "wgpu_tex", "render", tech, *opts, "-o",
                  f"separate/{name}"], cwd)
        secs["separate"] += time.perf_counter() - t0
        secs[mode] = _timed(batch_cmd(f"m{k}", views, size, model, *extra), cwd)
        log(f"{mode}: {secs[mode]:.1f} s ({n / secs[mode]:.2f} images/s)")
    for part in thirds[len(runs):]:          # without dask: the separate renders left
        for tech, opts, name in part:
            _run([sys.executable, "-m", "wgpu_tex", "render", tech, *opts, "-o",
                  f"separate/{name}"], cwd)
    log(f"separate: {secs['separate']:.1f} s")
    same = {m: identical(cwd / "separate", cwd / f"m{k}") for k, m in enumerate(runs)}
    pngs = list((cwd / "separate").iterdir())
    return {"seconds": {m: round(s, 2) for m, s in secs.items()},
            "images_per_s": {m: round(n / s, 2) for m, s in secs.items()},
            "ratio_to_separate": {m: round(secs["separate"] / s, 2) for m, s in secs.items()},
            "separate_s_per_process": round(secs["separate"] / n, 2),
            "png_kib_per_image": round(sum(p.stat().st_size for p in pngs) / len(pngs) / 1024, 1),
            "identical_to_separate": same}


def _floor_for(floor_mod, r, job_obj, size: int):
    """The floor drawing what the renderer uploaded for ``job_obj`` (its last render)."""
    from wgpu_tex import techniques
    from wgpu_tex.harness.benchmark import _bias, _levels
    from wgpu_tex.scene import geometry
    st = r.object_state(job_obj)
    if job_obj.mesh is not None:
        prep = geometry.prepared(job_obj.mesh)
        pos, nrm, tri, uv = prep.positions_rel, prep.normals, prep.triangles, None
    else:      # generated on the GPU: read back the very buffers the renderer drew
        pos = r.read_buffer(st.buffers["position"], np.float32).reshape(-1, 3)
        nrm = r.read_buffer(st.buffers["normal"], np.float32).reshape(-1, 3)
        uv = r.read_buffer(st.buffers["uv"], np.float32).reshape(-1, 2)
        tri = r.read_buffer(st.buffers["index"], np.uint32).reshape(-1, 3)
    tech = techniques.get(job_obj.technique)
    tex = job_obj.texture or techniques.default_texture(tech.texture.default)
    return floor_mod.Floor(pos, nrm, tri, _levels(tex), size, 4, texcoords=uv,
                           device=r.device, lod_bias=_bias(job_obj)), len(tri)


def _mvp(r) -> np.ndarray:
    """The renderer's model-view-projection of its last frame's one object."""
    view = r.last_view
    o = view.objects[0]
    model = np.eye(4)
    model[:3, :3] = np.asarray(o.rotation) * float(o.scale)
    model[:3, 3] = o.offset
    return view.gpu_camera.view_proj() @ model


def in_process(views: int, size: int, model: str | None, cwd: Path, rounds: int, log=print) -> dict:
    """Part 2: per technique, ms per image of the batch (without and with its PNG) and of
    the floor (frame; frame then PNG) over the same jobs. The unwritten batch job and the
    floor's two are timed job by job, one after the other (ratios: the median of the
    per-job ratios); the batch with its writer thread as a block of all the technique's
    jobs between the rounds (ratio: to the floor-then-PNG of that round)."""
    from wgpu_tex.apps import batch as B
    from wgpu_tex.apps.options import scene_from_args
    from wgpu_tex.harness import floor as floor_mod
    from wgpu_tex.gpu.renderer import default_renderer
    from wgpu_tex.io import save_image
    r = default_renderer()
    out = {}
    for tech in TECHNIQUES:
        mine = [(o, n) for t, o, n in jobs(views, model, size) if t == tech]

        def batch_jobs(folder):
            return B._as_jobs([[tech, *o, "-o", str(cwd / folder / n)] for o, n in mine])
        mvps, rotations = [], []
        for job in batch_jobs("warm_api"):           # warm, and each job's matrix
            res, args, rendered = B.render_job(job)
            assert rendered is not None, res.error
            mvps.append(_mvp(r))
            rotations.append(tuple(args.rotate))
        (obj,) = B.job_objects(args)          # one object: these models are one part
        scene = scene_from_args(args, [obj])      # the renderer alone: the same frames
        fl, n_tri = _floor_for(floor_mod, r, obj, size)
        fl.set_mvp(mvps[-1])      # the floor covers the pixels the batch's last job did
        covered = [np.abs(im[..., :3].astype(int) - np.round(np.array(args.background) * 255)
                          ).sum(-1) > 3 for im in (rendered.image, fl.frame())]
        t = {"batch_render": [], "renderer_frame": [], "floor_frame": [],
             "floor_frame_then_png": [], "batch_with_png": [], "floor_frame_then_png_block": []}
        for k in range(rounds):
            (cwd / f"fpng{k}").mkdir(exist_ok=True)
            for job, m, rot, (_, name) in zip(batch_jobs(f"nopng{k}"), mvps, rotations, mine):
                def renderer_frame(rot=rot):
                    obj.rotation = rot
                    r.render(scene)

                def floor_frame(m=m):
                    fl.set_mvp(m)
                    fl.frame()

                def floor_then_png(m=m, path=cwd / f"fpng{k}" / name):
                    fl.set_mvp(m)
                    save_image(path, fl.frame())
                steps = [("batch_render", functools.partial(B.render_job, job)),
                         ("renderer_frame", renderer_frame), ("floor_frame", floor_frame),
                         ("floor_frame_then_png", floor_then_png)]
                for name_, fn in (steps if k % 2 == 0 else steps[::-1]):   # no order bias
                    t0 = time.perf_counter()
                    fn()
                    t[name_].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            done = list(B.write_behind(B.render_each(batch_jobs(f"png{k}"))))
            t["batch_with_png"].append((time.perf_counter() - t0) / len(mine))
            assert all(d.status == "ok" for d in done), [d.error for d in done]
            t0 = time.perf_counter()
            for m, (_, name) in zip(mvps, mine):
                fl.set_mvp(m)
                save_image(cwd / f"fpng{k}" / name, fl.frame())
            t["floor_frame_then_png_block"].append((time.perf_counter() - t0) / len(mine))
        png = []
        img = fl.frame()
        for k in range(5):
            t0 = time.perf_counter()
            save_image(cwd / f"png_only_{k}.png", img)
            png.append(time.perf_counter() - t0)
        res = {f"{name}_ms": round(statistics.median(v) * 1e3, 1) for name, v in t.items()}
        res["png_write_alone_ms"] = round(statistics.median(png) * 1e3, 1)
        res["triangles"] = int(n_tri)
        res["covered_px"] = int(covered[0].sum())
        res["floor_covered_px_differing"] = int((covered[0] ^ covered[1]).sum())
        res["batch_render_over_renderer_frame"] = round(statistics.median(
            [a / b for a, b in zip(t["batch_render"], t["renderer_frame"])]), 2)
        res["renderer_frame_over_floor_frame"] = round(statistics.median(
            [a / b for a, b in zip(t["renderer_frame"], t["floor_frame"])]), 2)
        res["batch_render_over_floor_frame"] = round(statistics.median(
            [a / b for a, b in zip(t["batch_render"], t["floor_frame"])]), 2)
        res["batch_render_over_floor_frame_then_png"] = round(statistics.median(
            [a / b for a, b in zip(t["batch_render"], t["floor_frame_then_png"])]), 2)
        res["batch_with_png_over_floor_frame_then_png"] = round(statistics.median(
            [a / b for a, b in zip(t["batch_with_png"], t["floor_frame_then_png_block"])]), 2)
        out[tech] = res
        log(f"{tech}: {res}")
    return out


def worker_memory(n_jobs: int, cwd: Path, sample_every: int = 50, size: int = 48,
                  log=print) -> dict | None:
    """Part 3: a long dask batch (``n_jobs`` small carve jobs on a LocalCluster of two
    worker processes, images and --float arrays sent back and written here), each
    worker's RSS sampled every ``sample_every`` results: the series (MiB), its growth
    from the first sample after the warm-up to the last, and the seconds per image."""
    try:
        import distributed
    except ImportError:
        log("dask distributed not installed: no worker-memory run")
        return None
    from wgpu_tex.apps import batch as B

    def _rss() -> int:      # nested: sent to the workers by value, whatever imports this
        import psutil
        return psutil.Process().memory_info().rss
    jobs = [["carve", "--size", str(size), "--msaa", "1", "--rotate", f"0,{i * 0.18:.2f},0",
             "--float", str(cwd / "mem" / f"{i:05d}.npy"), "-o", str(cwd / "mem" / f"{i:05d}.png")]
            for i in range(n_jobs)]
    cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None)
    try:
        with distributed.Client(cl) as client:
            samples, t0 = [], time.perf_counter()
            for n, res in enumerate(B.batch(jobs, "dask", address=cl.scheduler_address), 1):
                assert res.status == "ok", res.error
                if n % sample_every == 0:
                    samples.append(client.run(_rss))
            secs = time.perf_counter() - t0
    finally:
        cl.close()
    series = {f"worker {k}": [round(smp[a] / 2 ** 20, 1) for smp in samples if a in smp]
              for k, a in enumerate(sorted(samples[0]))}
    warm = min(2, len(samples) - 1)
    growth = {w: round(v[-1] - v[warm], 1) for w, v in series.items()}
    log(f"worker memory over {n_jobs} jobs: growth after sample {warm + 1}: {growth} MiB")
    return {"jobs": n_jobs, "size": size, "sample_every": sample_every,
            "rss_mib": series, "growth_after_warmup_mib": growth,
            "s_per_image": round(secs / n_jobs, 4)}


def run(views: int, size: int, model: str | None, rounds: int, log=print,
        memory_jobs: int = 0) -> dict:
    from wgpu_tex.gpu.device import get_gpu
    res = {"adapter": get_gpu().summary(), "jobs": len(TECHNIQUES) * views, "size": size,
           "msaa": 4, "cpus": os.cpu_count(), "model": model or "built-in",
           "load_average_start": _load()}
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        res.update(processes(views, size, model, cwd, log))
        res["load_average_mid"] = _load()
        res["per_image_ms"] = per = in_process(views, size, model, cwd, rounds, log)
    # the most any batch could give here: separate processes against the floor's own
    # frame-then-PNG per image, averaged over the jobs (no start-up at all)
    floor_s = statistics.mean(p["floor_frame_then_png_block_ms"] for p in per.values()) / 1e3
    res["floor_bound_ratio_to_separate"] = round(res["separate_s_per_process"] / floor_s, 1)
    res["batch_s_per_image"] = round(res["seconds"]["batch"] / res["jobs"], 3)
    # the target: per image, the batch (render, read back, PNG by its writer thread)
    # within TARGET of the floor's frame then PNG, measured in the same run
    ratios = {t: p["batch_with_png_over_floor_frame_then_png"] for t, p in per.items()}
    res["target"] = {"batch_with_png_over_floor_frame_then_png": ratios, "limit": TARGET,
                     "met": all(v <= TARGET for v in ratios.values())}
    res["executors_s_per_image"] = {m: round(s / res["jobs"], 3)
                                    for m, s in res["seconds"].items()}
    if memory_jobs:
        with tempfile.TemporaryDirectory() as tmp:
            (Path(tmp) / "mem").mkdir()
            res["worker_memory"] = worker_memory(memory_jobs, Path(tmp), log=log)
    res["load_average_end"] = _load()
    return res


def markdown(res: dict) -> str:
    """The results as the short table bench/batch.md keeps."""
    lines = [f"# Batch per image ({res['adapter']}, {res['cpus']} CPUs)", "",
             f"{res['jobs']} jobs at {res['size']} px, msaa {res['msaa']}, model "
             f"{res['model']}; load average {res['load_average_start']} at the start.", "",
             "## Per image against the floor (same run)", "",
             "| technique | batch + PNG ms | floor frame + PNG ms | ratio | batch render ms "
             "| floor frame ms |", "|---|---|---|---|---|---|"]
    for t, p in res["per_image_ms"].items():
        lines.append(f"| {t} | {p['batch_with_png_ms']} | {p['floor_frame_then_png_block_ms']} "
                     f"| {p['batch_with_png_over_floor_frame_then_png']} | "
                     f"{p['batch_render_ms']} | {p['floor_frame_ms']} |")
    tgt = res["target"]
    lines += ["", f"Target: ratio <= {tgt['limit']}: {'met' if tgt['met'] else 'NOT met'}.", "",
              "## Executors (whole process, same jobs)", "",
              "| mode | s | s per image | images equal separate renders |", "|---|---|---|---|"]
    for m, sec in res["seconds"].items():
        same = res["identical_to_separate"].get(m, "(reference)")
        lines.append(f"| {m} | {sec} | {res['executors_s_per_image'][m]} | {same} |")
    mem = res.get("worker_memory")
    if mem:
        lines += ["", f"## Worker memory over a long dask batch ({mem['jobs']} jobs at "
                  f"{mem['size']} px, 2 worker processes)", "",
                  f"RSS every {mem['sample_every']} results (MiB), "
                  f"{mem['s_per_image']} s per image:", ""]
        for w, v in mem["rss_mib"].items():
            lines.append(f"- {w}: {' '.join(map(str, v))} (growth after the warm-up: "
                         f"{mem['growth_after_warmup_mib'][w]} MiB)")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--views", type=int, default=8, help="views per technique (default 8: 24 jobs)")
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--model", default=None, help="mesh for carve and mirror (default: built-in)")
    p.add_argument("--rounds", type=int, default=2, help="interleaved rounds of part 2 (default 2)")
    p.add_argument("--memory-jobs", type=int, default=400,
                   help="jobs of the long dask batch whose worker memory is sampled "
                        "(default 400; 0: none)")
    p.add_argument("--json", default=None, help="write the results here")
    p.add_argument("--md", default=None, help="and a markdown summary here")
    a = p.parse_args(argv)
    model = os.path.abspath(a.model) if a.model else None
    return report(run(a.views, a.size, model, a.rounds, memory_jobs=a.memory_jobs),
                  a.json, a.md)


def report(result: dict, path: str | None, md: str | None = None) -> int:
    """Print ``result`` and write it (atomically) to ``path`` (and its markdown summary
    to ``md``) when given."""
    print(json.dumps(result, indent=1))
    from wgpu_tex.io.atomic import write_text
    if path:
        write_text(path, json.dumps(result, indent=1) + "\n")
        print(f"wrote {path}")
    if md:
        write_text(md, markdown(result))
        print(f"wrote {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
