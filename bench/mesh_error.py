"""Error on real models: carve and mirror at default quality against the mesh ground truth
(``wgpu_tex.truth.reference.MeshShape``: the uploaded triangles ray cast in float64, the
vertex normals interpolated as the GPU does, 4x4 supersampled).

Per model, technique and size it records, in 0..255 levels over the reference's interior
(``metrics.compare``): ``rms``; ``rms_smooth``, the same without occlusion edges inside
the outline (pixels whose sub-samples hit depths more than ``EDGE_DEPTH`` of the framing
radius apart, widened by one pixel: where one shading sample per pixel meets two
surfaces); ``rms_ssaa2``, the default rendered 2x2 supersampled (box downsample); for
carve ``rms_unlit``, lighting off (the texture lookup alone, against an unlit reference),
and both with the footprint taps (``CARVE_KNOBS``); for the mirror 4x4 supersampling,
``subpixels`` 2 and 3, the LOD bias sweep, how the squared error concentrates in the
worst pixels, and (``BLUR`` models at 128 px) the default with a blurred probe against
its own truth; per row the GPU time of the knobs against the default (interleaved
rounds of render-pass timestamps). Writes ``bench/mesh_error.json`` and ``.md`` (the
tables TIME_VS_ERROR.md quotes).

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
          "sphere.t", "teapot.obj", "builtin:sphere")
EXTRA = (("teapot.obj", 512), ("builtin:sphere", 256))     # measured at one more size
BLUR = ("bunny.t", "builtin:knot", "sphere.t")             # the blurred probe, at 128 px


def downsample(img: np.ndarray, k: int) -> np.ndarray:
    h, w = img.shape[0] // k, img.shape[1] // k
    return np.round(img[..., :3].astype(np.float64).reshape(h, k, w, k, 3).mean(axis=(1, 3))).astype(np.uint8)


def smooth_rms(img, ref, radius: float) -> tuple[float, int]:
    """RMS over the interior less the occlusion edges (and their neighbours)."""
    edge = ref.depth_span > EDGE_DEPTH * radius
    keep = erode(ref.coverage >= 1.0, 1) & erode(~edge, 1)
    err = img[..., :3].astype(np.float64)[keep] - ref.rgb[keep] * 255.0
    return float(np.sqrt(np.mean(err ** 2))) if keep.any() else 0.0, int(keep.sum())


# knobs measured on the real models (each against the same truth as the default)
CARVE_KNOBS = {"taps=2": {"taps": 2}, "taps=3, bias -0.5": {"taps": 3, "lod_bias": -0.5}}
MIRROR_SUBPIXELS = (2, 3)
MIRROR_BIASES = (0.0, -0.25, -0.5, -0.75, -1.0)
BLUR_SIGMA = 6.0 / 256.0          # the blurred probe: Gaussian sigma in texture widths
TIMING = (3, 4)                   # interleaved rounds x frames for the GPU-time ratios


def _obj(model: str, tech: str, texture=None, **params):
    path = model if model.startswith("builtin:") else str(DATA / model)
    obj = make_object(tech, path, texture, rotate=ROTATE)
    obj.params.update(params)
    return obj


def _rms(img, ref) -> float:
    return compare(img, ref.rgb, ref.coverage)["rms"]


def worst_share(img, ref, fractions=(0.05, 0.2)) -> dict:
    """The share of the interior's squared error carried by its worst pixels."""
    keep = erode(ref.coverage >= 1.0, 1)
    sq = np.sort(np.mean((img[..., :3].astype(np.float64)[keep] - ref.rgb[keep] * 255.0) ** 2,
                         axis=1))[::-1]
    return {f"worst_{round(f * 100)}pct_share": float(sq[:max(1, int(f * len(sq)))].sum() / sq.sum())
            for f in fractions}


def blurred_probe():
    """The mirror's default probe blurred by a Gaussian of BLUR_SIGMA (separable, wrapped)."""
    from wgpu_tex.scene.textures import Texture
    from wgpu_tex.techniques import default_texture
    from wgpu_tex.techniques import get as get_technique
    base = default_texture(get_technique("mirror").texture.default)
    data = base.data.astype(np.float64)
    sigma = BLUR_SIGMA * data.shape[1]
    r = int(3 * sigma)
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    for axis in (0, 1):
        data = sum(w * np.roll(data, i - r, axis=axis) for i, w in enumerate(k))
    return Texture(np.round(data).astype(np.uint8), filter=base.filter, wrap=base.wrap,
                   mipmaps=True, label=f"{base.label} blurred")


def gpu_ratios(renderer, scenes: dict) -> dict:
    """Each scene's GPU time (render-pass timestamps, medians over TIMING interleaved
    rounds) against the first one's."""
    rounds, frames = TIMING
    ms = {k: [] for k in scenes}
    for _ in range(rounds):
        for k, sc in scenes.items():
            renderer.render(sc)
            for _ in range(frames):
                renderer.render(sc)
                ms[k].append(renderer.last_gpu_ms)
    med = {k: float(np.median(v)) for k, v in ms.items()}
    first = next(iter(med.values()))
    return {"gpu_ms": med, "gpu_vs_default": {k: v / first for k, v in med.items()}}


def measure(renderer, model: str, tech: str, size: int, samples: int, blur: bool = False) -> dict:
    obj = _obj(model, tech)
    scene = make_scene([obj], size=size)
    t0 = time.perf_counter()
    ref = render_reference(scene, None, samples=samples)
    ref_s = time.perf_counter() - t0
    img = renderer.render(scene)
    c = compare(img, ref.rgb, ref.coverage)
    radius = MeshShape.from_mesh(obj.mesh).radius
    smooth, kept = smooth_rms(img, ref, radius)
    big_scene = make_scene([obj], size=2 * size)
    big = downsample(renderer.render(big_scene), 2)
    row = {"model": model, "technique": tech, "size": size, "triangles": int(len(obj.mesh.triangles)),
           "rms": c["rms"], "max": c["max"], "covered": c["covered"], "rms_smooth": smooth,
           "smooth_covered": kept, "rms_ssaa2": _rms(big, ref), "reference_s": round(ref_s, 1),
           "triangles_per_interior_px": len(obj.mesh.triangles) / max(c["covered"], 1)}
    timed = {"default": scene, "ssaa2": big_scene}
    if tech == "carve":
        dark = make_scene([obj], size=size, light=False)
        ref_u = render_reference(dark, None, samples=samples)
        row["rms_unlit"] = _rms(renderer.render(dark), ref_u)
        for name, knobs in CARVE_KNOBS.items():
            o = _obj(model, tech, **knobs)
            row[f"rms_{name}"] = _rms(renderer.render(make_scene([o], size=size)), ref)
            row[f"rms_unlit_{name}"] = _rms(renderer.render(make_scene([o], size=size, light=False)), ref_u)
        timed["taps=2"] = make_scene([_obj(model, tech, taps=2)], size=size)
    else:
        row.update(worst_share(img, ref))
        row["rms_ssaa4"] = _rms(downsample(renderer.render(make_scene([obj], size=4 * size)), 4), ref)
        for k in MIRROR_SUBPIXELS:
            sc = make_scene([_obj(model, tech, subpixels=k)], size=size)
            row[f"rms_subpixels={k}"] = _rms(renderer.render(sc), ref)
            timed[f"subpixels={k}"] = sc
        row["rms_by_bias"] = {b: _rms(renderer.render(make_scene([_obj(model, tech, lod_bias=b)],
                                                                 size=size)), ref)
                              for b in MIRROR_BIASES}
        if blur:
            soft = _obj(model, tech, blurred_probe())
            sc = make_scene([soft], size=size)
            ref_b = render_reference(sc, None, samples=samples)
            row["rms_blurred_probe"] = _rms(renderer.render(sc), ref_b)
    row.update(gpu_ratios(renderer, timed))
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
    from wgpu_tex.harness.benchmark import meta as bench_meta
    from wgpu_tex.gpu.device import get_gpu
    from wgpu_tex.gpu.renderer import Renderer
    gpu = get_gpu()
    renderer = Renderer(gpu, timestamps=True)
    todo = [(m, s) for m in args.models.split(",") for s in map(int, args.sizes.split(","))]
    if args.all_models_at:
        todo += [(m, args.all_models_at) for m in MODELS if (m, args.all_models_at) not in todo]
        todo += [x for x in EXTRA if x not in todo]
    rows = []
    t0 = time.perf_counter()
    for model, size in todo:
        for tech in ("carve", "mirror"):
            row = measure(renderer, model, tech, size, args.samples,
                          blur=size == 128 and model in BLUR)
            rows.append(row)
            print(json.dumps({k: round(v, 2) if isinstance(v, float) else v for k, v in row.items()}),
                  flush=True)
    from wgpu_tex.io.atomic import write_text
    meta = {**bench_meta(gpu), "samples": args.samples, "edge_depth": EDGE_DEPTH, "rotate": ROTATE,
            "timing_rounds_frames": TIMING, "seconds": round(time.perf_counter() - t0, 1),
            "embreex": _has_embreex()}
    write_text(args.out, json.dumps({"meta": meta, "rows": rows}, indent=1, default=float))
    write_text(Path(args.out).with_suffix(".md"), markdown(rows, meta))
    return 0


def _has_embreex() -> bool:
    try:
        import embreex  # noqa: F401
        return True
    except ImportError:
        return False


def _name(model: str) -> str:
    return model.replace("builtin:", "") + (" (built-in)" if model.startswith("builtin:") else "")


def markdown(rows: list[dict], meta: dict) -> str:
    """The run as the tables TIME_VS_ERROR.md quotes, headed by the adapter and the load."""
    load = ", ".join(f"{x:.1f}" for x in meta.get("load_average", []))
    by = {(r["model"], r["technique"], r["size"]): r for r in rows}
    keys = sorted({(r["model"], r["size"]) for r in rows}, key=lambda k: (MODELS.index(k[0])
                                                                         if k[0] in MODELS else 99, k[1]))
    f = lambda x: f"{x:.2f}"                      # noqa: E731
    out = ["# Real meshes against the mesh ground truth: the latest run", "",
           f"Written by `bench/mesh_error.py` with `mesh_error.json`: {meta['adapter']}, "
           f"{meta.get('driver', '')}, {meta.get('date', '')}, load average {load}, "
           f"{meta.get('seconds')} s (embreex: {'yes' if meta.get('embreex') else 'no, numpy fallback'}). "
           f"Rotation {tuple(meta['rotate'])}, {meta['samples']}x{meta['samples']} truth, interior "
           "RMS in 0..255 levels; GPU times are render-pass timestamp medians of "
           f"{meta['timing_rounds_frames'][0]} interleaved rounds x "
           f"{meta['timing_rounds_frames'][1]} frames, as a ratio to the default's.", "",
           "## Default quality", "",
           "| model | px | triangles | carve RMS | no occl. edges | 2x2 SSAA | unlit | mirror RMS "
           "| no occl. edges | 2x2 SSAA |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for m, s in keys:
        c, r = by.get((m, "carve", s)), by.get((m, "mirror", s))
        if c and r:
            out.append(f"| {_name(m)} | {s} | {c['triangles']} | {f(c['rms'])} | {f(c['rms_smooth'])} "
                       f"| {f(c['rms_ssaa2'])} | {f(c['rms_unlit'])} | {f(r['rms'])} | "
                       f"{f(r['rms_smooth'])} | {f(r['rms_ssaa2'])} |")
    names = list(CARVE_KNOBS)
    out += ["", "## carve: the footprint taps (`taps`) on real models", "",
            "| model | px | one tap (default) unlit / lit | " + " | ".join(f"{n} unlit / lit" for n in names)
            + " | GPU time taps=2 / 2x2 SSAA, against one tap |", "|---|---:|---|" + "---|" * len(names) + "---|"]
    for m, s in keys:
        c = by.get((m, "carve", s))
        if c:
            cells = [f"{f(c['rms_unlit_' + n])} / {f(c['rms_' + n])}" for n in names]
            g = c["gpu_vs_default"]
            out.append(f"| {_name(m)} | {s} | {f(c['rms_unlit'])} / {f(c['rms'])} | " + " | ".join(cells)
                       + f" | {g['taps=2']:.2f} / {g['ssaa2']:.2f} |")
    ks = MIRROR_SUBPIXELS
    out += ["", "## mirror: shading rate on real models", "",
            "Lookups per pixel: `subpixels=k` (k x k in the shader) against k x k supersampling; "
            "the share of the squared error in the worst 5 % / 20 % of the interior's pixels; "
            "triangles per interior pixel; the default with the probe blurred "
            f"(Gaussian, sigma {BLUR_SIGMA * 256:g} texels of 256) against its own truth.", "",
            "| model | px | default | " + " | ".join(f"subpixels={k}" for k in ks) + " | 2x2 SSAA | "
            "4x4 SSAA | GPU time " + " / ".join(f"subpixels={k}" for k in ks) + " / 2x2 SSAA | "
            "worst 5 % / 20 % | triangles per px | blurred probe |",
            "|---|---:|---:|" + "---:|" * len(ks) + "---:|---:|---|---|---:|---:|"]
    for m, s in keys:
        r = by.get((m, "mirror", s))
        if r:
            g = r["gpu_vs_default"]
            blur = f(r["rms_blurred_probe"]) if "rms_blurred_probe" in r else "-"
            out.append(f"| {_name(m)} | {s} | {f(r['rms'])} | "
                       + " | ".join(f(r[f"rms_subpixels={k}"]) for k in ks)
                       + f" | {f(r['rms_ssaa2'])} | {f(r['rms_ssaa4'])} | "
                       + " / ".join(f"{g[f'subpixels={k}']:.2f}" for k in ks) + f" / {g['ssaa2']:.2f} | "
                       f"{r['worst_5pct_share']:.0%} / {r['worst_20pct_share']:.0%} | "
                       f"{r['triangles_per_interior_px']:.1f} | {blur} |")
    out += ["", "## mirror: LOD bias on real models (the default on a mesh: -0.75; the built-in "
            "sphere: -0.25)", "",
            "| model | px | " + " | ".join(f"bias {b:g}" for b in MIRROR_BIASES) + " |",
            "|---|---:|" + "---:|" * len(MIRROR_BIASES)]
    for m, s in keys:
        r = by.get((m, "mirror", s))
        if r:
            out.append(f"| {_name(m)} | {s} | " + " | ".join(f(r["rms_by_bias"][b]) for b in MIRROR_BIASES)
                       + " |")
    return "\n".join(out) + "\n"

if __name__ == "__main__":
    sys.exit(main())
