"""Error on real models: carve and mirror at default quality against the mesh ground truth
(``wgpu_tex.truth.reference.MeshShape``: the uploaded triangles ray cast in float64, the
vertex normals interpolated as the GPU does, 4x4 supersampled).

Per model, technique and size it records, in 0..255 levels over the reference's interior
(``metrics.compare``): ``rms``; ``rms_smooth``, the same without occlusion edges inside
the outline (pixels whose sub-samples hit depths more than ``EDGE_DEPTH`` of the framing
radius apart, widened by one pixel: where one shading sample per pixel meets two
surfaces); ``rms_ssaa2``, the default rendered 2x2 supersampled (box downsample); for
carve ``rms_unlit``, lighting off (the texture lookup alone, against an unlit reference).
Writes ``bench/mesh_error.json``.

    PYTHONPATH=. .venv/bin/python bench/mesh_error.py [--sizes 128,256,512] [--models ...]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from wgpu_tex import make_object, make_scene                 # noqa: E402
from wgpu_tex.truth.metrics import compare, erode            # noqa: E402
from wgpu_tex.truth.reference import MeshShape, render_reference  # noqa: E402

ROTATE = (30.0, 40.0, 10.0)
EDGE_DEPTH = 0.1
DATA = REPO.parent / "shared" / "data" / "models"
MODELS = ("bunny.t", "builtin:knot", "eight.t", "galleon.t", "orange.t", "shark.t", "short.t",
          "sphere.t", "teapot.obj")


def downsample(img: np.ndarray, k: int) -> np.ndarray:
    h, w = img.shape[0] // k, img.shape[1] // k
    return np.round(img[..., :3].astype(np.float64).reshape(h, k, w, k, 3).mean(axis=(1, 3))).astype(np.uint8)


def smooth_rms(img, ref, radius: float) -> tuple[float, int]:
    """RMS over the interior less the occlusion edges (and their neighbours)."""
    edge = ref.depth_span > EDGE_DEPTH * radius
    keep = erode(ref.coverage >= 1.0, 1) & erode(~edge, 1)
    err = img[..., :3].astype(np.float64)[keep] - ref.rgb[keep] * 255.0
    return float(np.sqrt(np.mean(err ** 2))) if keep.any() else 0.0, int(keep.sum())


def measure(renderer, model: str, tech: str, size: int, samples: int) -> dict:
    path = model if model.startswith("builtin:") else str(DATA / model)
    obj = make_object(tech, path, rotate=ROTATE)
    scene = make_scene([obj], size=size)
    t0 = time.perf_counter()
    ref = render_reference(scene, None, samples=samples)
    ref_s = time.perf_counter() - t0
    img = renderer.render(scene)
    c = compare(img, ref.rgb, ref.coverage)
    radius = MeshShape.from_mesh(obj.mesh).radius
    smooth, kept = smooth_rms(img, ref, radius)
    big = downsample(renderer.render(make_scene([obj], size=2 * size)), 2)
    row = {"model": model, "technique": tech, "size": size, "triangles": int(len(obj.mesh.triangles)),
           "rms": c["rms"], "max": c["max"], "covered": c["covered"], "rms_smooth": smooth,
           "smooth_covered": kept, "rms_ssaa2": compare(big, ref.rgb, ref.coverage)["rms"],
           "reference_s": round(ref_s, 1)}
    if tech == "carve":
        dark = make_scene([obj], size=size, light=False)
        ref_u = render_reference(dark, None, samples=samples)
        row["rms_unlit"] = compare(renderer.render(dark), ref_u.rgb, ref_u.coverage)["rms"]
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="128,256,512")
    ap.add_argument("--models", default="bunny.t,builtin:knot",
                    help=f"comma-separated (all: {','.join(MODELS)})")
    ap.add_argument("--all-models-at", type=int, default=128,
                    help="also measure every model at this size (0: no)")
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--out", default=str(REPO / "bench" / "mesh_error.json"))
    args = ap.parse_args(argv)
    from wgpu_tex.bench.benchmark import meta as bench_meta
    from wgpu_tex.gpu.device import get_gpu
    from wgpu_tex.gpu.renderer import Renderer
    gpu = get_gpu()
    renderer = Renderer(gpu)
    todo = [(m, s) for m in args.models.split(",") for s in map(int, args.sizes.split(","))]
    if args.all_models_at:
        todo += [(m, args.all_models_at) for m in MODELS if (m, args.all_models_at) not in todo]
    rows = []
    for model, size in todo:
        for tech in ("carve", "mirror"):
            row = measure(renderer, model, tech, size, args.samples)
            rows.append(row)
            print(json.dumps({k: round(v, 2) if isinstance(v, float) else v for k, v in row.items()}),
                  flush=True)
    from wgpu_tex.io.atomic import write_text
    write_text(args.out, json.dumps({"meta": {**bench_meta(gpu), "samples": args.samples,
                                              "edge_depth": EDGE_DEPTH, "rotate": ROTATE},
                                     "rows": rows}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
