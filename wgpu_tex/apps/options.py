"""The command-line options shared by the subcommands (scene, technique, output), and
the scene they describe. Imported by ``cli`` and by each subcommand module, so that no
subcommand module imports ``cli``."""
from __future__ import annotations

import argparse
import contextlib
import os
import re
import sys
import threading
import time
import warnings

from wgpu_tex import techniques
from wgpu_tex.errors import BadInputError
from wgpu_tex.io.images import IMAGE_SUFFIXES   # the suffixes save_image writes
from wgpu_tex.scene.objects import FITS
from wgpu_tex.parsing import (MAX_ANGLE, angles, colour, fov_degrees, in_range,  # noqa: F401
                              numbers, pair, positive_int, seed_arg, size_arg, triple,
                              zoom_factor)


def grey_or_rgb(text: str):
    """A light term: one number (grey) or R,G,B."""
    parts = text.split(",")
    if len(parts) not in (1, 3):
        raise argparse.ArgumentTypeError(f"expected a number or R,G,B, got {text!r}")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers, got {text!r}") from None
    return values[0] if len(values) == 1 else values


def add_camera_light_outputs(p: argparse.ArgumentParser):
    """Camera, light and extra-output options (render, scene, batch)."""
    add_camera_light(p)
    add_outputs(p)


def add_camera_light(p: argparse.ArgumentParser):
    """Camera and light options (render, scene, batch, and turntable and view, which write
    or show no extra outputs)."""
    g = p.add_argument_group("camera (default: the course's, on +z, framing the scene)")
    g.add_argument("--view", type=pair, default=None, metavar="AZ,EL",
                   help="orbit the camera: azimuth (from +z toward +x) and elevation, degrees, "
                        "about the scene's centre")
    g.add_argument("--distance", type=in_range(0.0, 1e300), default=None,
                   help="eye distance from the centre, with or without --view (default: fit)")
    g.add_argument("--look-at", type=triple, nargs=3, default=None,
                   metavar=("EX,EY,EZ", "TX,TY,TZ", "UX,UY,UZ"),
                   help="full control: the eye, the target and the up vector (world)")
    fit = g.add_mutually_exclusive_group()
    fit.add_argument("--fit", nargs="?", const="sphere", default=None, choices=FITS,
                     help="how the camera frames the objects: sphere, their bounding spheres "
                          "(the default; the same whatever the rotation), or box, their "
                          "rotated bounding boxes projected, tightly (an elongated model "
                          "fills the frame, 5%% margin on its tighter side)")
    fit.add_argument("--radius", type=in_range(0.0, 1e300), default=None,
                     help="frame a sphere of this radius about the centre instead")
    g = p.add_argument_group("light (carve, torus; in the camera's frame)")
    g.add_argument("--light-dir", type=triple, default=None, metavar="X,Y,Z",
                   help="direction toward the light (default 0.3,1,0.6: above the scene)")
    g.add_argument("--ambient", type=grey_or_rgb, default=None, metavar="V|R,G,B",
                   help="ambient term (default 0.25)")
    g.add_argument("--diffuse", type=grey_or_rgb, default=None, metavar="V|R,G,B",
                   help="diffuse term (default 0.65)")
    g.add_argument("--specular", type=grey_or_rgb, default=None, metavar="V|R,G,B",
                   help="specular term (default 0.35)")
    g.add_argument("--shininess", type=in_range(0.0, 1e30, open_lo=False), default=None,
                   help="specular exponent, >= 0 (default 32)")


def add_outputs(p: argparse.ArgumentParser):
    """The extra outputs (render, scene, batch)."""
    g = p.add_argument_group("outputs besides the image (each made only when asked for)")
    g.add_argument("--transparent", action="store_true",
                   help="alpha 0 where nothing is drawn, coverage on the edges (straight alpha)")
    g.add_argument("--depth", metavar="FILE", default=None,
                   help="linear eye-space depth: .npy (float32, inf where empty) or a 16-bit "
                        ".png with FILE.json giving near/far")
    g.add_argument("--normals", metavar="FILE", default=None,
                   help="camera-space unit normals: .npy (float32) or an 8-bit .png")
    g.add_argument("--coverage", metavar="FILE", default=None,
                   help="per-pixel coverage in [0, 1]: .npy (float32) or an 8-bit .png")
    g.add_argument("--ids", metavar="FILE", default=None,
                   help="which object each pixel shows: 0 background, i+1 for the scene's "
                        "object i (a model's parts, a scene's objects): a 16-bit .png or "
                        ".npy (uint16)")
    g.add_argument("--float", metavar="FILE.npy", default=None, dest="float_image",
                   help="the unclamped float32 image (rendered with msaa 1)")
    g.add_argument("--camera", metavar="FILE.json", default=None,
                   help="the image's camera: width, height, K (pixels; ortho: ortho_scale), "
                        "near/far, world_to_camera (OpenCV) and camera_to_world_gl (OpenGL) "
                        "in the model file's own frame, model_to_world")


def camera_from_args(args):
    from wgpu_tex.scene import CameraSpec
    view, look, dist, radius = (getattr(args, k, None) for k in ("view", "look_at", "distance", "radius"))
    if view is None and look is None and dist is None and radius is None:
        return None
    return CameraSpec(view=view, look_at=tuple(look) if look else None, distance=dist,
                      radius=radius)


def light_from_args(args):
    from wgpu_tex.scene import Light
    if getattr(args, "no_light", False):
        return Light(enabled=False)
    given = {field: getattr(args, flag, None) for field, flag in (
        ("direction", "light_dir"), ("ambient", "ambient"), ("diffuse", "diffuse"),
        ("specular", "specular"), ("shininess", "shininess"))}
    try:
        return Light(**{k: v for k, v in given.items() if v is not None})
    except BadInputError as exc:   # name the flag, not the field
        flag = next((f for k, f in (("direction", "--light-dir"), ("ambient", "--ambient"),
                                    ("diffuse", "--diffuse"), ("specular", "--specular"),
                                    ("shininess", "--shininess")) if k in str(exc)), None)
        raise BadInputError(f"{flag}: {exc}" if flag else str(exc)) from None


def up_arg(text: str) -> str:
    """--up: an axis (x, +x, -x, ...) as "+x"/"-x", or "auto"."""
    from wgpu_tex.scene.orient import axis_name
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return axis_name(text)
    except BadInputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def front_arg(text: str) -> str:
    """--front: an axis (x, +x, -x, ...) as "+x"/"-x"."""
    from wgpu_tex.scene.orient import axis_name
    try:
        return axis_name(text, "front")
    except BadInputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


#: a value argparse must not take for an option: a negative number or a comma list of
#: numbers starting with one (-90,0,0; -1,1,1; -30,10; -1e-3), or a negative axis (-z)
_NUMBER = r"(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
NEGATIVE_VALUE = re.compile(rf"^-{_NUMBER}(?:,\s*[-+]?{_NUMBER})*$|^-[xyzXYZ]$")


def allow_negative_values(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Let ``parser`` and all its subparsers take values like ``-90,0,0`` or ``-z``
    without ``=`` (``--rotate -90,0,0``): argparse's own rule knows only single negative
    numbers, and reads ``-90,0,0`` as an unknown option. None of our options looks like
    one of these values, so nothing becomes ambiguous. Returns ``parser``."""
    stack, seen = [parser], set()
    while stack:
        p = stack.pop()
        if id(p) in seen:
            continue
        seen.add(id(p))
        p._negative_number_matcher = NEGATIVE_VALUE
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                stack.extend(action.choices.values())
    return parser


def add_common(p: argparse.ArgumentParser, size=(512, 512)):
    """The scene options every rendering command takes (``size``: its default size)."""
    g = p.add_argument_group("scene options (all techniques)")
    w, h = size
    g.add_argument("--size", type=size_arg, default=tuple(size), metavar="W[xH]",
                   help=f"output size in pixels (default {w if w == h else f'{w}x{h}'})")
    g.add_argument("--rotate", type=angles, default=(0.0, 0.0, 0.0), metavar="RX,RY,RZ",
                   help="model rotation in degrees, about x, then y, then z (default 0,0,0)")
    g.add_argument("--up", type=up_arg, default=None, metavar="AXIS",
                   help="the model's axis that points up: y (the default: glTF's and the "
                        "course's), z (most scanners), x, -x, -y, -z, or auto: the file "
                        "format's convention (glTF: y) or else the side the model rests on "
                        "(says which on stderr). Applied before --rotate; a z-up model's "
                        "-y then faces the camera")
    g.add_argument("--front", type=front_arg, default=None, metavar="AXIS",
                   help="the model's axis that faces the camera, perpendicular to --up "
                        "(default +z; -y with --up z, +y with --up -z)")
    g.add_argument("--projection", choices=("perspective", "ortho"), default="perspective",
                   help="camera projection (default perspective)")
    g.add_argument("--fov", type=fov_degrees, default=40.0, help="vertical field of view in degrees (perspective; default 40)")
    g.add_argument("--zoom", type=zoom_factor, default=1.0, help="zoom factor, >1 is closer (default 1)")
    g.add_argument("--wrap", choices=("clamp", "repeat", "mirror", "border"), default=None,
                   help="texture wrap mode (default: clamp for carve and mirror, repeat for torus)")
    g.add_argument("--border-color", type=colour, default=None, metavar="R,G,B",
                   help="border colour for --wrap border, values in [0,1] (default 0,0,0)")
    g.add_argument("--filter", choices=("linear", "nearest"), default=None,
                   help="texture filter (default linear)")
    g.add_argument("--no-light", action="store_true", help="show the bare texture, no Phong lighting")
    g.add_argument("--background", type=colour, default=(0.1, 0.1, 0.12), metavar="R,G,B",
                   help="background colour, values in [0,1] (default 0.1,0.1,0.12)")
    g.add_argument("--msaa", type=int, choices=(1, 4), default=4, help="samples per pixel (default 4)")
    g.add_argument("--quality", choices=("fast", "selective", "selective4"), default="fast",
                   help="fast: one shading sample per pixel (default); selective: the "
                        "under-sampled pixels (outlines, creases, many triangles, fast-varying "
                        "shading) shaded again at 2x2 sub-pixel positions; selective4: at 4x4")
    g.add_argument("--explain", action="store_true", help="print the compiled render plan")


def technique_names() -> tuple[str, ...]:
    """The registered techniques (built-in, installed plugins, registered), in order."""
    return techniques.names()


def _who(users) -> str:
    return ", ".join(users)


def flag_table() -> dict:
    """Every technique flag: {flag: (argparse keywords, {technique: help})}, in the
    registry's order (texture slots' flags and options' flags alike)."""
    table: dict = {}
    for tech in techniques.registry().values():
        slot = tech.texture
        if slot.flag:
            kw = {"metavar": slot.metavar or "FILE", "dest": slot.dest}
            table.setdefault(slot.flag, (kw, {}))[1][tech.name] = slot.help or "texture file"
        for opt in tech.cli_options:
            if opt.cli_flag is None:
                continue
            kw = {k: v for k, v in (("type", opt.type), ("choices", opt.choices),
                                    ("nargs", opt.nargs), ("metavar", opt.metavar),
                                    ("action", opt.action)) if v is not None}
            kw["dest"] = opt.dest
            table.setdefault(opt.cli_flag, (kw, {}))[1][tech.name] = opt.help
    return table


def _joined_help(helps: dict) -> str:
    """'carve, torus: TEXT' when the techniques say the same, else each its own."""
    texts = list(dict.fromkeys(helps.values()))
    if len(texts) == 1:
        return f"{_who(helps)}: {texts[0]}"
    return "; ".join(f"{t}: {h}" for t, h in helps.items())


def add_technique_options(p: argparse.ArgumentParser):
    """--model and every technique's flags, read from the registry (a flag two techniques
    declare is added once, its help naming both)."""
    g = p.add_argument_group("technique options")
    defaults = ", ".join(f"{t.default_model} ({t.name})" for t in techniques.registry().values()
                         if t.compute is None and t.default_model)
    g.add_argument("--model", help="mesh file (.t, or any mesh format trimesh reads: .obj .ply "
                                   ".stl .off .glb .gltf ...; scenes flattened with their node "
                                   f"transforms); default: a built-in model, {defaults}")
    for flag, (kw, helps) in flag_table().items():
        g.add_argument(flag, default=None, help=_joined_help(helps), **kw)


def used_by() -> dict:
    """{option dest: the techniques that read it}: the options for another technique are
    warned about."""
    out: dict = {}
    for tech in techniques.registry().values():
        for opt in tech.cli_options:
            if opt.dest:
                out.setdefault(opt.dest, []).append(tech.name)
        users = out.setdefault(tech.texture.dest, [])     # its texture slot's flag
        if tech.name not in users:
            users.append(tech.name)
    return {k: tuple(v) for k, v in out.items()}


def technique_options(args, technique: str) -> dict:
    """The options of ``technique`` given on the command line, as make_object keywords."""
    tech = techniques.get(technique)
    return {o.name: getattr(args, o.dest) for o in tech.cli_options
            if o.dest and getattr(args, o.dest, None) is not None}


def texture_arg(args, technique: str):
    """The texture the command line gives ``technique`` (its slot's flag), or None."""
    return getattr(args, techniques.get(technique).texture.dest, None)


def warn_unused(args, technique) -> list[str]:
    """One warning line on stderr for each option given that has no effect for
    ``technique`` (or without the option it modifies); returns the lines."""
    notes = []
    for name, users in used_by().items():
        if getattr(args, name, None) is not None and technique not in users:
            flag = "--" + name.replace("_", "-")
            notes.append(f"{flag} has no effect with {technique} (only {', '.join(users)})")
    tech = techniques.get(technique)
    if tech.option_notes:
        notes += tech.option_notes(technique_options(args, technique), texture_arg(args, technique))
    if getattr(args, "border_color", None) is not None and getattr(args, "wrap", None) != "border":
        notes.append("--border-color has no effect without --wrap border")
    for note in notes:
        print(f"wgpu-tex: warning: {note}", file=sys.stderr)
    return notes


def objects_from_args(args, technique, model_if_drawn: bool = False) -> list:
    """The scene objects the command line describes for ``technique`` (several for a
    model whose parts are drawn apart), its warnings printed as the CLI's lines.
    ``model_if_drawn``: a technique that makes its own geometry is given no model (the
    viewer's other techniques) instead of refusing it."""
    from wgpu_tex.api import make_objects
    warn_unused(args, technique)
    model = args.model
    if model_if_drawn and techniques.get(technique).compute is not None:
        model = None
    _note_large_model(model)
    with warnings.catch_warnings(record=True) as caught:   # as the CLI's warning lines
        warnings.simplefilter("always", UserWarning)
        objs = make_objects(technique, model, texture_arg(args, technique),
                            rotate=args.rotate, wrap=args.wrap, filter=args.filter,
                            border_color=args.border_color,
                            up=getattr(args, "up", None) or "+y",
                            front=getattr(args, "front", None),
                            **technique_options(args, technique))
    for w in caught:
        print(f"wgpu-tex: warning: {w.message}", file=sys.stderr)
    from wgpu_tex.apps import heap
    heap.models_loaded()       # the draw's blocks may come from the heap now (apps/heap.py)
    return objs


def object_from_args(args, technique):
    """The first of :func:`objects_from_args` (one object, for the viewer's switching)."""
    return objects_from_args(args, technique)[0]


def settings_from_args(args):
    """The :class:`~wgpu_tex.api.SceneSettings` the scene options describe."""
    from wgpu_tex.api import SceneSettings
    return SceneSettings(size=args.size, projection=args.projection, fovy=args.fov,
                         zoom=args.zoom, light=light_from_args(args),
                         background=args.background, msaa=args.msaa,
                         camera=camera_from_args(args),
                         fit=getattr(args, "fit", None) or "sphere",
                         quality=getattr(args, "quality", None) or "fast")


def scene_from_args(args, objects):
    return settings_from_args(args).scene(objects)


def check_output(path, suffixes=IMAGE_SUFFIXES, what: str = "output image"):
    """Refuse, before any rendering, an output we cannot write: the one check every
    command that writes a file runs (suffix, folder exists and takes new files, not a
    directory, not under a file; see io.atomic.check_output_path)."""
    from wgpu_tex.io.atomic import check_output_path
    return check_output_path(path, suffixes, what)


QUIET = False   # -q: no "wrote ..." lines or progress (errors and warnings still go to stderr)
STATUS_TO_STDERR = False   # stdout carries data (-o -: the image; --json: the document)


def say(message: str) -> None:
    """An informational line on stdout (on stderr when stdout carries the image or the
    JSON document), unless -q was given."""
    if not QUIET:
        print(message, file=sys.stderr if STATUS_TO_STDERR else sys.stdout)


# -- progress on long waits (stderr; none with -q) ---------------------------------------
SPINNER_AFTER = 1.0     # a TTY's spinner line appears once a wait has lasted this long
PROGRESS_AFTER = 2.0    # a non-TTY's one line, once a wait has lasted this long
LARGE_MESH_BYTES = 20 * 2 ** 20    # a mesh file this big says "loading FILE ..." on a TTY
SPINNER = "|/-\\"


def is_tty(stream=None) -> bool:
    """Whether ``stream`` (default stderr) is a terminal."""
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


def note(message: str, tty_only: bool = True) -> None:
    """A progress line on stderr: on a terminal only (``tty_only``), never with -q."""
    if QUIET or (tty_only and not is_tty()):
        return
    print(message, file=sys.stderr, flush=True)


@contextlib.contextmanager
def waiting(label: str):
    """Progress for a wait of unknown length on stderr, none with -q: on a terminal a
    spinner with the seconds elapsed once it lasts :data:`SPINNER_AFTER` s (the line
    cleared at the end); elsewhere one line ``wgpu-tex: LABEL ...`` once it lasts
    :data:`PROGRESS_AFTER` s, and nothing for a short wait."""
    if QUIET:
        yield
        return
    tty, stream = is_tty(), sys.stderr
    done, t0 = threading.Event(), time.monotonic()
    shown = []

    def spin():
        wait = SPINNER_AFTER if tty else PROGRESS_AFTER
        if done.wait(wait):
            return
        if not tty:
            stream.write(f"wgpu-tex: {label} ...\n")
            stream.flush()
            return
        k = 0
        while not done.is_set():
            stream.write(f"\r{SPINNER[k % len(SPINNER)]} {label} "
                         f"{time.monotonic() - t0:.1f} s")
            stream.flush()
            shown.append(k)
            k += 1
            done.wait(0.1)

    thread = threading.Thread(target=spin, daemon=True, name="wgpu-tex-progress")
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()
        if shown:
            stream.write("\r\x1b[K")
            stream.flush()


def _note_large_model(model) -> None:
    """``loading FILE (N MB) ...`` on a terminal before a big mesh file is read."""
    if not isinstance(model, (str, os.PathLike)) or str(model).startswith("builtin:"):
        return
    try:
        size = os.stat(model).st_size
    except OSError:
        return
    if size > LARGE_MESH_BYTES:
        note(f"wgpu-tex: loading {os.fspath(model)} ({size / 2 ** 20:.0f} MB) ...")


def save(path, img):
    from wgpu_tex.io import save_image
    save_image(path, img)
    say(f"wrote {path} ({img.shape[1]}x{img.shape[0]})")


def add_render_arguments(r: argparse.ArgumentParser) -> None:
    """The ``render`` subcommand's arguments (the command line's, and a batch row's)."""
    r.add_argument("technique", choices=technique_names(),
                   help="; ".join(f"{t.name}: {t.summary}" for t in techniques.registry().values()))
    r.add_argument("-o", "--output", required=True,
                   help="output image (.png, .ppm, .jpg, .bmp, .tif; - for a PNG on "
                        "stdout, for a pipe)")
    add_technique_options(r)
    add_common(r)
    r.add_argument("--max-error", type=in_range(0.0, 255.0, open_hi=False), default=None, metavar="E",
                   help="render at the cheapest settings the measured error model predicts "
                        "within E levels RMS (0..255) of the ground truth (built-in scenes; "
                        "its knobs: LOD bias, supersampling, selective shading, the "
                        "techniques' own; it sets --quality; --explain prints the settings, "
                        "predicted error and cost, and the candidates)")
    r.add_argument("--verify", action="store_true",
                   help="with --max-error: measure the candidate settings against the float64 "
                        "truth of this scene (the whole reference up to 256x256 px, a random "
                        "4000-pixel sample above; 0.2-5 s of CPU) and keep the cheapest "
                        "measured within E instead of trusting the prediction's margin")
    add_camera_light_outputs(r)
    r.add_argument("--tile-size", type=positive_int, default=None, metavar="N",
                   help="draw the image in N x N pixel tiles, written to the PNG a band at "
                        "a time (a size over the device's texture limit or --max-memory "
                        "tiles by itself; the colour image only)")
