"""The frame-time benchmark harness behind ``wgpu-tex bench`` and ``bench/frame_time.py``.

Owns: the workloads (each technique at several image sizes and triangle counts), the
contenders timed side by side in one process (this renderer; the floor of
``wgpu_tex/harness/floor.py``, a minimal wgpu-py program drawing the same triangles with the same
texture; pygfx with the same mesh and texture), the interleaved timing loop (one frame of
each contender per round, so the load of a shared machine falls on all of them alike),
the result JSON, the printed table, the target checks and the plot; and the 100-frame
rotation with per-frame skipping on and off.

Frame time: "wall" is one ``render()``-to-numpy call (encode, submit, GPU work, readback);
"gpu" is the render pass's begin/end GPU timestamps (where the device has timestamp-query).
Medians over the timed frames after warm-up. Memory: the growth of the process's RSS
while a contender is set up and renders its first frame (lavapipe's "GPU memory" is host
memory), and the process's peak RSS.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wgpu_tex import techniques

from wgpu_tex.harness.common import MODEL_ENV, default_model, meta, pygfx_available  # noqa: F401

SIZES = (256, 512, 1024, 2048)
TRIANGLES = (1_000, 10_000, 100_000, 1_000_000, 2_000_000)
TARGET_SIZE = 1024
TARGETS = {"vs_floor_max": 1.25, "vs_pygfx_min": 8.0, "growth_slope_max": 1.0}


# ----------------------------------------------------------------------------- helpers
def load_floor():
    """The floor program (``wgpu_tex.harness.floor``)."""
    from wgpu_tex.harness import floor
    return floor


def rss_mb() -> float | None:
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError):
        try:
            import psutil
            return psutil.Process().memory_info().rss / 2**20
        except Exception:
            return None


def trim_memory() -> None:
    """Collect garbage and hand freed heap back to the OS (glibc), so the RSS growth
    measured next belongs to what is set up next rather than filling freed pages."""
    import gc
    gc.collect()
    try:
        import ctypes
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


def peak_rss_mb() -> float:
    """Peak resident memory of this process in MB: from ``resource`` (POSIX), else
    psutil's (Windows: the peak working set), else 0 when neither is there."""
    try:
        import resource
    except ImportError:
        try:
            import psutil
        except ImportError:
            return 0.0
        info = psutil.Process().memory_info()
        return getattr(info, "peak_wset", info.rss) / 2**20
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 1024


def _median(xs):
    xs = [x for x in xs if x is not None]
    return float(np.median(xs)) if xs else None


# ----------------------------------------------------------------------------- workloads
@dataclass
class Workload:
    """One technique's object and the same data in plain arrays for the floor and pygfx."""

    technique: str
    model: str
    triangles: int
    obj: object                     # SceneObject
    positions: np.ndarray           # float32 (V, 3), as uploaded (relative to the box)
    normals: np.ndarray             # float32 (V, 3)
    index: np.ndarray               # uint32 (T, 3)
    texels: np.ndarray              # uint8 RGBA (H, W, 4) or (D, H, W, 4)
    levels: list                    # the mip chain the renderer uploads (level 0 = texels)
    texcoords: np.ndarray           # float32 (V, 2) or (V, 3): what pygfx samples at
    floor_uv: np.ndarray | None     # float32 (V, 2) for the floor's 2D lookup (torus)
    wrap: str = "clamp"
    lod_bias: float = 0.0           # the technique's LOD_BIAS (mip level offset)


def _levels(tex) -> list:
    return tex.mip_levels(tex.texels())      # the levels the renderer uploads (its mip filter)


def _bias(obj) -> float:
    from wgpu_tex import techniques
    return float(techniques.get(obj.technique).constants_for(obj.params).get("LOD_BIAS", 0.0))


def knot_for(triangles: int):
    """Torus-knot (positions, triangles) with about ``triangles`` triangles (the default
    knot's segments:sides ratio of 320:24)."""
    from wgpu_tex.scene import procedural as resources
    sides = max(3, int(round(math.sqrt(triangles / (2 * 320 / 24)))))
    segments = max(3, int(round(triangles / (2 * sides))))
    return resources.torus_knot_mesh(segments=segments, sides=sides)


def make_workload(technique: str, triangles: int | None = None, model=None) -> Workload:
    """``model``: a mesh path (the techniques that draw meshes), or None: the torus knot
    with ``triangles`` triangles; a technique of generated geometry takes only
    ``triangles`` (its ``bench_options``)."""
    from wgpu_tex.scene import geometry
    from wgpu_tex import techniques
    from wgpu_tex.api import make_object
    from wgpu_tex.techniques import default_texture
    from wgpu_tex.scene.mesh import Mesh
    tech = techniques.get(technique)
    tex = default_texture(tech.texture.default)
    if tech.compute is not None:        # generated geometry (the torus's grid)
        options, label = tech.bench_options(triangles or 65_536)
        obj = make_object(technique, **options)
        g = tech.bench_geometry(obj.params)
        return Workload(technique, label, len(g.triangles), obj,
                        g.positions.astype(np.float32), g.normals.astype(np.float32),
                        g.triangles.astype(np.uint32), tex.texels(), _levels(tex), g.uvs.astype(np.float32),
                        g.uvs.astype(np.float32), wrap="repeat", lod_bias=_bias(obj))
    if model is not None:
        from wgpu_tex.io import load_mesh
        mesh, label = load_mesh(model), Path(model).name
    else:
        pos, tri = knot_for(triangles or 65_536)
        mesh, label = Mesh(pos, tri, name="knot"), "torus knot"
    obj = make_object(technique, mesh)
    prep = geometry.prepare_mesh(mesh)
    if tech.texture.dimension == "3d":   # solid texturing: tc in the unit box
        tc = prep.positions_rel * np.float32(prep.box_scale) + prep.box_offset
    else:  # the sphere-map normal lookup, t = 1 at the top of the map
        n = prep.normals / np.maximum(np.linalg.norm(prep.normals, axis=1, keepdims=True), 1e-30)
        tc = np.stack([0.5 + 0.5 * n[:, 0], 0.5 - 0.5 * n[:, 1]], 1)
    return Workload(technique, label, len(prep.triangles), obj,
                    prep.positions_rel * np.float32(prep.unit),   # model units, centred
                    prep.normals, prep.triangles, tex.texels(), _levels(tex), tc.astype(np.float32), None,
                    lod_bias=_bias(obj))


# ----------------------------------------------------------------------------- contenders
class Ours:
    """This renderer. ``bare``: the nearest it comes to the floor's work (lighting off;
    the mirror's per-pixel normal lookup instead of the reflected ray; the torus's one
    hardware tap at the interpolated uv)."""

    name = "ours"

    def __init__(self, gpu, wl: Workload, size, msaa, light=True, bare=False):
        from wgpu_tex.api import make_scene
        from wgpu_tex.gpu.renderer import Renderer
        from wgpu_tex.scene import SceneObject
        self.renderer = Renderer(gpu, timestamps=True)
        obj = wl.obj
        if bare:
            light = False
            bare_tech = techniques.get(wl.technique)
            if bare_tech.accepts("lookup"):         # the course's normal lookup
                obj = SceneObject(obj.technique, mesh=obj.mesh, texture=obj.texture,
                                  params={**obj.params, "lookup": "normal"})
            if bare_tech.accepts("on_surface"):     # one hardware tap at the flat triangle's uv
                obj = SceneObject(obj.technique, texture=obj.texture,
                                  params={**obj.params, "taps": 0, "on_surface": False})
        self.scene = make_scene([obj], size=size, msaa=msaa, light=light)
        self.image = self.renderer.render(self.scene)

    def frame(self):
        self.image = self.renderer.render(self.scene)
        return self.renderer.last_gpu_passes.get("draw")


class FloorContender:
    name = "floor"

    def __init__(self, floor_mod, device, wl: Workload, size, msaa, mvp):
        self.fl = floor_mod.Floor(wl.positions, wl.normals, wl.index, wl.levels, size, msaa,
                                  texcoords=wl.floor_uv if wl.floor_uv is not None else wl.texcoords,
                                  mvp=mvp, device=device, lod_bias=wl.lod_bias)
        self.image = self.fl.frame()

    def frame(self):
        self.image = self.fl.frame()
        return self.fl.last_gpu_ms


class Pygfx:
    """pygfx 0.17: the same mesh and texture map (3D texture with 3D texcoords for carve),
    Phong lighting where ours is lit, the same camera; pixel_ratio 1 and ppaa "none"
    (``defaults=True``: pygfx's own defaults, SSAA x2 and DDAA, for reference)."""

    name = "pygfx"

    def __init__(self, wl: Workload, size, camera, lit: bool, defaults: bool = False):
        import pygfx as gfx
        from rendercanvas.offscreen import RenderCanvas
        self.canvas = RenderCanvas(size=(size, size), pixel_ratio=1)
        kw = {} if defaults else {"pixel_ratio": 1, "ppaa": "none", "pixel_filter": "nearest"}
        self.renderer = gfx.renderers.WgpuRenderer(self.canvas, **kw)
        dim = 3 if wl.texels.ndim == 4 else 2
        geo = gfx.Geometry(positions=wl.positions, indices=wl.index.astype(np.int32),
                           normals=wl.normals, texcoords=wl.texcoords)
        tmap = gfx.TextureMap(gfx.Texture(wl.texels, dim=dim), filter="linear", wrap=wl.wrap)
        mat = (gfx.MeshPhongMaterial if lit else gfx.MeshBasicMaterial)(map=tmap)
        self.scene = gfx.Scene()
        self.scene.add(gfx.Background.from_color((0.1, 0.1, 0.12, 1.0)))
        self.scene.add(gfx.Mesh(geo, mat))
        if lit:
            self.scene.add(gfx.AmbientLight(intensity=0.75), gfx.DirectionalLight(intensity=2.0))
        near, far = camera.near_far()
        self.camera = gfx.PerspectiveCamera(camera.fovy, 1.0, depth_range=(near, far))
        self.camera.local.position = (0.0, 0.0, float(camera.distance))
        self.camera.look_at((0.0, 0.0, 0.0))
        self.canvas.request_draw(lambda: self.renderer.render(self.scene, self.camera))
        self.image = np.asarray(self.canvas.draw())

    def frame(self):
        self.image = np.asarray(self.canvas.draw())
        return None


# ----------------------------------------------------------------------------- timing
@dataclass
class Settings:
    techniques: tuple = field(default_factory=techniques.benchmarked)
    sizes: tuple = SIZES
    triangles: tuple = TRIANGLES
    sweep_size: int = 512           # image size of the triangle sweep
    target_size: int = TARGET_SIZE  # the size sweep's case the targets are checked at
    model: str | None = None        # the real model for the size sweep (carve, mirror)
    msaa: int = 1
    warmup: int = 2
    min_frames: int = 5
    max_frames: int = 40
    case_budget_s: float = 5.0      # timed rounds per case stop near this
    pygfx: bool = True
    pygfx_defaults: bool = True     # also pygfx with its own defaults at the target cases
    floor: bool = True
    extra: dict = field(default_factory=dict)


def time_rounds(contenders: dict, warmup: int, min_frames: int, max_frames: int,
                budget_s: float) -> dict:
    """Interleave one frame of every contender per round; returns per contender the wall
    and GPU milliseconds of the timed rounds."""
    walls = {k: [] for k in contenders}
    gpus = {k: [] for k in contenders}
    rounds, start = 0, None
    while True:
        for name, c in contenders.items():
            t0 = time.perf_counter()
            g = c.frame()
            walls[name].append((time.perf_counter() - t0) * 1e3)
            gpus[name].append(g)
        rounds += 1
        if rounds == warmup:
            for k in contenders:
                walls[k].clear()
                gpus[k].clear()
            start = time.perf_counter()
        if rounds > warmup:
            n = rounds - warmup
            if n >= max_frames or (n >= min_frames and time.perf_counter() - start >= budget_s):
                break
    return {k: {"wall_ms": walls[k], "gpu_ms": gpus[k]} for k in contenders}


def run_case(gpu, floor_mod, wl: Workload, size: int, st: Settings, kind: str) -> dict:
    """Time one workload at one size; ``kind`` names the sweep it belongs to."""
    lit = techniques.get(wl.technique).lit
    contenders, mem = {}, {}
    trim_memory()
    r0 = rss_mb()
    ours = Ours(gpu, wl, size, st.msaa)
    contenders["ours"] = ours
    mem["ours"] = (rss_mb() or 0) - (r0 or 0)
    cam = ours.renderer.last_camera
    if st.floor and floor_mod is not None:
        trim_memory()
        r0 = rss_mb()
        contenders["floor"] = FloorContender(floor_mod, gpu.device, wl, size, st.msaa,
                                             cam.view_proj())
        mem["floor"] = (rss_mb() or 0) - (r0 or 0)
    target = size == st.target_size and kind == "sizes"
    if target:
        contenders["ours_bare"] = Ours(gpu, wl, size, st.msaa, bare=True)
    if st.pygfx and pygfx_available():
        trim_memory()
        r0 = rss_mb()
        contenders["pygfx"] = Pygfx(wl, size, cam, lit)
        mem["pygfx"] = (rss_mb() or 0) - (r0 or 0)
    t0 = time.perf_counter()
    raw = time_rounds(contenders, st.warmup, st.min_frames, st.max_frames, st.case_budget_s)
    if target and st.pygfx and st.pygfx_defaults and pygfx_available():
        # seconds a frame: a few rounds of its own, paired with ours again
        extra = time_rounds({"ours": ours, "pygfx_defaults": Pygfx(wl, size, cam, lit, defaults=True)},
                            1, 2, 3, 0.0)
        raw["pygfx_defaults"] = extra["pygfx_defaults"]
        raw["pygfx_defaults"]["ours_wall_ms"] = extra["ours"]["wall_ms"]
    out = {"technique": wl.technique, "model": wl.model, "triangles": int(wl.triangles),
           "size": size, "pixels": size * size, "msaa": st.msaa, "sweep": kind,
           "target_case": target, "frames": len(raw["ours"]["wall_ms"]),
           "seconds": round(time.perf_counter() - t0, 2), "results": {}}
    for name, r in raw.items():
        out["results"][name] = {
            "wall_ms": _median(r["wall_ms"]), "gpu_ms": _median(r["gpu_ms"]),
            "wall_p10_ms": float(np.percentile(r["wall_ms"], 10)),
            "wall_p90_ms": float(np.percentile(r["wall_ms"], 90)),
            "rss_setup_mb": round(mem.get(name, 0.0), 1)}
    ratios = {}
    w = raw["ours"]["wall_ms"]
    if "floor" in raw:
        paired = [a / b for a, b in zip(w, raw["floor"]["wall_ms"])]
        ratios["ours_vs_floor_wall"] = _median(paired)
        og, fg = out["results"]["ours"]["gpu_ms"], out["results"]["floor"]["gpu_ms"]
        ratios["ours_vs_floor_gpu"] = og / fg if og and fg else None
        if "ours_bare" in raw:
            ratios["bare_vs_floor_wall"] = _median(
                [a / b for a, b in zip(raw["ours_bare"]["wall_ms"], raw["floor"]["wall_ms"])])
            bg = out["results"]["ours_bare"]["gpu_ms"]
            ratios["bare_vs_floor_gpu"] = bg / fg if bg and fg else None
    for peer in ("pygfx", "pygfx_defaults"):
        if peer in raw:
            mine = raw[peer].get("ours_wall_ms", w)
            ratios[f"{peer}_vs_ours_wall"] = _median([b / a for a, b in zip(mine, raw[peer]["wall_ms"])])
    out["ratios"] = ratios
    out["rss_mb"] = round(rss_mb() or 0.0, 1)
    out["peak_rss_mb"] = round(peak_rss_mb(), 1)
    return out


def run(st: Settings, log=print) -> dict:
    """The whole sweep: per technique, image sizes on the real model (torus: a 65,536
    triangle grid), then triangle counts at ``sweep_size``."""
    from wgpu_tex.gpu.device import get_gpu
    gpu = get_gpu()
    floor_mod = load_floor() if st.floor else None
    model = st.model if st.model is not None else default_model()
    result = {"meta": meta(gpu), "settings": {k: v for k, v in vars(st).items()}, "cases": []}
    result["meta"]["floor"] = "wgpu_tex/harness/floor.py" if floor_mod else "not run"
    t_start = time.perf_counter()
    for tech in st.techniques:
        generated = techniques.get(tech).compute is not None
        wl = make_workload(tech, 65_536, None if generated else model)
        for size in st.sizes:
            case = run_case(gpu, floor_mod, wl, size, st, "sizes")
            result["cases"].append(case)
            log(format_case(case))
        for tri in st.triangles:
            wl = make_workload(tech, tri)
            case = run_case(gpu, floor_mod, wl, st.sweep_size, st, "triangles")
            result["cases"].append(case)
            log(format_case(case))
    result["meta"]["seconds"] = round(time.perf_counter() - t_start, 1)
    result["summary"] = summarize(result)
    return result


# ----------------------------------------------------------------------------- reporting
def _fmt(x, spec=".1f"):
    return "-" if x is None else format(x, spec)


def format_case(c: dict) -> str:
    r, q = c["results"], c["ratios"]
    get = lambda k, f: r.get(k, {}).get(f)  # noqa: E731
    return (f"{c['technique']:<6} {c['model'][:14]:<14} {c['triangles']:>9,} {c['size']:>5} "
            f"{c['frames']:>3}  ours {_fmt(get('ours', 'wall_ms')):>7} (gpu {_fmt(get('ours', 'gpu_ms')):>6})"
            f"  floor {_fmt(get('floor', 'wall_ms')):>7} (gpu {_fmt(get('floor', 'gpu_ms')):>6})"
            f"  pygfx {_fmt(get('pygfx', 'wall_ms')):>7}"
            f"  ours/floor {_fmt(q.get('ours_vs_floor_wall'), '.2f'):>5}"
            f"  pygfx/ours {_fmt(q.get('pygfx_vs_ours_wall'), '.2f'):>5}")


def table(result: dict) -> str:
    m = result["meta"]
    head = (f"adapter: {m['adapter']} ({m['adapter_type']}, {m['backend']}; {m['driver']}); "
            f"wgpu {m['wgpu']} (wgpu-native {m.get('wgpu_native', '?')}); "
            f"pygfx {m.get('pygfx', 'absent')}; {m['cpus']} CPUs; msaa {result['settings']['msaa']}\n"
            f"times are medians in ms (wall: render to numpy; gpu: render-pass timestamps)\n"
            f"{'tech':<6} {'model':<14} {'triangles':>9} {'size':>5} {'n':>3}")
    lines = [head] + [format_case(c) for c in result["cases"]]
    s = result.get("summary") or summarize(result)
    lines.append("")
    for tech, t in s["per_technique"].items():
        f = lambda k: _fmt(t.get(k), ".2f")  # noqa: E731
        lines.append(
            f"{tech} at {result['settings']['target_size']}px ({t.get('target_triangles', 0):,} triangles): "
            f"ours/floor {f('vs_floor')} wall, {f('vs_floor_gpu')} gpu (target <= {TARGETS['vs_floor_max']}); "
            f"lighting off (mirror: normal lookup) {f('bare_vs_floor')} wall, {f('bare_vs_floor_gpu')} gpu; "
            f"pygfx/ours {f('vs_pygfx')} (target >= {TARGETS['vs_pygfx_min']}; pygfx defaults "
            f"{f('vs_pygfx_defaults')}); growth exponent in triangles {f('slope_triangles')} "
            f"(floor {f('slope_triangles_floor')}), in pixels {f('slope_pixels')} (floor "
            f"{f('slope_pixels_floor')}) (target <= {TARGETS['growth_slope_max']})")
    return "\n".join(lines)


def markdown(result: dict) -> str:
    """The cases as a Markdown table (median wall ms, GPU ms in brackets)."""
    rows = ["| technique | model | triangles | size | frames | ours | floor | pygfx | ours/floor "
            "| pygfx/ours | RSS MB |", "|" + "---|" * 11]
    for c in result["cases"]:
        r, q = c["results"], c["ratios"]
        cell = lambda k: (f"{_fmt(r[k]['wall_ms'])} ({_fmt(r[k]['gpu_ms'])})" if r.get(k, {}).get("gpu_ms")  # noqa: E731
                          else _fmt(r.get(k, {}).get("wall_ms")))
        rows.append(f"| {c['technique']} | {c['model']} | {c['triangles']:,} | {c['size']} | {c['frames']} "
                    f"| {cell('ours')} | {cell('floor')} | {cell('pygfx')} "
                    f"| {_fmt(q.get('ours_vs_floor_wall'), '.2f')} | {_fmt(q.get('pygfx_vs_ours_wall'), '.2f')} "
                    f"| {_fmt(c.get('rss_mb'), '.0f')} |")
    return "\n".join(rows)


def _slope(xs, ys) -> float | None:
    """Exponent k of t ~ n^k: the least-squares slope in log-log over the upper half of
    the curve (where fixed per-frame costs no longer dominate; at least two points)."""
    pts = sorted((x, y) for x, y in zip(xs, ys) if y)
    if len(pts) < 2 or pts[0][0] == pts[-1][0]:
        return None
    top = pts[max(0, (len(pts) - 1) // 2):]
    lx, ly = np.log([p[0] for p in top]), np.log([p[1] for p in top])
    return float(np.polyfit(lx, ly, 1)[0])


def summarize(result: dict) -> dict:
    per = {}
    for tech in {c["technique"] for c in result["cases"]}:
        cs = [c for c in result["cases"] if c["technique"] == tech]
        tgt = [c for c in cs if c["target_case"]]
        t = {}
        if tgt:
            t["vs_floor"] = tgt[0]["ratios"].get("ours_vs_floor_wall")
            t["vs_floor_gpu"] = tgt[0]["ratios"].get("ours_vs_floor_gpu")
            t["bare_vs_floor"] = tgt[0]["ratios"].get("bare_vs_floor_wall")
            t["bare_vs_floor_gpu"] = tgt[0]["ratios"].get("bare_vs_floor_gpu")
            t["vs_pygfx"] = tgt[0]["ratios"].get("pygfx_vs_ours_wall")
            t["vs_pygfx_defaults"] = tgt[0]["ratios"].get("pygfx_defaults_vs_ours_wall")
            t["target_triangles"] = tgt[0]["triangles"]
        tri = [c for c in cs if c["sweep"] == "triangles"]
        siz = [c for c in cs if c["sweep"] == "sizes"]
        for who, suffix in (("ours", ""), ("floor", "_floor")):
            t["slope_triangles" + suffix] = _slope(
                [c["triangles"] for c in tri], [c["results"].get(who, {}).get("wall_ms") for c in tri])
            t["slope_pixels" + suffix] = _slope(
                [c["pixels"] for c in siz], [c["results"].get(who, {}).get("wall_ms") for c in siz])
        t["meets"] = {
            "vs_floor": t.get("vs_floor") is not None and t["vs_floor"] <= TARGETS["vs_floor_max"],
            "vs_pygfx": t.get("vs_pygfx") is not None and t["vs_pygfx"] >= TARGETS["vs_pygfx_min"],
            "growth": all(k is not None and k <= TARGETS["growth_slope_max"] + 0.1
                          for k in (t["slope_triangles"], t["slope_pixels"]))}
        per[tech] = t
    return {"per_technique": dict(sorted(per.items())), "targets": TARGETS}


def plot(result: dict, path) -> None:
    """Frame time against triangles and against pixels, per technique (log-log), with
    the floor and pygfx and a linear reference through ours' largest point."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    techs = sorted({c["technique"] for c in result["cases"]})
    fig, axes = plt.subplots(len(techs), 2, figsize=(11, 3.6 * len(techs)), squeeze=False)
    styles = {"ours": ("C0", "o-"), "floor": ("C2", "s--"), "pygfx": ("C3", "^:")}
    for row, tech in zip(axes, techs):
        for ax, sweep, key, label in ((row[0], "triangles", "triangles", "triangles"),
                                      (row[1], "sizes", "pixels", "pixels (size^2)")):
            cs = sorted((c for c in result["cases"] if c["technique"] == tech and c["sweep"] == sweep),
                        key=lambda c: c[key])
            if not cs:
                continue
            xs = np.array([c[key] for c in cs], float)
            for name, (col, st) in styles.items():
                rs = [c["results"].get(name, {}) for c in cs]
                if any(r.get("wall_ms") is not None for r in rs):
                    ys = np.array([r.get("wall_ms", np.nan) for r in rs], float)
                    lo = ys - np.array([r.get("wall_p10_ms", np.nan) for r in rs], float)
                    hi = np.array([r.get("wall_p90_ms", np.nan) for r in rs], float) - ys
                    ax.errorbar(xs, ys, yerr=[lo, hi], fmt=st, color=col, label=name,
                                capsize=2, lw=1)
            y_last = cs[-1]["results"]["ours"]["wall_ms"]
            ax.plot(xs, y_last * xs / xs[-1], color="0.6", lw=0.8, label="linear")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(label)
            ax.set_ylabel("wall ms / frame (median, p10-p90)")
            sub = (f"{cs[0]['size']}px" if sweep == "triangles" else f"{cs[0]['model']}, {cs[0]['triangles']:,} tris")
            ax.set_title(f"{tech}: frame time vs {sweep} ({sub})", fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7)
    fig.suptitle(f"{result['meta']['adapter']}, {result['meta']['driver']}; wgpu {result['meta']['wgpu']}",
                 fontsize=9)
    fig.tight_layout()
    from wgpu_tex.io.atomic import atomic_path
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)


# ----------------------------------------------------------------------------- per-frame skipping
def rotation_benchmark(technique: str, frames: int = 100, size: int = 512, msaa: int = 4,
                       step_deg: float = 3.6) -> dict:
    """A ``frames``-frame rotation of the built-in model with per-frame skipping on and
    off (``Renderer(skip_unchanged=False)``), interleaved frame by frame."""
    from wgpu_tex.api import make_object, make_scene
    from wgpu_tex.gpu.device import get_gpu
    from wgpu_tex.gpu.renderer import Renderer
    gpu = get_gpu()
    runs = {}
    for name, skip in (("skip", True), ("no_skip", False)):
        obj = make_object(technique)
        r = Renderer(gpu, skip_unchanged=skip)
        sc = make_scene([obj], size=size, msaa=msaa)
        r.render(sc)
        r.counters.clear()
        runs[name] = (r, obj, sc, [])
    for i in range(frames):
        for name, (r, obj, sc, times) in runs.items():
            obj.rotation = (20.0, i * step_deg, 0.0)
            t0 = time.perf_counter()
            r.render(sc)
            times.append((time.perf_counter() - t0) * 1e3)
    out = {"technique": technique, "frames": frames, "size": size, "msaa": msaa}
    for name, (r, _, _, times) in runs.items():
        out[name] = {"median_ms": _median(times), "total_s": round(sum(times) / 1e3, 2),
                     "counters_per_frame": {k: v / frames for k, v in sorted(r.counters.items())}}
    out["no_skip_vs_skip"] = _median([b / a for a, b in zip(runs["skip"][3], runs["no_skip"][3])])
    return out


# ----------------------------------------------------------------------------- command line
def quick_settings(**kw) -> Settings:
    """About a minute on 2 cores: fewer sizes, triangle counts and frames."""
    base = dict(sizes=(256, 1024), triangles=(1_000, 30_000, 300_000), min_frames=3,
                max_frames=6, case_budget_s=0.8, pygfx_defaults=False, warmup=1)
    base.update(kw)
    return Settings(**base)


def settings_from_args(args) -> Settings:
    kw = {}
    if args.techniques:
        kw["techniques"] = tuple(args.techniques)
    if args.sizes:
        kw["sizes"] = tuple(args.sizes)
    if args.triangles:
        kw["triangles"] = tuple(args.triangles)
    if args.model:
        kw["model"] = args.model
    if args.frames:
        kw.update(min_frames=args.frames, max_frames=args.frames, case_budget_s=0.0)
    kw["msaa"] = args.msaa or 1
    kw["pygfx"] = not args.no_pygfx
    return quick_settings(**kw) if args.quick else Settings(**kw)


def cmd_bench(args):
    from wgpu_tex.io.atomic import check_output_path, write_text
    if getattr(args, "stress", False):
        if args.markdown:
            check_output_path(args.markdown, (".md",), "hostile-input report")
        from wgpu_tex.harness import hostile
        return hostile.cmd_stress(args)
    if getattr(args, "peers", False):
        for out, suffixes in ((args.json, (".json",)), (args.plot, (".png",)), (args.markdown, (".md",))):
            if out:
                check_output_path(out, suffixes, "peers benchmark output")
        from wgpu_tex.harness import peers
        return peers.cmd_peers(args)
    for out, suffixes in ((args.json, (".json",)), (args.plot, (".png", ".svg", ".pdf")),
                          (args.markdown, (".md",))):
        if out:
            check_output_path(out, suffixes, "benchmark output")
    st = settings_from_args(args)
    result = run(st)
    if args.rotation:
        result["rotation"] = [rotation_benchmark(t, frames=args.rotation) for t in st.techniques]
    print()
    print(table(result))
    for rot in result.get("rotation", []):
        print(f"rotation {rot['technique']}: {rot['frames']} frames, skip {rot['skip']['median_ms']:.1f} ms, "
              f"no skip {rot['no_skip']['median_ms']:.1f} ms, ratio {rot['no_skip_vs_skip']:.2f}")
    if args.json:
        write_text(args.json, json.dumps(result, indent=1))
        print(f"wrote {args.json}")
    if args.plot:
        plot(result, args.plot)
        print(f"wrote {args.plot}")
    if args.markdown:
        write_text(args.markdown, markdown(result) + "\n")
        print(f"wrote {args.markdown}")
    return result


def add_arguments(p):
    p.add_argument("--quick", action="store_true", help="about a minute: fewer sizes, meshes, frames")
    p.add_argument("--techniques", nargs="+", choices=techniques.benchmarked(),
                   help="default: all")
    p.add_argument("--sizes", nargs="+", type=int, help=f"image sizes (default {' '.join(map(str, SIZES))})")
    p.add_argument("--triangles", nargs="+", type=_count,
                   help="triangle counts of the mesh sweep (default 1e3 1e4 1e5 1e6 2e6)")
    p.add_argument("--model", help="real model for the size sweep of carve and mirror "
                                   "(default ../shared/data/models/bunny.t when present)")
    p.add_argument("--frames", type=int, help="timed frames per case (default: adaptive)")
    p.add_argument("--msaa", type=int, choices=(1, 4), help="samples per pixel (default 1; "
                                                            "--peers: both 1 and 4)")
    p.add_argument("--no-pygfx", action="store_true", help="leave pygfx out")
    p.add_argument("--rotation", type=int, nargs="?", const=100, default=0, metavar="FRAMES",
                   help="also time a rotation with per-frame skipping on and off (default 100 frames)")
    p.add_argument("--peers", action="store_true",
                   help="instead: the same scenes drawn by moderngl, pyrender, PyVista and Open3D "
                        "(those installed: the 'peers' extra), interleaved with this renderer, "
                        "with cold starts and a contact sheet (--plot)")
    p.add_argument("--stress", action="store_true",
                   help="instead: the hostile-input corpus (data loss, planted caches, hangs, "
                        "memory from tiny inputs, clashing outputs, tracebacks, writes outside "
                        "a manifest's folder, the API's validation), each case in a fresh "
                        "process; status 1 if any case fails (--markdown writes the table)")
    p.add_argument("--peer", dest="peer_names", action="append", choices=("moderngl", "pyrender", "pyvista", "open3d"),
                   help="with --peers: only these peers (repeatable; default all)")
    p.add_argument("--no-cold-start", action="store_true", help="with --peers: leave the one-shot runs out")
    p.add_argument("--cold-runs", type=_count, default=None, metavar="N",
                   help="with --peers: one-shot runs per contender, cold and warm each (default 2)")
    p.add_argument("--json", help="write the results here")
    p.add_argument("--plot", help="write the frame-time curves here (PNG)")
    p.add_argument("--markdown", help="write the table here (Markdown)")


def _count(text: str) -> int:
    """A positive count, also written like 1e5."""
    import argparse
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a count such as 20000 or 2e4, got {text!r}") from None
    if not (value >= 1 and value == int(value)):
        raise argparse.ArgumentTypeError(f"expected a positive whole count, got {text!r}")
    return int(value)


def add_commands(sub, add_common, add_technique_options):
    p = sub.add_parser("bench", help="frame-time benchmark against the floor and pygfx",
                       description="Time every technique at several image sizes and triangle "
                                   "counts beside a minimal wgpu-py program (the floor) and pygfx, "
                                   "interleaved in one process; print a table and ratios.")
    add_arguments(p)
    p.set_defaults(func=cmd_bench)
