"""Time against error: every knob that trades frame time for accuracy, measured against the
CPU ground truth (``wgpu_tex.truth.reference``, 4x4 supersampled, analytic shapes).

Knobs (one at a time around each technique's defaults, at a 128 px display, perspective
fovy 40, model rotated (30, 40, 10)):

- torus: tessellation (n_psi x n_phi = N x 2N, from 4x8 to 512x1024, i.e. the issue's
  "8x4 to 1024x512" counted ring x tube) and ``auto``; the fixed fine grid versus auto at
  128/256/512 px (equal error, time saved); the silhouette error of each grid, measured on
  a white, unlit torus on black (GPU coverage = pixel value) against the reference's
  sub-sample coverage; the footprint taps (0..4), the brick's mip filter (box, kaiser,
  lanczos3 against the default lanczos2), the flat triangles' uv instead of the surface
  point, and the previous default (one hardware tap, box mips, flat uv, auto 0.1 px) at
  128/256/512 px, then issue 17's
  knobs added to it one at a time (``LADDER``: which knob bought what).
- mirror: ``normal`` vs ``reflect`` lookup at fovy 20/40/70/100 (each against the exact,
  reflected-ray truth); lookup per vertex (interpolated) vs per fragment on icospheres of
  2..5 subdivisions; the sphere shaded on the exact sphere (the default, ``surface``) vs
  the interpolated vertex normals on icospheres 2..5 and at 256 / 512 px, and vs the
  sphere's normal at the eye ray's hit (``sphere_hit``) per size and per icosphere.
- carve: icosphere subdivisions 1..5. (Its texture coordinate is linear in the position,
  so per-vertex interpolation is already exact: there is no per-fragment variant to time.)
- all: texture filtering (nearest / linear / mipmapped with LOD bias 0 .. -1.5 /
  anisotropic), MSAA 1 and 4, 2x2 supersampling (render at 2x and box-downsample; the
  downsample is not timed), and output resolution 128 / 256 / 512 px.

Each case: GPU time (render-pass timestamps) and wall time (``render()`` to numpy), medians
over 3 rounds x 5 frames (rounds interleave all cases, so load changes on a shared machine
fall on all alike; the comparisons that decide a default, ``AB_GROUPS``, are timed again
frame-interleaved, ``summary["ab"]``, the tables at the top of the ``.md``), and errors in 0..255 levels: ``rms`` / ``max`` over the
reference's interior (``metrics.compare``), ``object_rms`` over every pixel the object
touches (edges included: what MSAA changes). Writes ``bench/time_vs_error.json``, ``.csv``,
``.md`` (every case as a table)
and ``.png`` (Pareto fronts of GPU time against object RMS per technique). References are
cached across knobs that do not change the ground truth.

    PYTHONPATH=. .venv/bin/python bench/time_vs_error.py [--quick] [--out bench/time_vs_error]
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from wgpu_tex import make_object, make_scene  # noqa: E402
from wgpu_tex.techniques import default_texture                     # noqa: E402
from wgpu_tex.scene.mesh import Mesh                                     # noqa: E402
from wgpu_tex.truth.metrics import compare, erode                        # noqa: E402
from wgpu_tex.truth.reference import Sphere, render_reference            # noqa: E402
from wgpu_tex.scene.procedural import icosphere                           # noqa: E402
from wgpu_tex.techniques import get as get_technique               # noqa: E402
from wgpu_tex.techniques import torus as torus_mod                 # noqa: E402
from wgpu_tex.scene.textures import Texture                              # noqa: E402

ROTATE = (30.0, 40.0, 10.0)
DISPLAY = 128
FOVY = 40.0
FINE_FOR_PX = 1024        # the fixed "fine" torus grid: what auto picks for a 1024 px view
# the torus's defaults before issue 17: one hardware tap, box mips, the flat triangles' uv,
# automatic tessellation at 0.1 px
PREVIOUS_TORUS = {"taps": 0, "on_surface": False, "target": 0.1, "filter": "mipmap", "mip_filter": "box",
                  "lod_bias": -1.0}

# ... and the knobs issue 17 added, one per step (cumulative); the next step is the default
LADDER = (("+ 2 footprint taps", {"taps": 2}),
          ("+ Lanczos-2 mips", {"taps": 2, "mip_filter": "lanczos2"}),
          ("+ on the surface", {"taps": 2, "mip_filter": "lanczos2", "on_surface": True}))


@dataclass
class Case:
    technique: str
    sweep: str
    label: str
    knobs: dict = field(default_factory=dict)   # filter, lod_bias, msaa, segments, mesh,
    size: int = DISPLAY                         # lookup, evaluate; absent = the default
    fovy: float = FOVY
    scale: int = 1                              # render at scale x size, box-downsample
    front: bool = True                          # same scene and truth as the default
    silhouette: bool = False                    # also measure the torus outline


# -- the cases ---------------------------------------------------------------------------
def cases(quick: bool) -> list[Case]:
    out: list[Case] = []
    filters = [("nearest", None), ("linear", None)]
    biases = (0.0, -0.5, -1.0) if quick else (0.0, -0.25, -0.5, -0.75, -1.0, -1.5)
    msaas = (1, 4)
    for tech in ("carve", "mirror", "torus"):
        out.append(Case(tech, "default", "default", silhouette=tech == "torus"))
        for msaa in msaas:
            for flt, _ in filters:
                out.append(Case(tech, "filter", f"{flt} msaa{msaa}", {"filter": flt, "msaa": msaa}))
            for b in biases:
                out.append(Case(tech, "filter", f"mip bias{b:g} msaa{msaa}",
                                {"filter": "mipmap", "lod_bias": b, "msaa": msaa}))
        if tech != "mirror":   # the mirror picks its own level (textureSampleLevel)
            # (lavapipe's 3D anisotropic filtering is very slow: one 3D case only)
            plan = ((4, (0.0,)),) if tech == "carve" else ((4, (0.0, -0.5, -1.0)), (16, (0.0,)))
            for a, bs in plan:
                for b in (bs[:1] if quick else bs):
                    out.append(Case(tech, "filter", f"aniso{a} bias{b:g} msaa4",
                                    {"filter": f"aniso{a}", "lod_bias": b, "msaa": 4}))
        out.append(Case(tech, "ssaa", "2x2 supersampled", scale=2))
        for size in ((256,) if quick else (256, 512)):
            out.append(Case(tech, "size", f"default {size}px", size=size, front=False,
                            silhouette=tech == "torus"))
    levels = (1, 2, 3, 4, 5) if not quick else (1, 3, 5)
    for k in levels:
        out.append(Case("carve", "mesh", f"icosphere({k})", {"mesh": k}))
    for k in levels[1:]:
        for ev in ("fragment", "vertex"):
            out.append(Case("mirror", "evaluate", f"{ev} icosphere({k})", {"mesh": k, "evaluate": ev}))
    for k in levels[1:]:
        out.append(Case("mirror", "surface", f"interpolated normals icosphere({k})",
                        {"mesh": k, "surface": "mesh"}))
    for size in ((256,) if quick else (256, 512)):
        for k in (4, 5):
            out.append(Case("mirror", "surface", f"interpolated normals icosphere({k}) {size}px",
                            {"mesh": k, "surface": "mesh"}, size=size, front=False))
    # the exact sphere at the eye ray's hit: per size, and per tessellation at 128 px
    for size in ((DISPLAY, 256) if quick else (DISPLAY, 256, 512)):
        out.append(Case("mirror", "surface", f"sphere_hit icosphere(4) {size}px",
                        {"surface": "sphere_hit"}, size=size, front=size == DISPLAY))
    for k in levels[1:]:
        if k != 4:
            out.append(Case("mirror", "surface", f"sphere_hit icosphere({k})",
                            {"mesh": k, "surface": "sphere_hit"}))
    for fovy in ((20.0, 70.0) if quick else (20.0, 70.0, 100.0)):
        for lookup in ("normal", "reflect"):
            out.append(Case("mirror", "lookup", f"{lookup} fovy{fovy:g}", {"lookup": lookup},
                            fovy=fovy, front=False))
    out.append(Case("mirror", "lookup", "normal fovy40", {"lookup": "normal"}))
    grid = (4, 8, 16, 32, 64, 128, 512) if quick else (4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128, 256, 512)
    for n in grid:
        out.append(Case("torus", "segments", f"{n}x{2 * n}", {"segments": (n, 2 * n)}, silhouette=True))
    targets = (0.5, 0.25, 0.1) if quick else (0.5, 0.25, 0.15, 0.1, 0.05)
    for size in ((DISPLAY, 256) if quick else (DISPLAY, 256, 512)):
        for t in targets:
            out.append(Case("torus", "auto-target", f"auto {t:g}px {size}px", {"target": t},
                            size=size, front=size == DISPLAY, silhouette=True))
        out.append(Case("torus", "auto-target", f"converged 128x256 {size}px",
                        {"segments": (128, 256)}, size=size, front=False, silhouette=True))
    for taps in (0, 1, 3, 4):
        out.append(Case("torus", "footprint", f"taps {taps}", {"taps": taps}))
    for mf in ("box", "kaiser", "lanczos3"):
        out.append(Case("torus", "mip-filter", f"mips {mf}", {"filter": "mipmap", "mip_filter": mf,
                                                               "lod_bias": -1.0}))
    out.append(Case("torus", "on-surface", "flat triangles' uv", {"on_surface": False}))
    out.append(Case("torus", "on-surface", "flat triangles' uv, auto 0.1px",
                    {"on_surface": False, "target": 0.1}))
    for size in ((DISPLAY, 256) if quick else (DISPLAY, 256, 512)):
        out.append(Case("torus", "previous-default", f"previous default {size}px", dict(PREVIOUS_TORUS),
                        size=size, front=size == DISPLAY))
    # which knob bought what: the previous default, then one knob added per step (the last
    # step, auto 0.25 px, is the default: the "default" and "size" cases)
    for size in ((DISPLAY, 256) if quick else (DISPLAY, 256, 512)):
        for label, knobs in LADDER:
            out.append(Case("torus", "ladder", f"{label} {size}px", {**PREVIOUS_TORUS, **knobs},
                            size=size, front=size == DISPLAY))
    fine = fine_segments()
    for size in ((DISPLAY, 256) if quick else (DISPLAY, 256, 512)):
        out.append(Case("torus", "auto-vs-fixed", f"fixed {fine[0]}x{fine[1]} {size}px",
                        {"segments": fine}, size=size, front=size == DISPLAY, silhouette=True))
    return out


def fine_segments() -> tuple[int, int]:
    """The fixed grid a torus needs to meet the auto target filling a FINE_FOR_PX view."""
    return auto_for(FINE_FOR_PX, FOVY)


def auto_for(size: int, fovy: float) -> tuple[int, int]:
    from wgpu_tex.truth.reference import Torus, camera_for
    R, r = torus_mod.DEFAULT_RADII
    scene = make_scene([make_object("torus")], size=size, fovy=fovy)
    cam = camera_for(scene, Torus(R, r), "torus")
    return torus_mod.auto_segments(R, r, torus_mod.pixels_per_unit(cam, size, radius=R + r))


# -- objects, textures, references ---------------------------------------------------------
class Builder:
    """Builds each case's object from shared meshes and textures (so uploads are reused)
    and caches the reference images by what defines the ground truth."""

    def __init__(self, samples: int = 4):
        self.samples = samples
        self.meshes: dict = {}
        self.textures: dict = {}
        self.refs: dict = {}
        self.ref_seconds = 0.0

    def mesh(self, k: int) -> Mesh:
        if k not in self.meshes:
            # marked as the sphere it approximates, as the built-in sphere is (the mirror
            # then shades the exact sphere: its default, surface="sphere")
            self.meshes[k] = Mesh(*icosphere(k), name=f"icosphere({k})", analytic="sphere")
        return self.meshes[k]

    def texture(self, tech: str, flt: str | None, mip_filter: str = "box") -> Texture | None:
        if flt is None:
            return None
        key = (tech, flt, mip_filter)
        if key not in self.textures:
            base = default_texture(get_technique(tech).texture.default)
            kw = dict(filter="linear", wrap=base.wrap, mipmaps=False, label=f"{base.label} {flt}",
                      mip_filter=mip_filter)
            if flt == "nearest":
                kw["filter"] = "nearest"
            elif flt == "mipmap":
                kw["mipmaps"] = True
            elif flt.startswith("aniso"):
                kw.update(mipmaps=True, anisotropy=int(flt[5:]))
            self.textures[key] = Texture(base.data, **kw)
        return self.textures[key]

    def obj(self, case: Case, white: bool = False):
        k = case.knobs
        tech = case.technique
        tex = self.texture(tech, k.get("filter"), k.get("mip_filter", "box"))
        if white:
            tex = self.white()
        model = None if tech == "torus" else self.mesh(k.get("mesh", 4))
        kw = {}
        if tech == "torus":
            kw["tiles"] = torus_mod.default_tiles_for({}, None)   # the brick's, also when white
            if k.get("segments"):
                kw["segments"] = k["segments"]
        if "lookup" in k:
            kw["lookup"] = k["lookup"]
        obj = make_object(tech, model, tex, rotate=ROTATE, **kw)
        for p in ("lod_bias", "evaluate", "taps", "on_surface", "surface"):
            if p in k:
                obj.params[p] = k[p]
        if "target" in k:
            obj.params["segment_error_px"] = k["target"]
        return obj

    def white(self) -> Texture:
        if "white" not in self.textures:
            self.textures["white"] = Texture(np.full((4, 4, 3), 255, np.uint8), mipmaps=False)
        return self.textures["white"]

    def reference(self, tech: str, size: int, fovy: float):
        """The anti-aliased truth: exact shape, reflected-ray mirror lookup, the default
        texture at level 0 with its linear filter."""
        key = (tech, size, fovy)
        if key not in self.refs:
            t0 = time.perf_counter()
            if tech == "torus":
                obj, shape = make_object("torus", rotate=ROTATE), None
            else:
                obj = make_object(tech, self.mesh(1), rotate=ROTATE,
                                  **({"lookup": "reflect"} if tech == "mirror" else {}))
                shape = Sphere(1.0)
            scene = make_scene([obj], size=size, fovy=fovy)
            base = default_texture(get_technique(tech).texture.default)
            self.refs[key] = render_reference(scene, shape, samples=self.samples, texture=base)
            self.ref_seconds += time.perf_counter() - t0
        return self.refs[key]


# -- measuring ------------------------------------------------------------------------------
def downsample(img: np.ndarray, k: int) -> np.ndarray:
    if k == 1:
        return img
    h, w = img.shape[0] // k, img.shape[1] // k
    small = img[..., :3].astype(np.float64).reshape(h, k, w, k, 3).mean(axis=(1, 3))
    return np.round(small).astype(np.uint8)


def object_rms(img, ref) -> float:
    """RMS (0..255) over every pixel the reference object touches, widened by one pixel."""
    touched = ~erode(~(ref.coverage > 0), 1)
    err = img[..., :3].astype(np.float64) - ref.rgb * 255.0
    return float(np.sqrt(np.mean(err[touched] ** 2)))


def edge_shift(gpu_coverage: np.ndarray, ref_coverage: np.ndarray) -> dict:
    """Silhouette error in pixels: the area the GPU outline misses (minus what it adds),
    per pixel of outline length (a polygon inscribed in a circle with sagitta s misses
    2/3 s on average); also the RMS coverage difference over the outline's pixels."""
    ref = np.asarray(ref_coverage, float)
    dy, dx = np.diff(ref, axis=0), np.diff(ref, axis=1)
    perimeter = float(np.sqrt(dy[:, :-1] ** 2 + dx[:-1, :] ** 2).sum())
    diff = ref - gpu_coverage
    band = ~erode(~((ref > 0) & (ref < 1)), 1)
    return {"edge_shift_px": float(diff.sum() / max(perimeter, 1e-9)),
            "edge_coverage_rms": float(np.sqrt(np.mean(diff[band] ** 2))),
            "perimeter_px": perimeter}


def triangles(renderer, obj) -> int:
    return int(renderer.object_state(obj).index_count // 3)


def measure_case(renderer, builder: Builder, case: Case, warmup: int):
    """First frames and errors of ``case``; returns (row, scene) -- the scene is timed
    later, in rounds over all cases (:func:`time_rounds`)."""
    msaa = case.knobs.get("msaa", 4)
    obj = builder.obj(case)
    scene = make_scene([obj], size=case.size * case.scale, msaa=msaa, fovy=case.fovy)
    img = renderer.render(scene)                     # uploads, pipelines, generation
    compute_ms = renderer.last_gpu_passes.get("compute")
    for _ in range(warmup):
        img = renderer.render(scene)
    img = downsample(img, case.scale)
    ref = builder.reference(case.technique, case.size, case.fovy)
    c = compare(img, ref.rgb, ref.coverage)
    tech = get_technique(case.technique)
    row = {"technique": case.technique, "sweep": case.sweep, "label": case.label,
           "size": case.size, "fovy": case.fovy, "msaa": msaa, "scale": case.scale,
           "front": case.front,
           "filter": case.knobs.get("filter", "default"),
           "lod_bias": tech.constants_for(obj.params).get("LOD_BIAS"),
           "mesh": case.knobs.get("mesh", 4 if case.technique != "torus" else None),
           "lookup": obj.params.get("lookup", "reflect") if case.technique == "mirror" else None,
           "evaluate": obj.params.get("evaluate", "fragment") if case.technique == "mirror" else None,
           "surface": obj.params.get("surface", "mesh") if case.technique == "mirror" else None,
           "triangles": triangles(renderer, obj), "gpu_ms": None, "wall_ms": None,
           "compute_ms": compute_ms, "rms": c["rms"], "max": c["max"], "psnr": c["psnr"],
           "object_rms": object_rms(img, ref), "silhouette_mismatches": c["silhouette_mismatches"]}
    if case.technique == "torus":
        key = renderer.object_state(obj).geometry_key[1]
        row["segments"] = f"{key[2]}x{key[3]}"
        row["auto"] = torus_mod.is_auto(obj.params)
        consts = tech.constants_for(obj.params)
        row["taps"], row["on_surface"] = consts["TAPS"], bool(consts["ON_SURFACE"])
        row["mip_filter"] = (obj.texture or default_texture(tech.texture.default)).mip_filter
    if case.silhouette:
        white = builder.obj(case, white=True)
        wscene = make_scene([white], size=case.size, msaa=4, fovy=case.fovy, light=False,
                            background=(0.0, 0.0, 0.0))
        cov = renderer.render(wscene)[..., 0].astype(np.float64) / 255.0
        row.update(edge_shift(cov, ref.coverage))
    return row, scene


def time_rounds(renderer, rows, scenes, rounds: int, frames: int, progress=None) -> None:
    """Time every scene ``frames`` times per round, ``rounds`` rounds, in an order that
    keeps scenes sharing a render target (size, MSAA) together; one untimed frame
    before each scene's batch. GPU and wall medians over all its timed frames go into
    its row. Rounds spread a shared machine's load changes over all cases alike."""
    order = sorted(range(len(rows)), key=lambda i: (scenes[i].size, scenes[i].msaa))
    walls = {i: [] for i in order}
    gpus = {i: [] for i in order}
    for _ in range(rounds):
        for i in order:
            renderer.render(scenes[i])
            for _ in range(frames):
                t0 = time.perf_counter()
                renderer.render(scenes[i])
                walls[i].append((time.perf_counter() - t0) * 1e3)
                gpus[i].append(renderer.last_gpu_ms)
            if progress is not None:
                progress.update(1)
    for i in order:
        rows[i]["wall_ms"] = float(np.median(walls[i]))
        g = gpus[i]
        rows[i]["gpu_ms"] = float(np.median(g)) if g and all(x is not None for x in g) else None


AB_ROUNDS = 10    # the A/B groups: rounds of 3 frames per scene, interleaved scene by scene


def _mirror_surface(r) -> bool:
    """The default, the interpolated normals on icosphere(4) and (5), and the sphere's
    normal at the eye ray's hit on icosphere(3) and (4)."""
    if r["technique"] != "mirror":
        return False
    if r["sweep"] in ("default", "size"):
        return True
    hit = "sphere_hit" in r["label"]
    return r["sweep"] == "surface" and r["mesh"] in ((3, 4) if hit else (4, 5))


# the comparisons that decide a default, timed again frame-interleaved per size (a load
# change during one case's batch then cannot decide them): name -> (which rows, the order
# of their sweeps; the first row is the one the others are timed against)
AB_GROUPS = {
    "torus ladder": (lambda r: r["technique"] == "torus",
                     ("previous-default", "ladder", "default", "size")),
    "mirror surface": (_mirror_surface, ("default", "size", "surface")),
}


def time_ab(renderer, rows, scenes, rounds: int, frames: int = 3) -> dict:
    """Each AB_GROUPS group, per size: its scenes timed ``rounds`` x ``frames``, interleaved
    scene by scene; {group: {size: [{"label", "gpu_ms", "ratio"}]}}, the ratio against the
    group's first scene (the previous default, the default)."""
    out: dict = {}
    for name, (member, order) in AB_GROUPS.items():
        rows_in = [i for i, r in enumerate(rows) if member(r) and r["sweep"] in order]
        for size in sorted({rows[i]["size"] for i in rows_in}):
            idx = [i for i in rows_in if rows[i]["size"] == size]
            idx.sort(key=lambda i: order.index(rows[i]["sweep"]))    # stable: case order within
            ms = {i: [] for i in idx}
            for i in idx:
                renderer.render(scenes[i])
            for _ in range(rounds):
                for i in idx:
                    for _ in range(frames):
                        renderer.render(scenes[i])
                        ms[i].append(renderer.last_gpu_ms)
            med = {i: float(np.median(ms[i])) for i in idx}
            out.setdefault(name, {})[size] = [
                {"label": rows[i]["label"], "rms": rows[i]["rms"], "object_rms": rows[i]["object_rms"],
                 "gpu_ms": med[i], "ratio": med[i] / med[idx[0]]} for i in idx]
    return out


# -- analysis ---------------------------------------------------------------------------------
def time_of(row) -> float:
    return row["gpu_ms"] if row["gpu_ms"] is not None else row["wall_ms"]


TIME_TOLERANCE = 0.05     # timings closer than this are a tie (frame-time noise)
ERROR_TOLERANCE = 0.02    # levels: errors closer than this are a tie


def dominates(a: dict, b: dict, err: str = "object_rms") -> bool:
    """``a`` is clearly better than ``b``: faster beyond the timing noise and no less
    accurate, or more accurate beyond the error tolerance at no more time."""
    ta, tb = time_of(a), time_of(b)
    return ((ta < (1 - TIME_TOLERANCE) * tb and a[err] <= b[err])
            or (ta <= (1 + TIME_TOLERANCE) * tb and a[err] < b[err] - ERROR_TOLERANCE))


def same_render(a: dict, b: dict) -> bool:
    """Two cases that produced the same image (one configuration reached by two sweeps,
    e.g. the default and its own filter setting)."""
    return all(a[k] == b[k] for k in ("technique", "size", "fovy", "rms", "object_rms", "max"))


def pareto(rows: list[dict], err: str = "object_rms") -> list[dict]:
    """The rows no other row dominates (within the tolerances), fastest first. Cases that
    rendered the same image are one configuration: they are timed together (the median
    of their times) and are on the front, or off it, together."""
    groups: list[list[dict]] = []
    for r in rows:
        for g in groups:
            if same_render(g[0], r):
                g.append(r)
                break
        else:
            groups.append([r])
    reps = [{**g[0], "gpu_ms": _median([x["gpu_ms"] for x in g]),
             "wall_ms": _median([x["wall_ms"] for x in g])} for g in groups]
    keep = [i for i, r in enumerate(reps)
            if not any(dominates(o, r, err) for j, o in enumerate(reps) if j != i)]
    front = [r for i in keep for r in groups[i]]
    return sorted(front, key=time_of)


def _median(xs):
    xs = [x for x in xs if x is not None]
    return float(np.median(xs)) if xs else None


def summarize(rows: list[dict]) -> dict:
    out = {}
    for tech in [t for t in ("carve", "mirror", "torus") if any(r["technique"] == t for r in rows)]:
        mine = [r for r in rows if r["technique"] == tech and r["front"]]
        front = pareto(mine)
        for r in rows:
            if r["technique"] == tech:
                r["pareto"] = any(r is f for f in front)
        d = next(r for r in mine if r["sweep"] == "default")
        out[tech] = {"default": {k: d[k] for k in ("gpu_ms", "wall_ms", "rms", "object_rms", "max",
                                                   "triangles", "msaa", "lod_bias")},
                     "default_on_front": d["pareto"],
                     "front": [r["label"] for r in front]}
    # auto versus the fixed fine grid at each size
    auto = {r["size"]: r for r in rows if r["technique"] == "torus" and r["sweep"] in ("default", "size")}
    fixed = {r["size"]: r for r in rows if r["sweep"] == "auto-vs-fixed"}
    out["auto_vs_fixed"] = []
    for size in sorted(set(auto) & set(fixed)):
        a, f = auto[size], fixed[size]
        out["auto_vs_fixed"].append({
            "size": size, "auto_segments": a["segments"], "fixed_segments": f["segments"],
            "auto_gpu_ms": a["gpu_ms"], "fixed_gpu_ms": f["gpu_ms"],
            "auto_wall_ms": a["wall_ms"], "fixed_wall_ms": f["wall_ms"],
            "saved_gpu": 1 - time_of(a) / time_of(f),
            "auto_rms": a["rms"], "fixed_rms": f["rms"],
            "auto_edge_shift_px": a.get("edge_shift_px"), "fixed_edge_shift_px": f.get("edge_shift_px")})
    return out


def plot(rows: list[dict], summary: dict, path: Path, meta: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 3, figsize=(16, 9.5))
    tlabel = "GPU ms (render pass)" if meta.get("timestamps") else "wall ms"
    colours = {"default": "k", "filter": "tab:blue", "ssaa": "tab:purple", "mesh": "tab:green",
               "evaluate": "tab:green", "lookup": "tab:red", "segments": "tab:orange",
               "auto-vs-fixed": "tab:brown", "auto-target": "tab:cyan"}
    for ax, tech in zip(axes[0], ("carve", "mirror", "torus")):
        mine = [r for r in rows if r["technique"] == tech and r["front"]]
        for sweep in sorted({r["sweep"] for r in mine}):
            pts = [r for r in mine if r["sweep"] == sweep]
            ax.scatter([time_of(r) for r in pts], [r["object_rms"] for r in pts], s=18,
                       c=colours.get(sweep, "grey"), label=sweep, alpha=0.75)
        front = pareto(mine)
        ax.plot([time_of(r) for r in front], [r["object_rms"] for r in front], "k--", lw=1,
                label="Pareto front")
        d = next(r for r in mine if r["sweep"] == "default")
        ax.scatter([time_of(d)], [d["object_rms"]], marker="*", s=220, c="gold",
                   edgecolors="k", zorder=5, label="default")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"{tech}: {DISPLAY} px, time vs error")
        ax.set_xlabel(tlabel)
        ax.set_ylabel("RMS error over the object, 0..255")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    ax = axes[1][0]
    look = [r for r in rows if r["technique"] == "mirror" and r["sweep"] in ("lookup", "default")
            and r["mesh"] == 4 and r["filter"] == "default" and r["evaluate"] == "fragment"]
    for lookup, style in (("normal", "o-"), ("reflect", "s-")):
        pts = sorted((r for r in look if r["lookup"] == lookup), key=lambda r: r["fovy"])
        ax.plot([r["fovy"] for r in pts], [r["rms"] for r in pts], style, label=lookup)
    ax.set_title("mirror: lookup under perspective")
    ax.set_xlabel("field of view, degrees")
    ax.set_ylabel("interior RMS vs reflected-ray truth")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax = axes[1][1]
    for size, mark in ((DISPLAY, "o-"), (256, "s-"), (512, "^-")):
        pts = sorted((r for r in rows if r["sweep"] == "auto-target" and r["size"] == size
                      and r["auto"]), key=lambda r: time_of(r))
        if not pts:
            continue
        line, = ax.plot([time_of(r) for r in pts], [r["rms"] for r in pts], mark, label=f"{size} px")
        for r in pts:
            ax.annotate(f"{r['label'].split()[1]}", (time_of(r), r["rms"]), fontsize=6,
                        xytext=(3, 3), textcoords="offset points")
        conv = [r for r in rows if r["sweep"] == "auto-target" and r["size"] == size and not r["auto"]]
        if conv:
            ax.axhline(conv[0]["rms"], color=line.get_color(), ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_title("torus: auto target (px chord error); dotted: 128x256")
    ax.set_xlabel(tlabel)
    ax.set_ylabel("interior RMS, 0..255")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax = axes[1][2]
    av = summary["auto_vs_fixed"]
    x = np.arange(len(av))
    ax.bar(x - 0.2, [time_of({"gpu_ms": a["auto_gpu_ms"], "wall_ms": a["auto_wall_ms"]}) for a in av],
           0.4, label="auto")
    ax.bar(x + 0.2, [time_of({"gpu_ms": a["fixed_gpu_ms"], "wall_ms": a["fixed_wall_ms"]}) for a in av],
           0.4, label=f"fixed {av[0]['fixed_segments'] if av else ''}")
    ax.set_xticks(x, [f"{a['size']} px\nauto {a['auto_segments']}" for a in av])
    ax.set_ylabel(tlabel)
    ax.set_title("torus: automatic vs fixed fine tessellation")
    ax.legend()
    fig.suptitle(f"time vs error on {meta.get('adapter', '?')} ({meta.get('driver', '')})", fontsize=10)
    fig.tight_layout()
    from wgpu_tex.io.atomic import atomic_path
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


CSV_FIELDS = ("technique", "sweep", "label", "size", "fovy", "msaa", "scale", "filter", "lod_bias",
              "mesh", "lookup", "evaluate", "surface", "segments", "auto", "taps", "on_surface", "mip_filter", "triangles", "gpu_ms", "wall_ms",
              "compute_ms", "rms", "object_rms", "max", "psnr", "silhouette_mismatches",
              "edge_shift_px", "edge_coverage_rms", "front", "pareto")


def markdown(rows: list[dict], meta: dict, summary: dict | None = None) -> str:
    """Every case of a run as one markdown table per technique (what TIME_VS_ERROR.md
    quotes), headed by the adapter, the load and the date."""
    load = ", ".join(f"{x:.1f}" for x in meta.get("load_average", []))
    out = [f"# Time against error: every case of the latest run", "",
           f"Written by `bench/time_vs_error.py` from the same run as `time_vs_error.json`: "
           f"{meta['adapter']}, {meta.get('driver', '')}, {meta.get('date', '')}, load average "
           f"{load}, {len(rows)} cases in {meta.get('seconds')} s. GPU ms: render-pass "
           "timestamps, wall ms: `render()` to numpy, medians over "
           f"{meta.get('rounds')} rounds x {meta.get('frames')} frames; errors in 0..255 levels "
           f"against the float64 truth ({meta.get('reference_samples')}x"
           f"{meta.get('reference_samples')}); front: on the technique's Pareto front of GPU "
           "time against object RMS.", ""]
    ab = (summary or {}).get("ab", {})
    if "torus ladder" in ab:
        sizes = sorted(ab["torus ladder"])
        out += ["## Which knob bought what (torus)", "",
                "One knob added per step to the previous default (one hardware trilinear tap, "
                "box mips, the flat triangles' uv, auto 0.1 px); the last step is today's "
                "default (auto 0.25 px). Interior RMS; GPU ms (median) and its ratio to the "
                "previous default at the same size, timed again after the sweep with the steps "
                f"interleaved ({summary.get('ab_rounds', AB_ROUNDS)} rounds x 3 frames each).", "",
                "| step | " + " | ".join(f"{s} px: RMS, GPU ms (x previous)" for s in sizes) + " |",
                "|---|" + "---|" * len(sizes)]
        for i, st in enumerate(ab["torus ladder"][sizes[0]]):
            name = ("default: + auto 0.25 px" if st["label"].startswith("default") else
                    st["label"].rsplit(" ", 1)[0])
            cells = [ab["torus ladder"][s][i] for s in sizes]
            out.append(f"| {name} | " + " | ".join(f"{c['rms']:.2f}, {c['gpu_ms']:.2f} ({c['ratio']:.2f})"
                                                    for c in cells) + " |")
        out.append("")
    if "mirror surface" in ab:
        out += ["## The mirror's built-in sphere: how it is shaded", "",
                "Interior RMS / object RMS, GPU ms and its ratio to the default (icosphere(4), "
                "`surface=\"sphere\"`) at the same size, interleaved as above.", "",
                "| size | case | RMS | object RMS | GPU ms (x default) |", "|---:|---|---:|---:|---|"]
        for size, cells in sorted(ab["mirror surface"].items()):
            for c in cells:
                out.append(f"| {size} | {c['label']} | {c['rms']:.2f} | {c['object_rms']:.2f} | "
                           f"{c['gpu_ms']:.2f} ({c['ratio']:.2f}) |")
        out.append("")
    for tech in ("carve", "mirror", "torus"):
        mine = [r for r in rows if r["technique"] == tech]
        if not mine:
            continue
        out += [f"## {tech}", "", "| sweep | case | px | MSAA | GPU ms | wall ms | RMS | max | "
                "object RMS | front |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
        for r in mine:
            gpu = f"{r['gpu_ms']:.2f}" if r.get("gpu_ms") else "-"
            out.append(f"| {r['sweep']} | {r['label']} | {r['size']} | {r['msaa']} | {gpu} | "
                       f"{r['wall_ms']:.2f} | {r['rms']:.2f} | {r['max']:.1f} | "
                       f"{r['object_rms']:.2f} | {'yes' if r.get('pareto') else ''} |")
        out.append("")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer knobs and frames (~1-2 min)")
    ap.add_argument("--out", default=str(REPO / "bench" / "time_vs_error"),
                    help="output path without extension (.json, .csv, .png are written)")
    ap.add_argument("--frames", type=int, default=None, help="timed frames per case")
    ap.add_argument("--samples", type=int, default=4, help="reference supersampling k (k x k)")
    ap.add_argument("--only", default=None, help="comma-separated techniques to run")
    args = ap.parse_args(argv)
    from tqdm import tqdm
    from wgpu_tex.harness.benchmark import meta as bench_meta
    from wgpu_tex.gpu.device import get_gpu
    from wgpu_tex.gpu.renderer import Renderer
    gpu = get_gpu()
    renderer = Renderer(gpu, timestamps=True)
    frames = args.frames or (3 if args.quick else 5)
    rounds = 1 if args.quick else 3
    warmup = 2
    todo = cases(args.quick)
    if args.only:
        keep = set(args.only.split(","))
        todo = [c for c in todo if c.technique in keep]
    builder = Builder(args.samples)
    t0 = time.perf_counter()
    rows, scenes = [], []
    bar = tqdm(total=len(todo) * (1 + rounds), unit="step", desc="errors, then timing")
    for case in todo:
        bar.set_postfix_str(f"{case.technique}: {case.label}"[:40])
        row, scene = measure_case(renderer, builder, case, warmup)
        rows.append(row)
        scenes.append(scene)
        bar.update(1)
    bar.set_postfix_str(f"timing {rounds} x {frames} frames per case")
    time_rounds(renderer, rows, scenes, rounds, frames, bar)
    bar.close()
    summary = summarize(rows)
    summary["ab_rounds"] = AB_ROUNDS if not args.quick else 3
    summary["ab"] = time_ab(renderer, rows, scenes, summary["ab_rounds"])
    meta = bench_meta(gpu)
    meta.update({"seconds": round(time.perf_counter() - t0, 1), "reference_seconds":
                 round(builder.ref_seconds, 1), "frames": frames, "rounds": rounds, "warmup": warmup,
                 "reference_samples": args.samples, "quick": args.quick,
                 "auto_target_px": torus_mod.AUTO_TARGET_PX, "fine_for_px": FINE_FOR_PX})
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    from wgpu_tex.io.atomic import atomic_path, write_text
    write_text(out.with_suffix(".json"), json.dumps({"meta": meta, "summary": summary, "rows": rows},
                                                    indent=1, default=float))
    with atomic_path(out.with_suffix(".csv")) as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)
    write_text(out.with_suffix(".md"), markdown(rows, meta, summary))
    if len({r["technique"] for r in rows}) == 3:
        plot(rows, summary, out.with_suffix(".png"), meta)
    for tech in ("carve", "mirror", "torus"):
        if tech in summary:
            d = summary[tech]["default"]
            print(f"{tech:6s} default: {d['gpu_ms'] or d['wall_ms']:.1f} ms, RMS {d['rms']:.2f} "
                  f"(object {d['object_rms']:.2f}), on front: {summary[tech]['default_on_front']}")
    for size, steps in summary["ab"].get("torus ladder", {}).items():
        prev, default = steps[0], steps[-1]
        print(f"torus {size} px: RMS {prev['rms']:.2f} -> {default['rms']:.2f}, GPU time "
              f"x{default['ratio']:.2f} (interleaved)")
    for a in summary.get("auto_vs_fixed", []):
        print(f"torus {a['size']} px: auto {a['auto_segments']} {a['auto_gpu_ms']:.1f} ms vs fixed "
              f"{a['fixed_segments']} {a['fixed_gpu_ms']:.1f} ms: saves {100 * a['saved_gpu']:.0f} %")
    print(f"{len(rows)} cases in {meta['seconds']} s (references {meta['reference_seconds']} s); "
          f"wrote {out}.json/.csv/.md/.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
