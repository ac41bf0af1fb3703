"""Where a batch's start-up goes, and cold batches of two trees against each other.

``--breakdown``: a fresh process runs ``wgpu-tex batch`` on one job per technique (the
jobs of ``bench/batch.py``: carve and mirror on ``--model``, the torus, ``--size`` px,
msaa 4) with timers around the calls start-up is made of, each timer's own time (the
timers inside it taken out): the imports, loading wgpu-native (cffi parses wgpu.h),
wgpu-py's C type parsing, the adapters and the device, the renderer's layouts, loading
the model, making the default textures (the marble read from its disk cache, the 2D
ones generated) and their CPU mip chains, the shader modules, each render and compute
pipeline, the uploads, the queue submits, the wait for the frames, the maps, the PNG
writes, and what is left (Python). The frames are drawn between the submit and the
wait (lavapipe's queue runs them on its own threads; a pipeline's first draw also
JIT-compiles llvmpipe's shader variants: creating the pipeline compiles little).

``--trees A B ...``: the same batch (``--views`` per technique, default 1: three jobs)
as whole cold processes from each tree in turn (``--runs`` rounds, the trees' order
rotating each round), wall clock and CPU time (user + system, all its threads: less
swayed by other jobs on the cores); the median per tree and the median of the
per-round ratios to the first tree.

    PYTHONPATH=. .venv/bin/python bench/batch_startup.py --breakdown --model ../shared/data/models/bunny.t
    PYTHONPATH=. .venv/bin/python bench/batch_startup.py --trees /tmp/before . --runs 8 --model ../shared/data/models/bunny.t
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

TECHNIQUES = ("carve", "mirror", "torus")


def batch_argv(out: str, size: int, model: str | None, views: int = 1) -> list[str]:
    models = ["--models", model] if model else []
    return ["batch", *TECHNIQUES, *models, "--views", str(views),
            "-o", f"{out}/{{technique}}_{{view}}.png",
            "--set", f"size={size}", "--quiet", "--force"]


# -- the breakdown (runs in its own fresh process) ---------------------------------------
class Timers:
    """Exclusive time per name: a timer's time less the timers that ran inside it (in
    the same thread)."""

    def __init__(self):
        self.total = collections.defaultdict(float)
        self.calls = collections.Counter()
        self._local = threading.local()    # each thread's stack of inner times

    @property
    def _stack(self) -> list:
        if not hasattr(self._local, "stack"):
            self._local.stack = []
        return self._local.stack

    def wrap(self, name, fn):
        timers = self

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            timers._stack.append(0.0)
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.perf_counter() - t0
                inner = timers._stack.pop()
                key = name(kwargs) if callable(name) else name
                timers.total[key] += dt - inner
                timers.calls[key] += 1
                if timers._stack:
                    timers._stack[-1] += dt
        return timed

    def patch(self, owner, attr, name):
        setattr(owner, attr, self.wrap(name, getattr(owner, attr)))


def breakdown(size: int, model: str | None) -> dict:
    t_start = time.perf_counter()
    T = Timers()
    import cffi.api
    T.patch(cffi.api.FFI, "_typeof_locked", "cffi: C types parsed one by one")
    main_import = T.wrap("imports (wgpu_tex, wgpu, numpy, ...)", __import__)
    main_import("wgpu_tex.apps.cli")
    cli = sys.modules["wgpu_tex.apps.cli"]
    main_import("wgpu")
    T.wrap("wgpu-native loaded (cffi parses wgpu.h)", __import__)("wgpu.backends.wgpu_native")
    import wgpu
    from wgpu.backends.wgpu_native import _api as native
    from wgpu_tex.apps import batch as B
    from wgpu_tex.gpu import device as dev, renderer as R, texgen, warmup
    from wgpu_tex.io import save_image  # noqa: F401
    T.patch(warmup, "preparse", "cffi: C types parsed at once (warmup)")
    T.patch(native.GPU, "enumerate_adapters_sync", "instance and adapters")
    T.patch(native.GPUAdapter, "request_device_sync", "device")
    T.patch(R.Renderer, "_make_layouts", "renderer: bind group and pipeline layouts")
    T.patch(B, "_mesh", "model loaded (file, checks)")
    T.patch(B, "_texture", "texture loaded")
    T.patch(native.GPUDevice, "create_shader_module", "shader modules (naga)")
    T.patch(native.GPUDevice, "create_render_pipeline",
            lambda kw: f"render pipeline: {kw.get('label', '?')}")
    T.patch(native.GPUDevice, "create_compute_pipeline",
            lambda kw: f"compute pipeline: {kw.get('label', '?')}")
    T.patch(texgen, "encode_solid", "volume generation, encoded")
    T.patch(R.Renderer, "mesh_geometry", "mesh upload")
    T.patch(native.GPUDevice, "create_buffer_with_data", "buffers with data (uploads)")
    T.patch(native.GPUQueue, "write_texture", "texture uploads")
    T.patch(native.GPUQueue, "submit", "queue submits")
    T.patch(native.GPUBuffer, "map_async", "readback maps")
    T.patch(B, "save_job", "PNG writes (writer thread)")
    T.patch(native.GPUPromise, "sync_wait", "waiting for the GPU (the frames drawn)")
    from wgpu_tex import techniques
    from wgpu_tex.scene import textures
    for slot in techniques.default_textures().values():   # each slot's maker
        object.__setattr__(slot, "make_default", T.wrap("default textures made", slot.make_default))
    T.patch(textures, "mip_chain", "mip chains made on the CPU")
    T.patch(R.Renderer, "plan", "frame graphs compiled")
    jobs_t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        T.wrap("batch: other Python", cli.main)(batch_argv(tmp, size, model))
    end = time.perf_counter()
    del wgpu
    return {"wall_s": round(end - t_start, 3), "batch_s": round(end - jobs_t0, 3),
            "ms": {k: round(v * 1e3, 1) for k, v in sorted(T.total.items(), key=lambda kv: -kv[1])},
            "calls": dict(T.calls)}


def _run_breakdown(size, model) -> dict:
    """The breakdown in a fresh process (this file run with --in-process)."""
    cmd = [sys.executable, __file__, "--in-process", "--size", str(size)]
    if model:
        cmd += ["--model", model]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=_env(Path.cwd()))
    return json.loads(out.stdout.strip().splitlines()[-1])


# -- cold processes of several trees -----------------------------------------------------
def _env(tree: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)
    return env


def trees(paths, runs: int, size: int, model: str | None, views: int = 1, log=print) -> dict:
    import resource
    secs = {str(p): [] for p in paths}
    cpu = {str(p): [] for p in paths}     # the process's user + system time, all threads
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(runs):
            order = list(paths)[k % len(paths):] + list(paths)[:k % len(paths)]
            for p in order:
                r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                t0 = time.perf_counter()
                subprocess.run([sys.executable, "-m", "wgpu_tex", *batch_argv(tmp, size, model, views)],
                               env=_env(Path(p).resolve()), cwd=tmp, check=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
                secs[str(p)].append(time.perf_counter() - t0)
                r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpu[str(p)].append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
            log(f"round {k}: " + ", ".join(f"{p} {v[-1]:.2f} s ({cpu[p][-1]:.2f} s CPU)"
                                           for p, v in secs.items()))
    first = str(paths[0])

    def ratios(d):
        return {p: round(statistics.median(a / b for a, b in zip(v, d[first])), 3)
                for p, v in d.items()}
    return {"median_s": {p: round(statistics.median(v), 3) for p, v in secs.items()},
            "ratio_to_first": ratios(secs),
            "median_cpu_s": {p: round(statistics.median(v), 3) for p, v in cpu.items()},
            "cpu_ratio_to_first": ratios(cpu),
            "runs_s": {p: [round(x, 3) for x in v] for p, v in secs.items()},
            "runs_cpu_s": {p: [round(x, 3) for x in v] for p, v in cpu.items()}}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--model", default=None)
    p.add_argument("--breakdown", action="store_true")
    p.add_argument("--in-process", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--trees", nargs="+", default=None)
    p.add_argument("--runs", type=int, default=6)
    p.add_argument("--views", type=int, default=1, help="--trees: views per technique (default 1)")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    model = os.path.abspath(a.model) if a.model else None
    if a.in_process:
        print(json.dumps(breakdown(a.size, model)))
        return 0
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from batch import _load, report
    res = {"size": a.size, "msaa": 4, "model": model or "built-in", "cpus": os.cpu_count(),
           "load_average_start": _load()}
    if a.breakdown:
        res["breakdown"] = _run_breakdown(a.size, model)
    if a.trees:
        res["views"] = a.views
        res["trees"] = trees(a.trees, a.runs, a.size, model, a.views)
    res["load_average_end"] = _load()
    return report(res, a.json)


if __name__ == "__main__":
    raise SystemExit(main())
