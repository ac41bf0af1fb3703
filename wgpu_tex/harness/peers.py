"""The peers benchmark behind ``wgpu-tex bench --peers`` and ``bench/peers.py``.

Owns: the other Python renderers drawing the renderer's scene (pyrender, PyVista/VTK and,
when installed, Open3D: the torus's mesh, its texture's level 0 and a directional light
from the same direction, seen by the same camera; the moderngl program is
``wgpu_tex.harness.gl_peer``, a port of the techniques' shaders, so it also draws the
carve and mirror scenes), the per-frame timing interleaved frame by frame with the
renderer in one process (each round one frame of every contender, the order rotating from
round to round; a peer's figure is the median over rounds of its time divided by ours in
the same round), the one-shot cold start per technique (against the peers that drew it)
of each as a subprocess to PNG (cold: a fresh, empty ``XDG_CACHE_HOME``, so Mesa's shader
cache and the procedural textures start empty; warm: the caches filled) with the
subprocess's peak resident memory, the contact sheet of every contender's frame, and the
result JSON and table. A peer that is not installed, or fails to start, is skipped with
its reason printed and recorded.

Where a peer lacks a feature the scene uses, it draws its nearest (said in ``NOTES``):
pyrender and Open3D shade physically based, not Phong; pyrender on Mesa EGL always
renders with 4x MSAA; PyVista and pyrender filter with their own mipmaps. They draw the
torus only (a 2D texture on uv); carve's 3D texture and mirror's sphere map are drawn by
the moderngl port alone.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

PEERS = ("moderngl", "pyrender", "pyvista", "open3d")
# set-up order in one process: VTK's EGL set-up leaves an earlier pyrender context unusable
# (EGL_BAD_CONTEXT on its next eglMakeCurrent); a pyrender made after VTK works
SETUP_ORDER = ("pyvista", "open3d", "moderngl", "pyrender")
TORUS_ONLY = ("pyrender", "pyvista", "open3d")
NOTES = {
    "moderngl": "hand-written OpenGL 3.3 ports of the techniques' default WGSL paths "
                "(same uniforms, mip chain, sampler, constants); EGL",
    "pyrender": "PYOPENGL_PLATFORM=egl; physically based shading; Mesa EGL forces 4x MSAA "
                "whatever the case asks",
    "pyvista": "VTK offscreen (EGL where VTK has it); Phong with the same coefficients, "
               "anti-aliasing off",
    "open3d": "OffscreenRenderer (Filament); defaultLit material",
}


# ----------------------------------------------------------------------------- peers
def _world_mesh(inp):
    """(positions, normals, uv, index) of ``inp``'s object in the camera-aligned world."""
    obj = np.frombuffer(inp.object, np.float32)
    model = obj[:16].reshape(4, 4).T.astype(np.float64)
    nmat = obj[16:32].reshape(4, 4).T[:3, :3].astype(np.float64)
    a = inp.arrays
    pos = a["position"] @ model[:3, :3].T + model[:3, 3]
    nrm = a["normal"] @ nmat.T
    return pos.astype(np.float32), nrm.astype(np.float32), a.get("uv"), a["index"]


def _look_pose(z_axis) -> np.ndarray:
    """A rigid pose whose +z is ``z_axis`` (what a camera or light looks away from)."""
    z = np.asarray(z_axis, float) / np.linalg.norm(z_axis)
    up = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.99 else np.array([1.0, 0.0, 0.0])
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2] = x, np.cross(z, x), z
    return pose


def _level0_rgb(inp) -> np.ndarray:
    return np.ascontiguousarray(inp.levels[0][..., :3])


class PyrenderPeer:
    name = "pyrender"

    def __init__(self, inp):
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
        import pyrender
        pos, nrm, uv, tri = _world_mesh(inp)
        GL_LINEAR, GL_LMLL, GL_REPEAT = 0x2601, 0x2703, 0x2901
        tex = pyrender.Texture(source=_level0_rgb(inp), source_channels="RGB",
                               sampler=pyrender.Sampler(magFilter=GL_LINEAR, minFilter=GL_LMLL,
                                                        wrapS=GL_REPEAT, wrapT=GL_REPEAT))
        mat = pyrender.MetallicRoughnessMaterial(baseColorTexture=tex, metallicFactor=0.0,
                                                 roughnessFactor=0.6, doubleSided=True)
        prim = pyrender.Primitive(positions=pos, normals=nrm, texcoord_0=uv, indices=tri,
                                  material=mat)
        light = inp.light
        self.scene = pyrender.Scene(bg_color=inp.clear, ambient_light=light.rgb("ambient"))
        self.scene.add(pyrender.Mesh([prim]))
        cam = inp.camera
        near, far = cam.near_far()
        self.scene.add(pyrender.PerspectiveCamera(yfov=np.radians(cam.fovy), znear=near, zfar=far,
                                                  aspectRatio=inp.size[0] / inp.size[1]),
                       pose=np.linalg.inv(cam.view()))
        self.scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=3.0),
                       pose=_look_pose(light.unit_direction()))
        self.r = pyrender.OffscreenRenderer(*inp.size)
        self.flags = pyrender.RenderFlags.SKIP_CULL_FACES
        self.image = self.frame()

    def frame(self):
        color, _ = self.r.render(self.scene, flags=self.flags)
        return color

    def close(self):
        self.r.delete()


_KEEP: list = []


class PyVistaPeer:
    name = "pyvista"

    def __init__(self, inp):
        import pyvista as pv
        pos, nrm, uv, tri = _world_mesh(inp)
        faces = np.hstack([np.full((len(tri), 1), 3, np.int64), tri.astype(np.int64)]).ravel()
        mesh = pv.PolyData(pos.astype(np.float64), faces)
        mesh.point_data["Normals"] = nrm
        mesh.active_texture_coordinates = uv
        tex = pv.Texture(np.ascontiguousarray(_level0_rgb(inp)[::-1]))   # VTK's t=0: bottom row
        tex.repeat, tex.mipmap, tex.interpolate = True, True, True
        light = inp.light
        self.pl = pl = pv.Plotter(off_screen=True, window_size=list(inp.size))
        pl.set_background(inp.clear[:3])
        pl.add_mesh(mesh, texture=tex, smooth_shading=True, ambient=float(light.rgb("ambient")[0]),
                    diffuse=float(light.rgb("diffuse")[0]), specular=float(light.rgb("specular")[0]),
                    specular_power=float(light.shininess))
        pl.remove_all_lights()
        pl.add_light(pv.Light(position=tuple(light.unit_direction()), focal_point=(0, 0, 0),
                              light_type="scene light", positional=False))
        cam = inp.camera
        pl.camera.position, pl.camera.focal_point, pl.camera.up = tuple(cam.eye), (0, 0, 0), (0, 1, 0)
        pl.camera.view_angle = cam.fovy
        pl.camera.clipping_range = cam.near_far()
        pl.disable_anti_aliasing()
        pl.show(auto_close=False)
        self.image = self.frame()

    def frame(self):
        self.pl.render()
        return self.pl.screenshot(return_img=True)

    def close(self):
        # not pl.close(): VTK's finalize terminates the process's EGL display, under every
        # other GL user's context; the plotter stays alive until the process ends
        _KEEP.append(self.pl)


class Open3DPeer:
    name = "open3d"

    def __init__(self, inp):
        import open3d as o3d
        pos, nrm, uv, tri = _world_mesh(inp)
        m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(pos.astype(np.float64)),
                                      o3d.utility.Vector3iVector(tri.astype(np.int32)))
        m.vertex_normals = o3d.utility.Vector3dVector(nrm.astype(np.float64))
        m.triangle_uvs = o3d.utility.Vector2dVector(uv[tri.ravel()].astype(np.float64))
        self.r = r = o3d.visualization.rendering.OffscreenRenderer(*inp.size)
        mat = o3d.visualization.rendering.MaterialRecord()
        mat.shader = "defaultLit"
        mat.albedo_img = o3d.geometry.Image(_level0_rgb(inp))
        r.scene.add_geometry("torus", m, mat)
        r.scene.set_background(list(inp.clear))
        cam = inp.camera
        near, far = cam.near_far()
        r.setup_camera(cam.fovy, [0, 0, 0], list(cam.eye), [0, 1, 0])
        r.scene.camera.set_projection(cam.fovy, inp.size[0] / inp.size[1], near, far,
                                      o3d.visualization.rendering.Camera.FovType.Vertical)
        r.scene.scene.set_sun_light(list(-inp.light.unit_direction()), [1, 1, 1], 75000)
        r.scene.scene.enable_sun_light(True)
        self.image = self.frame()

    def frame(self):
        return np.asarray(self.r.render_to_image())


def make_peer(name: str, inp, gl_ctx=None):
    if name == "moderngl":
        from wgpu_tex.harness.gl_peer import ModernGLPeer
        return ModernGLPeer(inp, gl_ctx)
    return {"pyrender": PyrenderPeer, "pyvista": PyVistaPeer, "open3d": Open3DPeer}[name](inp)


def missing(name: str) -> str | None:
    """Why peer ``name`` cannot run here (None: its package imports)."""
    module = {"moderngl": "moderngl", "pyrender": "pyrender", "pyvista": "pyvista",
              "open3d": "open3d"}[name]
    if name == "pyrender":
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import importlib
    try:
        importlib.import_module(module)
    except Exception as e:      # ImportError, or a missing shared library (OSError)
        return f"{module} is not importable ({type(e).__name__}: {str(e).splitlines()[0][:120]})"
    return None


def versions(names) -> dict:
    from importlib import metadata
    out = {}
    for n in ("wgpu", *names, "vtk", "PyOpenGL"):
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            pass
    return out


# ----------------------------------------------------------------------------- per frame
@dataclass
class Settings:
    techniques: tuple = ("torus", "carve", "mirror")
    size: int = 1024
    msaa: tuple = (1, 4)
    peers: tuple = PEERS
    rounds: int = 12
    warmup: int = 2
    cold_runs: int = 2           # one-shot runs per peer per kind (cold, warm)
    cold_start: bool = True
    model: str | None = None     # carve/mirror mesh (default: the bench's, the bunny)
    sheet_px: int = 256          # each frame's side in the contact sheet
    extra: dict = field(default_factory=dict)


def _scene_for(technique: str, size: int, msaa: int, model):
    """(SceneObject, Scene) of a case: the torus as a 128x256 grid (65,536 triangles),
    carve and mirror on ``model`` (the built-in one when None)."""
    from wgpu_tex import techniques
    from wgpu_tex.api import make_object, make_scene
    if techniques.get(technique).compute is not None:   # the generated grid
        obj = make_object(technique, segments=(128, 256))
    elif model is not None:
        from wgpu_tex.io import load_mesh
        obj = make_object(technique, load_mesh(model))
    else:
        obj = make_object(technique)
    return obj, make_scene([obj], size=size, msaa=msaa)


class OursContender:
    name = "wgpu_tex"

    def __init__(self, renderer, scene):
        self.renderer, self.scene = renderer, scene
        self.image = renderer.render(scene)

    def frame(self):
        self.image = self.renderer.render(self.scene)
        return self.image


def frame_difference(a: np.ndarray, b: np.ndarray) -> dict:
    """Per-channel RGB differences in levels of 255: mean, 99th percentile, max, and the
    fraction of pixels differing by more than 8 levels in any channel."""
    d = np.abs(a[..., :3].astype(np.int16) - b[..., :3].astype(np.int16))
    return {"mean": round(float(d.mean()), 3), "p99": float(np.percentile(d, 99)),
            "max": int(d.max()), "over8": round(float((d.max(-1) > 8).mean()), 5)}


def run_case(renderer, technique: str, size: int, msaa: int, st: Settings, skipped: dict,
             gl_ctx=None, log=print) -> dict:
    """One scene: ours and every available peer interleaved for ``st.rounds`` rounds."""
    from wgpu_tex import techniques
    from wgpu_tex.harness.gl_peer import scene_inputs
    generated = techniques.get(technique).compute is not None   # TORUS_ONLY peers draw it
    obj, scene = _scene_for(technique, size, msaa, st.model)
    ours = OursContender(renderer, scene)
    inp = scene_inputs(scene)
    contenders = {"wgpu_tex": ours}
    for name in sorted(st.peers, key=SETUP_ORDER.index):
        if name in skipped or (not generated and name in TORUS_ONLY):
            continue
        try:
            contenders[name] = make_peer(name, inp, gl_ctx)
        except Exception as e:
            skipped[name] = f"failed to start: {type(e).__name__}: {str(e).splitlines()[0][:160]}"
            log(f"peers: skipping {name}: {skipped[name]}")
    times = {k: [] for k in contenders}
    names = list(contenders)
    for rnd in range(st.warmup + st.rounds):
        # the order rotates every round: whoever runs first after another contender pays
        # for its leftovers (measured: 4-7 % in wall time with identical contenders)
        for name in names[rnd % len(names):] + names[:rnd % len(names)]:
            c = contenders[name]
            t0 = time.perf_counter()
            c.image = c.frame()
            if rnd >= st.warmup:
                times[name].append((time.perf_counter() - t0) * 1e3)
    ours_ms = times["wgpu_tex"]
    case = {"technique": technique, "size": size, "msaa": msaa,
            "triangles": int(inp.arrays["index"].shape[0]), "rounds": st.rounds, "results": {}}
    for name, t in times.items():
        res = {"median_ms": float(np.median(t)), "p10_ms": float(np.percentile(t, 10)),
               "p90_ms": float(np.percentile(t, 90))}
        if name != "wgpu_tex":
            res["vs_ours"] = float(np.median([p / o for p, o in zip(t, ours_ms)]))
            res["difference"] = frame_difference(contenders[name].image, ours.image)
        case["results"][name] = res
    case["images"] = {k: np.asarray(c.image)[..., :3] for k, c in contenders.items()}
    for c in reversed(list(contenders.values())):
        if hasattr(c, "close"):
            c.close()
    return case


# ----------------------------------------------------------------------------- cold start
def _oneshot_cmd(peer: str, technique: str, size: int, msaa: int, png: Path) -> list:
    py = sys.executable
    if peer == "wgpu_tex":
        return [py, "-m", "wgpu_tex", "render", technique, "--size", str(size), "--msaa",
                str(msaa), "-o", str(png)]
    return [py, "-m", "wgpu_tex.harness.peers", "--one-shot", peer, "--technique", technique,
            "--size", str(size), "--msaa", str(msaa), "--png", str(png)]


def _vm_hwm_mb(pid: int) -> float | None:
    """The peak resident memory (VmHWM) of live process ``pid``, MB; None once it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def timed_subprocess(cmd, env) -> tuple[float, float | None]:
    """(wall seconds, peak resident MB) of ``cmd`` run to completion; raises RuntimeError
    with its stderr's last line if it fails. The peak is the child's VmHWM sampled every
    5 ms until it exits (``ru_maxrss`` of a child on Linux keeps the forking parent's
    high-water mark across exec, so it would report this process's size); psutil's peak
    where /proc is not there."""
    t0 = time.perf_counter()
    with tempfile.TemporaryFile() as err:
        p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=err)
        peak = None
        while p.poll() is None:
            hwm = _vm_hwm_mb(p.pid)
            if hwm is None and peak is None:
                try:
                    import psutil
                    hwm = psutil.Process(p.pid).memory_info().rss / 2**20
                except Exception:
                    hwm = None
            if hwm is not None:
                peak = max(peak or 0.0, hwm)
            time.sleep(0.005)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            err.seek(0)
            last = err.read().decode(errors="replace").strip().splitlines()[-1:] or ["(no output)"]
            raise RuntimeError(f"{' '.join(cmd[2:5])} exited {p.returncode}: {last[0][:200]}")
    return wall, peak


def cold_start(peers, technique: str, size: int, msaa: int, runs: int, log=print) -> dict:
    """Per contender: cold and warm one-shot seconds (medians of ``runs``, the contenders
    alternating) and the peak RSS of the warm runs."""
    out = {}
    repo = str(Path(__file__).resolve().parents[2])
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        base = dict(os.environ)
        base["PYTHONPATH"] = repo + (os.pathsep + base["PYTHONPATH"] if base.get("PYTHONPATH") else "")
        # bytecode as an installed package has it (pip compiles on install), for every
        # contender alike: written once into a private prefix, even where the shell
        # forbids writing it (PYTHONDONTWRITEBYTECODE)
        base.pop("PYTHONDONTWRITEBYTECODE", None)
        base["PYTHONPYCACHEPREFIX"] = str(tmp / "pycache")
        warm_env = {**base, "XDG_CACHE_HOME": str(tmp / "warm-cache")}
        names = ["wgpu_tex", *peers]
        rec = {n: {"cold_s": [], "warm_s": [], "peak_rss_mb": []} for n in names}
        for n in list(names):    # untimed: compiles each contender's bytecode into the prefix
            try:
                timed_subprocess(_oneshot_cmd(n, technique, size, msaa, tmp / f"{n}.png"),
                                 {**base, "XDG_CACHE_HOME": str(tmp / "prime")})
            except RuntimeError:
                pass             # reported by the timed runs below
        for i in range(runs):
            for n in list(names):
                png = tmp / f"{n}.png"
                try:
                    cold_env = {**base, "XDG_CACHE_HOME": str(tmp / f"cold-{n}-{i}")}
                    rec[n]["cold_s"].append(timed_subprocess(_oneshot_cmd(n, technique, size, msaa, png),
                                                             cold_env)[0])
                    if i == 0:    # fill the warm caches
                        timed_subprocess(_oneshot_cmd(n, technique, size, msaa, png), warm_env)
                    wall, peak = timed_subprocess(_oneshot_cmd(n, technique, size, msaa, png), warm_env)
                    rec[n]["warm_s"].append(wall)
                    rec[n]["peak_rss_mb"].append(peak)
                except RuntimeError as e:
                    log(f"peers: cold start of {n} failed: {e}")
                    out[n] = {"error": str(e)}
                    names.remove(n)
        for n in names:
            out[n] = {k: round(float(np.median([x for x in v if x is not None])), 3)
                      if any(x is not None for x in v) else None for k, v in rec[n].items()}
    return out


def one_shot(peer: str, technique: str, size: int, msaa: int, png) -> None:
    """Set up ``peer``, draw one frame of the case, write the PNG (the cold-start unit)."""
    from wgpu_tex.harness.gl_peer import scene_inputs
    from wgpu_tex.io import save_image
    _, scene = _scene_for(technique, size, msaa, None)
    img = make_peer(peer, scene_inputs(scene)).frame()
    save_image(png, np.ascontiguousarray(np.asarray(img)[..., :3]))


# ----------------------------------------------------------------------------- outputs
def contact_sheet(cases, path, px: int = 256) -> None:
    """One row per case, one column per contender (wgpu_tex first), each frame scaled to
    ``px`` and labelled; written atomically."""
    from PIL import Image, ImageDraw
    from wgpu_tex.io.atomic import atomic_path
    cols = ["wgpu_tex", *[p for p in PEERS if any(p in c["images"] for c in cases)]]
    label_h = 14
    sheet = Image.new("RGB", (px * len(cols), (px + label_h) * len(cases)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for r, c in enumerate(cases):
        y = r * (px + label_h)
        for k, name in enumerate(cols):
            img = c["images"].get(name)
            text = f"{name} {c['technique']} msaa {c['msaa']}"
            if img is None:
                text += ": not drawn"
            else:
                sheet.paste(Image.fromarray(np.ascontiguousarray(img, np.uint8)).resize(
                    (px, px), Image.Resampling.BOX), (k * px, y + label_h))
                if name != "wgpu_tex":
                    text += f" (d {c['results'][name]['difference']['mean']:.1f})"
            draw.text((k * px + 3, y + 1), text, fill=(0, 0, 0))
    with atomic_path(path) as tmp:
        sheet.save(tmp, format="PNG")


def markdown(result: dict) -> str:
    rows = ["| technique | msaa | wgpu_tex ms | " + " | ".join(f"{p} / wgpu_tex" for p in result["peers_run"])
            + " |", "|" + "---|" * (3 + len(result["peers_run"]))]
    for c in result["cases"]:
        cells = [f"{c['results'][p]['vs_ours']:.2f}" if p in c["results"] else "-"
                 for p in result["peers_run"]]
        rows.append(f"| {c['technique']} | {c['msaa']} | {c['results']['wgpu_tex']['median_ms']:.1f} | "
                    + " | ".join(cells) + " |")
    starts = result.get("cold_start") or []
    if starts:
        cs = starts[0]
        rows += ["", f"cold start at {cs['size']} px, msaa {cs['msaa']}, seconds to PNG, medians; "
                 "peak RSS of the warm run:", "",
                 "| technique | contender | cold s | warm s | peak RSS MB |", "|---|---|---|---|---|"]
    for cs in starts:
        for n, r in cs["results"].items():
            if "error" in r:
                rows.append(f"| {cs['technique']} | {n} | failed | | |")
            else:
                peak = "-" if r["peak_rss_mb"] is None else f"{r['peak_rss_mb']:.0f}"
                rows.append(f"| {cs['technique']} | {n} | {r['cold_s']:.2f} | {r['warm_s']:.2f} | {peak} |")
    return "\n".join(rows)


def run(st: Settings, log=print) -> dict:
    from wgpu_tex.harness.common import default_model, meta
    from wgpu_tex.gpu.device import get_gpu
    from wgpu_tex.gpu.renderer import Renderer
    if st.model is None:
        st.model = default_model()
    gpu = get_gpu()
    renderer = Renderer(gpu)
    skipped = {}
    for name in st.peers:
        why = missing(name)
        if why:
            skipped[name] = why
            log(f"peers: skipping {name}: {why}")
    # a moderngl context per case: one made before another library's EGL set-up (VTK's,
    # pyrender's) cannot create programs afterwards
    gl_ctx = None
    gl = {}
    if "moderngl" not in skipped:
        from wgpu_tex.harness.gl_peer import create_context
        info = create_context().info
        gl = {"gl_renderer": info.get("GL_RENDERER"), "gl_version": info.get("GL_VERSION")}
    result = {"meta": {**meta(gpu), **gl, "versions": versions(st.peers)}, "notes": NOTES,
              "settings": {k: v for k, v in vars(st).items()}, "cases": []}
    for tech in st.techniques:
        for msaa in st.msaa:
            case = run_case(renderer, tech, st.size, msaa, st, skipped, gl_ctx, log)
            result["cases"].append(case)
            log(f"{tech:<6} msaa {msaa}: wgpu_tex {case['results']['wgpu_tex']['median_ms']:.1f} ms; " +
                "; ".join(f"{n} {r['vs_ours']:.2f}x (d {r['difference']['mean']:.1f})"
                          for n, r in case["results"].items() if n != "wgpu_tex"))
    result["skipped"] = skipped
    result["peers_run"] = [p for p in PEERS if any(p in c["results"] for c in result["cases"])]
    if st.cold_start:     # per technique, against the peers that drew it
        result["cold_start"] = []
        for tech in st.techniques:
            drew = {n for c in result["cases"] if c["technique"] == tech for n in c["results"]}
            cold_peers = [p for p in result["peers_run"] if p in drew]
            result["cold_start"].append({
                "technique": tech, "size": st.size, "msaa": st.msaa[0], "runs": st.cold_runs,
                "results": cold_start(cold_peers, tech, st.size, st.msaa[0], st.cold_runs, log)})
    return result


def cmd_peers(args, json_path=None, sheet_path=None, md_path=None):
    """``wgpu-tex bench --peers``: the table, the JSON, the contact sheet."""
    from wgpu_tex.io.atomic import write_text
    kw = {}
    if getattr(args, "techniques", None):
        kw["techniques"] = tuple(args.techniques)
    if getattr(args, "sizes", None):
        kw["size"] = int(args.sizes[0])
    if getattr(args, "frames", None):
        kw["rounds"] = int(args.frames)
    if getattr(args, "msaa", None):
        kw["msaa"] = (int(args.msaa),)
    if getattr(args, "model", None):
        kw["model"] = args.model
    if getattr(args, "peer_names", None):
        kw["peers"] = tuple(args.peer_names)
    if getattr(args, "quick", False):
        kw.setdefault("rounds", 3)
        kw.update(warmup=1, cold_runs=1)
    if getattr(args, "cold_runs", None):
        kw["cold_runs"] = int(args.cold_runs)
    if getattr(args, "no_cold_start", False):
        kw["cold_start"] = False
    st = Settings(**kw)
    result = run(st)
    print(markdown(result))
    images = result["cases"]
    json_path = json_path or getattr(args, "json", None)
    sheet_path = sheet_path or getattr(args, "plot", None)
    md_path = md_path or getattr(args, "markdown", None)
    if sheet_path:
        contact_sheet(images, sheet_path, st.sheet_px)
        print(f"wrote {sheet_path}")
    for c in result["cases"]:
        del c["images"]
    if json_path:
        write_text(json_path, json.dumps(result, indent=1, default=str))
        print(f"wrote {json_path}")
    if md_path:
        write_text(md_path, markdown(result) + "\n")
        print(f"wrote {md_path}")
    return result


def main(argv=None) -> int:
    import argparse
    p = argparse.ArgumentParser(description="one peer, one frame, one PNG (the cold-start unit)")
    p.add_argument("--one-shot", required=True, choices=PEERS)
    p.add_argument("--technique", choices=("carve", "mirror", "torus"), default="torus")
    p.add_argument("--size", type=int, default=1024)
    p.add_argument("--msaa", type=int, choices=(1, 4), default=1)
    p.add_argument("--png", required=True)
    a = p.parse_args(argv)
    one_shot(a.one_shot, a.technique, a.size, a.msaa, a.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
