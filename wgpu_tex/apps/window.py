"""The desktop viewer: ``wgpu-tex view`` and ``wgpu-tex course``.

A rendercanvas window (glfw by default, Qt on request; a notebook widget through the
jupyter backend, from ``wgpu_tex.view``) on the GPU ``device.get_gpu()``
selects, drawn by the same :class:`Renderer` as offscreen renders: the canvas texture is
the resolve (or colour) target, the MSAA colour and depth textures are ours, sized to the
canvas and remade on resize. Keys and pointer events go to :mod:`viewer_state`, which owns
the key map and the trackball; this module only wires events, draws and saves screenshots
(F12, into ``$WGPU_TEX_SCREENSHOT_DIR`` or the current folder). Window libraries are
imported inside functions only, so headless use never loads them.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from wgpu_tex.errors import BadInputError, GPUError
from wgpu_tex.gpu import surface
from wgpu_tex.gpu.surface import SURFACE_FORMATS  # noqa: F401 (re-exported for the tests)

SCREENSHOT_ENV = "WGPU_TEX_SCREENSHOT_DIR"
# Non-sRGB first: values written are the values shown, as in the offscreen PNGs.
QT_LIBS = ("PySide6", "PyQt6", "PySide2", "PyQt5")


def course_files() -> dict:
    """{course file name: what replaces it when missing}, from the techniques' declared
    course files (``Technique.course_files``: role "model" or "texture")."""
    from wgpu_tex import techniques
    out: dict = {}
    for tech in techniques.registry().values():
        for role, name in tech.course_files.items():
            what = (f"{tech.name}'s built-in model ({tech.default_model})" if role == "model"
                    else f"{tech.name}'s built-in texture ({tech.texture.default})")
            out.setdefault(name, []).append(what)
    return {name: " and ".join(whats) for name, whats in out.items()}


def _own_texture(obj):
    """Give ``obj`` a texture of its own (sharing the default's data) so the viewer's wrap
    and filter keys never change the process-wide default."""
    from wgpu_tex import techniques
    from wgpu_tex.techniques import default_texture
    if obj.texture is None:
        base = default_texture(techniques.get(obj.technique).texture.default)
        obj.texture = base.copy()
    return obj


def _canvas_classes(backend: str):
    if backend == "qt":
        import importlib
        for lib in QT_LIBS:  # rendercanvas.qt uses whichever Qt binding is imported first
            try:
                importlib.import_module(lib)
                break
            except ImportError:
                continue
        else:
            raise BadInputError(f"the Qt backend needs one of {', '.join(QT_LIBS)}: "
                                "pip install pyside6, or use --backend glfw")
        from rendercanvas.qt import RenderCanvas, loop
        return RenderCanvas, loop
    if backend == "jupyter":   # a notebook widget (wgpu_tex.view): drawn to a bitmap, no display
        try:
            from rendercanvas.jupyter import RenderCanvas, loop
        except ImportError as exc:
            raise BadInputError(f"the jupyter backend needs jupyter_rfb ({exc}): "
                                "pip install 'wgpu-tex[notebook]'") from None
        return RenderCanvas, loop
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise BadInputError("no display (DISPLAY and WAYLAND_DISPLAY are unset); the viewer needs "
                            "a desktop, or Xvfb. Headless: use `wgpu-tex render` or `turntable`")
    try:
        from rendercanvas.glfw import RenderCanvas, loop
    except ImportError as exc:
        raise BadInputError(f"the window needs glfw ({exc}): pip install glfw") from None
    return RenderCanvas, loop


class Viewer:
    """One window showing one technique at a time (objects are made on first use)."""

    def __init__(self, scene, factories: dict, state, renderer=None, backend="glfw", out=print,
                 explain=False, max_fps=60.0, vsync=True):
        from wgpu_tex.gpu.renderer import Renderer
        self.scene = scene
        self.factories = factories
        self.objects: dict = {}     # technique -> its (first) object
        self.parts: dict = {}       # technique -> every object drawn (a model's parts)
        self.state = state
        self.renderer = renderer or Renderer()
        self.backend = backend
        self.out = out
        self.format = None
        self.screenshot_pending = 0
        self.screenshots = 0
        self.frame_ms = None
        self.frame_start = None
        self.last_time = time.perf_counter()
        self.error: BaseException | None = None
        self.canvas = None
        self.explain = explain
        self.explained: set = set()
        self.noted: set = set()      # objects whose open-mesh cut was warned about
        self.max_fps, self.vsync = max_fps, vsync   # bench/window_fps.py lifts both

    def object(self, technique: str):
        if technique not in self.objects:
            made = self.factories[technique]()
            parts = [_own_texture(o) for o in (made if isinstance(made, list) else [made])]
            self.parts[technique], self.objects[technique] = parts, parts[0]
        return self.objects[technique]

    # -- setup --------------------------------------------------------------------
    def open(self):
        RenderCanvas, loop = _canvas_classes(self.backend)
        w, h = self.scene.size
        try:
            self.canvas = RenderCanvas(size=(w, h), title=self.title(), max_fps=self.max_fps,
                                       vsync=self.vsync)
        except Exception as exc:
            raise GPUError(f"could not open a {self.backend} window: {exc}") from None
        self.context = self.canvas.get_wgpu_context()
        self.format = self._configure()
        c = self.canvas
        c.add_event_handler(self.on_key, "key_down")
        c.add_event_handler(self.on_pointer, "pointer_down", "pointer_move", "pointer_up")
        c.add_event_handler(self.on_wheel, "wheel")
        c.add_event_handler(lambda ev: c.request_draw(), "resize")
        c.request_draw(self.draw)
        return loop

    def _configure(self) -> str:
        self.surface = surface.configure(self.context, self.renderer.gpu)
        self.can_screenshot = self.surface.can_read
        return self.surface.draw_format

    # -- events ---------------------------------------------------------------------
    def on_key(self, ev):
        what = self.state.handle_key(ev.get("key", ""), ev.get("modifiers", ()))
        if what is None:
            return
        if what == "quit":
            self.canvas.close()
            return
        if what == "help":
            self.out(self.key_map())
            return
        if what == "screenshot":
            if not self.can_screenshot:
                self.out("screenshot: this window surface cannot be read back")
                return
            self.screenshot_pending += 1
        else:
            if what == "running":
                self.last_time = time.perf_counter()
            self.out(self.state.describe(what))
            if what == "cut":
                self.note_open_mesh()
        self.canvas.request_draw()

    def note_open_mesh(self):
        """Once per model: the technique's warnings about cutting it (an open mesh's cut
        cannot be capped correctly), from its ``check_mesh``."""
        import warnings
        from wgpu_tex import techniques
        tech = techniques.get(self.state.technique)
        obj = self.object(tech.name)
        if not (self.state.cut_on and tech.accepts("cuts") and tech.check_mesh
                and obj.mesh is not None and id(obj) not in self.noted):
            return
        self.noted.add(id(obj))
        cuts = self.state.cuts or [(1.0, 0.0, 0.0, 0.0)]
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            tech.check_mesh({**obj.params, "cuts": tuple(cuts)}, obj.mesh)
        for w in caught:
            self.out(f"warning: {w.message}")

    def on_pointer(self, ev):
        t, x, y = ev["event_type"], ev.get("x", 0.0), ev.get("y", 0.0)
        if t == "pointer_down" and ev.get("button") == 1:
            self.state.begin_drag(x, y, self.canvas.get_logical_size())
        elif t == "pointer_move" and self.state.drag is not None:
            self.state.drag_to(x, y)
            self.canvas.request_draw()
        elif t == "pointer_up" and self.state.drag is not None:
            self.state.end_drag(x, y)
            self.canvas.request_draw()

    def on_wheel(self, ev):
        self.state.wheel(ev.get("dy", 0.0))
        self.canvas.request_draw()

    # -- a frame ------------------------------------------------------------------------
    def title(self) -> str:
        ms = "-" if self.frame_ms is None else f"{self.frame_ms:.1f} ms"
        return f"wgpu-tex: {self.state.technique} | {ms} | {self.renderer.gpu.name}"

    def key_map(self) -> str:
        from wgpu_tex.apps.viewer_state import key_help
        return "wgpu-tex viewer keys:\n" + key_help()

    def draw(self):
        if self.error is not None:
            return
        try:
            self._draw()
        except Exception as exc:  # report once, then close: never a draw-error storm
            self.error = exc
            self.canvas.close()

    def _draw(self):
        t0 = time.perf_counter()
        self.state.advance(min(t0 - self.last_time, 0.1))
        self.last_time = t0
        w, h = self.canvas.get_physical_size()
        scene = self.scene
        scene.size = (w, h)
        obj = self.object(self.state.technique)
        self.state.apply(scene, obj, self.parts[self.state.technique])
        tex, view = self.surface.current_view()
        r = self.renderer
        plan = r.render_to(scene, view, self.format)
        # Frame time: the interval between frames while animating (what the user sees),
        # otherwise this draw's encode + submit time.
        if self.state.running and self.frame_start is not None and t0 - self.frame_start < 1.0:
            ms = (t0 - self.frame_start) * 1000.0
        else:
            ms = (time.perf_counter() - t0) * 1000.0
        self.frame_start = t0
        self.frame_ms = ms if self.frame_ms is None else 0.8 * self.frame_ms + 0.2 * ms
        r.counters["window_frames"] += 1
        if self.explain and self.state.technique not in self.explained:
            self.explained.add(self.state.technique)
            self.out(plan.explain())
        while self.screenshot_pending:
            self.screenshot_pending -= 1
            self.save_screenshot(tex, w, h)
        self.canvas.set_title(self.title())
        if self.state.running:
            self.canvas.request_draw()

    def read_frame(self, tex, w, h) -> np.ndarray:
        """The canvas texture as uint8 RGBA (H, W, 4), row 0 = top."""
        return surface.read_texture(self.renderer.device, tex, w, h, self.format)

    def save_screenshot(self, tex, w, h):
        from wgpu_tex.io import save_image
        folder = Path(os.environ.get(SCREENSHOT_ENV) or ".")
        self.screenshots += 1
        path = folder / f"wgpu-tex-{self.screenshots:04d}.png"
        save_image(path, self.read_frame(tex, w, h))  # atomic: never seen half written
        self.out(f"screenshot: {path} ({w}x{h}, {self.state.technique})")

    def run(self) -> None:
        loop = self.open()
        self.out(f"wgpu-tex viewer on {self.renderer.gpu.summary()}; press ? for the keys")
        loop.run()
        if self.backend == "glfw":
            from rendercanvas.glfw import poll_glfw_briefly
            poll_glfw_briefly()
        if self.error is not None:
            if isinstance(self.error, (BadInputError, GPUError)):
                raise self.error
            raise GPUError(f"drawing failed: {type(self.error).__name__}: {self.error}")


# -- commands ---------------------------------------------------------------------------
def _printer(text: str):
    print(text, flush=True)


def _state_for(args, technique: str):
    from wgpu_tex.scene.camera import rotation_matrix
    from wgpu_tex.apps.viewer_state import ViewerState
    from wgpu_tex.techniques.carve import unit_plane
    return ViewerState(technique=technique, rotation=rotation_matrix(*args.rotate), zoom=args.zoom,
                       speed=args.speed, running=args.run,
                       lookup=getattr(args, "lookup", None) or "reflect", light=not args.no_light,
                       projection=args.projection, cut_on=bool(getattr(args, "cut", None)),
                       cuts=[unit_plane(c) for c in getattr(args, "cut", None) or ()])


def _view_scene(args):
    from wgpu_tex.apps.options import scene_from_args
    return scene_from_args(args, [])


def viewer_for(args, renderer=None) -> "Viewer":
    """The viewer ``wgpu-tex view`` opens for ``args`` (not yet shown): every registered
    technique made on first use from the same options."""
    from wgpu_tex.apps.options import objects_from_args, technique_names
    factories = {t: (lambda t=t: objects_from_args(args, t, model_if_drawn=True))
                 for t in technique_names()}
    return Viewer(_view_scene(args), factories, _state_for(args, args.technique),
                  renderer=renderer, backend=args.backend, out=_printer, explain=args.explain)


def cmd_view(args):
    viewer_for(args).run()


def _course_techniques() -> list:
    from wgpu_tex import techniques
    return [t.name for t in techniques.registry().values() if t.course_files]


def course_inputs(folder, out=_printer) -> dict:
    """Paths of the course files present in ``folder`` (None for each missing one, with a
    line saying what replaces it)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise BadInputError(f"course folder {folder} does not exist")
    found = {}
    for name, fallback in course_files().items():
        path = folder / name
        if path.is_file():
            found[name] = str(path)
            out(f"course: {name}: {path}")
        else:
            found[name] = None
            out(f"course: {name} not found in {folder}; using {fallback}")
    return found


def cmd_course(args):
    from wgpu_tex import techniques
    from wgpu_tex.api import make_object
    files = course_inputs(args.folder)
    rot = tuple(args.rotate)

    def factory(tech):
        given = {role: files.get(name) for role, name in tech.course_files.items()}
        return lambda: make_object(tech.name, given.get("model"), given.get("texture"), rotate=rot)
    factories = {t.name: factory(t) for t in techniques.registry().values() if t.course_files}
    Viewer(_view_scene(args), factories, _state_for(args, args.technique),
           backend=args.backend, out=_printer, explain=args.explain).run()


def _viewer_options(p):
    g = p.add_argument_group("viewer options")
    g.add_argument("--backend", choices=("glfw", "qt"), default="glfw",
                   help="window library (default glfw; qt needs PySide6 or PyQt6)")
    g.add_argument("--speed", type=float, default=45.0, help="animation speed, degrees per second (default 45)")
    g.add_argument("--run", action="store_true", help="start animating (default: stationary)")


def add_commands(sub, add_common, add_technique_options):
    from wgpu_tex.apps.options import technique_names
    from wgpu_tex.apps.viewer_state import key_help
    from wgpu_tex import techniques
    TECHNIQUES = technique_names()
    first = techniques.default_name()
    keys = "keys:\n" + key_help()
    v = sub.add_parser("view", help="open a window with a trackball and the technique menu",
                       description="Show a technique in a window. Drag to rotate, wheel to zoom.",
                       epilog=keys, formatter_class=argparse.RawDescriptionHelpFormatter)
    v.add_argument("technique", nargs="?", choices=TECHNIQUES, default=first,
                   help=f"technique shown first (default {first})")
    _viewer_options(v)
    add_technique_options(v)
    add_common(v)
    from wgpu_tex.apps.options import add_camera_light
    add_camera_light(v)         # the starting camera and light, as render takes them
    v.set_defaults(func=cmd_view)

    c = sub.add_parser("course", help="the course's program: input.t, envmap.ppm, tilable.ppm, "
                                      "marble.rgb from a folder, in the viewer",
                       description="Read input.t, envmap.ppm, tilable.ppm and marble.rgb from FOLDER "
                                   "(built-in resources replace missing ones) and open the viewer.",
                       epilog=keys, formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument("folder", nargs="?", default=".", help="folder with the course files (default . , the current folder)")
    c.add_argument("--technique", choices=[t for t in TECHNIQUES if t in _course_techniques()],
                   default=first,
                   help=f"technique shown first (default {first})")
    _viewer_options(c)
    add_common(c)
    c.set_defaults(func=cmd_course)
