"""Selective shading (``Scene.selective``, ``wgpu_tex.graph.reshade``) against today's
default and uniform supersampling: error against the float64 truth and frame time.

Per case (a technique on a model, or its built-in scene), view and size: the interior
RMS (0..255 levels, ``metrics.compare``) against ``render_reference`` (4x4 rays per
pixel) of the default render ("fast"), of selective shading at k = 2 and 4 ("sel2",
"sel4"), and of uniform 2x2 and 4x4 supersampling ("ssaa2", "ssaa4": rendered at k times
the size, box-downsampled, as ``budget.render`` does); each one's frame time (render +
readback, wall clock, the median of interleaved rounds in one run: the ratios against
"fast" are the comparable numbers); and the share of pixels selective shading marked.
Writes ``bench/selective.json``, ``.md`` and ``.png`` (the fronts).

    PYTHONPATH=. .venv/bin/python bench/selective.py [--sizes 128,256] [--views 4]
        [--cases carve,mirror,torus,uv,carve:bunny.t,...] [--out bench/selective.json]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
for p in (str(REPO), str(REPO / "bench")):
    if p not in sys.path:
        sys.path.insert(0, p)

from wgpu_tex import make_scene                                  # noqa: E402
from wgpu_tex.api import make_objects                            # noqa: E402
from wgpu_tex.truth.metrics import compare                       # noqa: E402
from wgpu_tex.truth.reference import render_reference            # noqa: E402

DATA = REPO.parent / "shared" / "data" / "models"
# the error model's view sets (bench/error_model.py): fitting and held-back rotations
VIEWS = ((30.0, 40.0, 10.0), (-35.0, 70.0, 20.0), (-20.0, 110.0, 35.0), (75.0, -30.0, 50.0),
         (0.0, 0.0, 0.0), (90.0, 0.0, 0.0), (60.0, 20.0, 0.0), (45.0, 45.0, 45.0),
         (-60.0, 10.0, 80.0), (10.0, 80.0, 0.0), (20.0, -50.0, 30.0), (80.0, 60.0, -20.0),
         (-45.0, -30.0, 10.0), (15.0, 15.0, 100.0), (-35.0, 70.0, 50.0), (-35.0, 70.0, 110.0),
         (-70.0, -50.0, 20.0), (40.0, -80.0, 60.0), (55.0, -65.0, 140.0), (-80.0, 25.0, -60.0),
         (25.0, 160.0, -15.0), (-50.0, -100.0, 70.0))
BUILTIN = {"carve": "builtin:knot", "mirror": "builtin:sphere", "torus": None, "uv": "builtin:crate"}
METHODS = ("fast", "sel2", "sel4", "ssaa2", "ssaa4")
ROUNDS, FRAMES = 3, 3


def model_of(case: str):
    tech, _, model = case.partition(":")
    model = model or BUILTIN[tech]
    if model and not model.startswith("builtin:") and model != "scan":
        model = str(DATA / model)
    if model == "scan":
        model = scan_mesh()
    return tech, model


_SCAN = {}


def scan_mesh(subdivisions: int = 7):
    """A generated stand-in for a 100 k+ triangle scan: an icosphere (327 680 triangles)
    displaced by a sum of a few low-frequency sines, smooth vertex normals."""
    if "mesh" not in _SCAN:
        from wgpu_tex.scene.mesh import Mesh
        from wgpu_tex.scene.procedural import icosphere
        v, f = icosphere(subdivisions)[:2]
        v = np.asarray(v, float)
        r = 1.0 + 0.12 * np.sin(3 * v[:, 0] + 1) * np.sin(4 * v[:, 1]) + 0.05 * np.sin(9 * v[:, 2])
        _SCAN["mesh"] = Mesh(v * r[:, None], np.asarray(f), name="scan")
    return _SCAN["mesh"]


def scenes(tech, model, rotate, size):
    """{method: (scene, downsample factor)}."""
    out = {}
    for m in METHODS:
        k = int(m[-1]) if m.startswith("ssaa") else 1
        sc = make_scene(make_objects(tech, model, rotate=rotate), size=size * k)
        if m.startswith("sel"):
            sc.selective = int(m[-1])
        out[m] = (sc, k)
    return out


def downsample(img, k):
    if k == 1:
        return img
    h, w = img.shape[0] // k, img.shape[1] // k
    return np.round(img.astype(np.float64).reshape(h, k, w, k, -1).mean(axis=(1, 3))).astype(np.uint8)


def measure(r, tech, model, rotate, size, timing=True) -> dict:
    sc = make_scene(make_objects(tech, model, rotate=rotate), size=size)
    t0 = time.perf_counter()
    ref = render_reference(sc, None, samples=4)
    row = {"technique": tech, "rotate": list(rotate), "size": size,
           "reference_s": round(time.perf_counter() - t0, 1), "rms": {}, "ms": {}}
    todo = scenes(tech, model, rotate, size)
    for m, (s, k) in todo.items():
        if m == "sel2" or m == "sel4":
            out = r.render_outputs(s, ("color", "marks"))
            img, marks = out["color"], out["marks"]
            row[f"marked_{m}"] = float((marks[..., 0] > 127).mean())
        else:
            img = downsample(r.render(s), k)
        row["rms"][m] = compare(img, ref.rgb, ref.coverage)["rms"]
    if timing:
        times = {m: [] for m in todo}
        for _ in range(ROUNDS):
            for m, (s, k) in todo.items():
                r.render(s)
                for _ in range(FRAMES):
                    t = time.perf_counter()
                    r.render(s)
                    times[m].append(time.perf_counter() - t)
        row["ms"] = {m: float(np.median(v) * 1e3) for m, v in times.items()}
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="128")
    ap.add_argument("--views", type=int, default=2)
    ap.add_argument("--cases", default="carve,mirror,torus,uv")
    ap.add_argument("--no-timing", action="store_true")
    ap.add_argument("--out", default=str(REPO / "bench" / "selective.json"))
    args = ap.parse_args(argv)
    from wgpu_tex.gpu.renderer import Renderer
    r = Renderer()
    rows = []
    if Path(args.out).exists():
        rows = json.loads(Path(args.out).read_text()).get("rows", [])
    done = {(x["case"], tuple(x["rotate"]), x["size"]) for x in rows}
    t0 = time.perf_counter()
    for case in args.cases.split(","):
        tech, model = model_of(case)
        for rot in VIEWS[:args.views]:
            for size in map(int, args.sizes.split(",")):
                if (case, rot, size) in done:
                    continue
                row = {"case": case, **measure(r, tech, model, rot, size, not args.no_timing)}
                rows.append(row)
                print(json.dumps(row, default=lambda v: round(v, 3)), flush=True)
                write(args.out, rows, r)
    print(f"{time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return 0


def write(out, rows, r):
    from wgpu_tex.io.atomic import write_text
    adapter = r.gpu.adapter.info.get("device", "?") if hasattr(r.gpu, "adapter") else "?"
    write_text(out, json.dumps({"meta": {"adapter": adapter, "methods": METHODS,
                                         "rounds_frames": [ROUNDS, FRAMES]}, "rows": rows},
                               indent=1, default=float))


if __name__ == "__main__":
    sys.exit(main())
