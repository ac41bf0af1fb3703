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
        [--cases carve,mirror,torus,uv,carve:bunny.t,...] [--no-timing] [--out PATH]
    PYTHONPATH=. .venv/bin/python bench/selective.py --extremes    # cost against share marked
    PYTHONPATH=. .venv/bin/python bench/selective.py --report    # the tables and the plot
    PYTHONPATH=. .venv/bin/python bench/selective.py --figure    # selective_marks.png

A case is a technique (its built-in scene: carve the knot, mirror the sphere, the
torus, uv the crate) or TECHNIQUE:MODEL (a file in ../shared/data/models, builtin:NAME,
or "scan": a generated 327 680-triangle displaced sphere standing in for a scan). The
views are the error model's (bench/error_model.py: fitting and held-back rotations), the
first --views of them. Rows already in --out are kept (a run resumes).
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
        row["ms"] = frame_ms(r, {m: s for m, (s, k) in todo.items()})
    return row


def frame_ms(r, scenes: dict) -> dict:
    """{name: median frame time in ms} of each scene, interleaved: ROUNDS rounds, each a
    warm frame and FRAMES timed frames of every scene in turn."""
    times = {m: [] for m in scenes}
    for _ in range(ROUNDS):
        for m, sc in scenes.items():
            r.render(sc)
            for _ in range(FRAMES):
                t = time.perf_counter()
                r.render(sc)
                times[m].append(time.perf_counter() - t)
    return {m: float(np.median(v) * 1e3) for m, v in times.items()}


# selective 2x2 with its marks forced: none (thresholds above any level), the default
# thresholds, every pixel (below zero); beside fast and uniform 2x2, in the same rounds
EXTREMES = {"fast": None, "sel2_none": (1e9, 1e9), "sel2": None, "sel2_all": (-1.0, -1.0),
            "ssaa2": None}


def extremes(r, tech, model, rotate, size) -> dict:
    """The frame time of selective 2x2 against the share of pixels it marks, from none to
    all, interleaved with fast and uniform 2x2 (ROUNDS x FRAMES each): where the redraw's
    cost follows the marked pixels, sel2_none costs about fast plus the mark pass and
    sel2_all about ssaa2; where it does not (a rasterizer whose stencil test rejects
    nothing before its per-triangle and per-sample work), all three selective rows cost
    the same."""
    todo = {}
    for m, levels in EXTREMES.items():
        k = 2 if m == "ssaa2" else 1
        sc = make_scene(make_objects(tech, model, rotate=rotate), size=size * k)
        if m.startswith("sel"):
            sc.selective = 2
            if levels is not None:
                sc.selective_levels = levels
        todo[m] = sc
    marked = {m: float((r.render_outputs(sc, ("color", "marks"))["marks"][..., 0] > 127).mean())
              for m, sc in todo.items() if m.startswith("sel")}
    return {"technique": tech, "rotate": list(rotate), "size": size, "marked": marked,
            "ms": frame_ms(r, todo)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="128")
    ap.add_argument("--views", type=int, default=2)
    ap.add_argument("--cases", default="carve,mirror,torus,uv")
    ap.add_argument("--no-timing", action="store_true")
    ap.add_argument("--extremes", action="store_true",
                    help="time selective 2x2 with no pixel, the default and every pixel "
                         "marked (first view; rows added to --extremes-out)")
    ap.add_argument("--extremes-out", default=str(REPO / "bench" / "selective_extremes.json"))
    ap.add_argument("--out", default=str(REPO / "bench" / "selective.json"))
    ap.add_argument("--figure", action="store_true",
                    help="write selective_marks.png (fast, its error, the marks, selective)")
    ap.add_argument("--report", action="store_true",
                    help="write selective.md and .png from selective.json and selective_timing.json")
    args = ap.parse_args(argv)
    if args.figure:
        from wgpu_tex.gpu.renderer import Renderer
        marks_figure(Renderer(), REPO / "bench" / "selective_marks.png")
        return 0
    if args.report:
        b = REPO / "bench"
        report(b / "selective.json", b / "selective_timing.json", b / "selective.md",
               b / "selective.png")
        return 0
    from wgpu_tex.gpu.renderer import Renderer
    r = Renderer()
    if args.extremes:
        out = Path(args.extremes_out)
        rows = _load(out)[1]
        for case in args.cases.split(","):
            tech, model = model_of(case)
            for size in map(int, args.sizes.split(",")):
                rows.append({"case": case, **extremes(r, tech, model, VIEWS[0], size)})
                print(json.dumps(rows[-1], default=lambda v: round(v, 3)), flush=True)
                write(out, rows, r)
        return 0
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
    from wgpu_tex.harness.common import meta
    from wgpu_tex.io.atomic import write_text
    from wgpu_tex.scene import Scene
    info = {**meta(r.gpu), "methods": METHODS, "rounds_frames": [ROUNDS, FRAMES],
            "levels": list(Scene.__dataclass_fields__["selective_levels"].default)}
    write_text(out, json.dumps({"meta": info, "rows": rows}, indent=1, default=float))


def _load(path) -> tuple[dict, list]:
    p = Path(path)
    if not p.exists():
        return {}, []
    data = json.loads(p.read_text())
    return data.get("meta", {}), data.get("rows", [])


def _within(rows, m, e=2.0) -> str:
    ok = sum(1 for r in rows if r["rms"][m] <= e)
    return f"{ok}/{len(rows)}"


def report(error_path, timing_path, md_path, png_path) -> None:
    """bench/selective.md (the tables) and .png (the fronts) from the two JSON files."""
    from wgpu_tex.io.atomic import write_text
    meta, rows = _load(error_path)
    tmeta, trows = _load(timing_path)
    meta = meta or tmeta
    groups: dict = {}
    for r in rows + trows:
        key = (r["case"], r["size"])
        views = groups.setdefault(key, {})
        views.setdefault(tuple(r["rotate"]), r)
    lines = ["# Selective shading: error against the truth and frame time", "",
             f"Adapter: {meta.get('adapter', '?')} ({meta.get('driver', '')}), "
             f"{meta.get('cpus', '?')} CPU cores shared with other work (load average at the timing run's start: {tmeta.get('load_average', [0.0])[0]:.1f}). Generated by "
             "`bench/selective.py --report` from `bench/selective.json` (errors) and "
             "`bench/selective_timing.json` (errors and frame times).", "",
             "Methods: **fast** (today's default: one shading sample per pixel and primitive, "
             "MSAA 4), **sel2** / **sel4** (`--quality selective` / `selective4`: the marked "
             "pixels shaded again at 2x2 / 4x4, with the frame's MSAA), **ssaa2** / **ssaa4** "
             "(uniform supersampling: k times the size, box-downsampled). Error: interior RMS "
             "in 8-bit levels against `render_reference` (float64, 4x4 rays per pixel). "
             f"Marking thresholds (levels): MSAA spread, departure {meta.get('levels', '?')}.",
             "", "## Error over the views", "",
             "Per case and size: the worst and the mean RMS over the views measured (the "
             "first N of `VIEWS` in bench/selective.py: the error model's fitting and "
             "held-back rotations), and how many views are within 2/255. Cases: a "
             "technique alone is its built-in scene (carve: the knot, mirror: the sphere, "
             "the torus, uv: the crate); `scan` is the generated 327 680-triangle displaced "
             "sphere.", "",
             "| case | px | views | fast worst / mean | sel2 | sel4 | ssaa2 | ssaa4 | "
             "within 2: fast / sel2 / sel4 / ssaa2 / ssaa4 | marked (sel2) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for (case, size), views in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1])):
        vs = list(views.values())
        cell = {m: f"{max(v['rms'][m] for v in vs):.2f} / "
                   f"{np.mean([v['rms'][m] for v in vs]):.2f}" for m in METHODS}
        within = " / ".join(_within(vs, m) for m in METHODS)
        marked = np.mean([v["marked_sel2"] for v in vs])
        lines.append(f"| {case} | {size} | {len(vs)} | {cell['fast']} | {cell['sel2']} | "
                     f"{cell['sel4']} | {cell['ssaa2']} | {cell['ssaa4']} | {within} | "
                     f"{marked:.1%} |")
    lines += ["", "## Frame time (one view each)", "",
              "Render + readback, wall clock, the median of "
              f"{tmeta.get('rounds_frames', ['?', '?'])[0]} interleaved rounds of "
              f"{tmeta.get('rounds_frames', ['?', '?'])[1]} frames in one run; the ratios "
              "against fast are the comparable numbers. 'cheaper at equal error': the "
              "selective setting against the uniform one of the same k (same samples at the "
              "marked pixels), yes when it is both faster and no less accurate (within "
              "0.05). 'marked': the share of the image's pixels re-shaded (the marks do not "
              "depend on k).", "",
              "| case | px | fast ms | sel2 | sel4 | ssaa2 | ssaa4 | RMS fast / sel2 / sel4 / "
              "ssaa2 / ssaa4 | marked | sel2 cheaper than ssaa2 | sel4 cheaper "
              "than ssaa4 |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    wins = {2: 0, 4: 0}
    for r in sorted(trows, key=lambda r: (r["case"], r["size"])):
        ms, e = r["ms"], r["rms"]
        ratio = {m: ms[m] / ms["fast"] for m in METHODS}
        cheaper = {}
        for k in (2, 4):
            cheaper[k] = ms[f"sel{k}"] < ms[f"ssaa{k}"] and e[f"sel{k}"] <= e[f"ssaa{k}"] + 0.05
            wins[k] += cheaper[k]
        lines.append(f"| {r['case']} | {r['size']} | {ms['fast']:.1f} | {ratio['sel2']:.2f}x | "
                     f"{ratio['sel4']:.2f}x | {ratio['ssaa2']:.2f}x | {ratio['ssaa4']:.2f}x | "
                     + " / ".join(f"{e[m]:.2f}" for m in METHODS)
                     + f" | {r['marked_sel2']:.1%} | "
                     f"{'yes' if cheaper[2] else 'no'} | {'yes' if cheaper[4] else 'no'} |")
    lines += ["", f"Selective cheaper than uniform supersampling at no more error: "
              f"k = 2 in {wins[2]} of {len(trows)} cases, k = 4 in {wins[4]} of {len(trows)}.", ""]
    lines += extremes_table(*_load(Path(error_path).with_name("selective_extremes.json")))
    write_text(md_path, "\n".join(lines) + "\n")
    if trows:
        plot(trows, png_path, meta)


def extremes_table(meta, rows) -> list:
    """The section of selective.md on the redraw's cost against the share marked."""
    if not rows:
        return []
    out = ["## Does the cost follow the marked pixels?", "",
           "`bench/selective.py --extremes` on "
           f"{meta.get('adapter', '?')} (load average at the start: "
           f"{meta.get('load_average', [0.0])[0]:.1f}): selective 2x2 with its marks forced "
           "to none of the pixels (thresholds above any level), the default thresholds, "
           "and every pixel (thresholds below zero), interleaved with fast and uniform "
           "2x2 in the same rounds (the first view; frame time over fast's). Where the "
           "redraw costs what it re-shades, *none* is about fast plus the mark pass and "
           "*all* about ssaa2.", "",
           "| case | px | fast ms | sel2, none marked | sel2, default (marked) | sel2, all "
           "marked | ssaa2 | all / none |", "|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["case"], r["size"])):
        ms = r["ms"]
        out.append(f"| {r['case']} | {r['size']} | {ms['fast']:.1f} | "
                   f"{ms['sel2_none'] / ms['fast']:.2f}x | {ms['sel2'] / ms['fast']:.2f}x "
                   f"({r['marked']['sel2']:.0%}) | {ms['sel2_all'] / ms['fast']:.2f}x | "
                   f"{ms['ssaa2'] / ms['fast']:.2f}x | {ms['sel2_all'] / ms['sel2_none']:.2f} |")
    ratio = [r["ms"]["sel2_all"] / r["ms"]["sel2_none"] for r in rows]
    empty = [r["ms"]["sel2_none"] / r["ms"]["fast"] for r in rows]
    over = sum(r["ms"]["sel2_none"] > r["ms"]["ssaa2"] for r in rows)
    out += ["", f"All marked against none marked: {min(ratio):.2f} to {max(ratio):.2f} "
            f"(median {float(np.median(ratio)):.2f}) over {len(rows)} cases. With no pixel "
            f"marked, selective 2x2 costs {min(empty):.2f}x to {max(empty):.2f}x fast, more "
            f"than uniform 2x2 in {over} of {len(rows)} cases."]
    return out + [""]


def marks_figure(r, path, cases=("carve:bunny.t", "mirror:bunny.t"), size=192) -> None:
    """Per case a row: the fast render, its error against the truth (x16, white: 16
    levels or more), the pixels selective shading marks, and the selective render."""
    from PIL import Image
    from wgpu_tex.io.atomic import atomic_path
    tiles = []
    for case in cases:
        tech, model = model_of(case)
        sc = make_scene(make_objects(tech, model, rotate=VIEWS[0]), size=size)
        ref = render_reference(sc, None, samples=4)
        fast = r.render(sc)[..., :3]
        sc.selective = 2
        got = r.render_outputs(sc, ("color", "marks"))
        err = np.abs(fast.astype(float) - ref.rgb * 255).max(-1)
        grey = [np.clip(err * 16, 0, 255).astype(np.uint8),
                (got["marks"][..., 0] > 127).astype(np.uint8) * 255]
        tiles.append(np.concatenate([fast] + [np.repeat(g[..., None], 3, -1) for g in grey]
                                    + [got["color"][..., :3]], 1))
    with atomic_path(path) as tmp:
        Image.fromarray(np.concatenate(tiles, 0)).save(tmp, format="PNG")


def plot(trows, path, meta) -> None:
    """Error against frame time (over fast's) per case, one panel per size: the selective
    and the uniform fronts from fast."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from wgpu_tex.io.atomic import atomic_path
    sizes = sorted({r["size"] for r in trows})
    fig, axes = plt.subplots(1, len(sizes), figsize=(5 * len(sizes), 4.2), squeeze=False)
    cases = sorted({r["case"] for r in trows})
    colours = {c: plt.cm.tab10(i % 10) for i, c in enumerate(cases)}
    for ax, size in zip(axes[0], sizes):
        for r in [r for r in trows if r["size"] == size]:
            t = {m: r["ms"][m] / r["ms"]["fast"] for m in METHODS}
            c = colours[r["case"]]
            ax.plot([t[m] for m in ("fast", "sel2", "sel4")],
                    [r["rms"][m] for m in ("fast", "sel2", "sel4")], "-o", color=c,
                    label=r["case"])
            ax.plot([t[m] for m in ("fast", "ssaa2", "ssaa4")],
                    [r["rms"][m] for m in ("fast", "ssaa2", "ssaa4")], "--s", color=c, alpha=0.6)
        ax.axhline(2.0, color="grey", lw=0.8)
        ax.set_xscale("log")
        ax.set_xlabel("frame time / fast's")
        ax.set_ylabel("interior RMS (levels)")
        ax.set_title(f"{size} px (solid: fast, sel2, sel4; dashed: ssaa2, ssaa4)", fontsize=9)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"selective shading vs uniform supersampling on {meta.get('adapter', '?')}",
                 fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
