"""The command-line options shared by the subcommands (scene, technique, output), and
the scene they describe. Imported by ``cli`` and by each subcommand module, so that no
subcommand module imports ``cli``."""
from __future__ import annotations

import argparse
import math
import sys
import warnings

from wgpu_tex.errors import BadInputError
from wgpu_tex.io.images import IMAGE_SUFFIXES   # the suffixes save_image writes

TECHNIQUES = ("carve", "mirror", "torus")


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def numbers(count: int, what: str):
    """An argparse type: ``count`` finite comma-separated numbers (``what`` names them)."""
    def parse(text: str):
        parts = text.split(",")
        if len(parts) != count:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return tuple(_finite(p) for p in parts)
    parse.__name__ = f"{count} numbers"
    return parse


triple = numbers(3, "three comma-separated numbers")   # nan and inf refused
pair = numbers(2, "two comma-separated numbers")


MAX_ANGLE = 1e6   # degrees; beyond this float64 has no fraction of a degree left to spend


def angles(text: str):
    """--rotate: three finite angles in degrees, each within +-MAX_ANGLE."""
    out = triple(text)
    if any(abs(a) > MAX_ANGLE for a in out):
        raise argparse.ArgumentTypeError(f"angles must be within +-{MAX_ANGLE:g} degrees, "
                                         f"got {text!r}")
    return out


def colour(text: str):
    """R,G,B with each value in [0, 1]."""
    out = triple(text)
    if not all(0.0 <= c <= 1.0 for c in out):
        raise argparse.ArgumentTypeError(f"colour values must be in [0, 1], got {text!r}")
    return out


def in_range(lo: float, hi: float, open_lo: bool = True, open_hi: bool = True):
    """An argparse type: a finite float in the interval (lo, hi) (ends open or closed)."""
    def parse(text: str) -> float:
        v = _finite(text)
        if (v <= lo if open_lo else v < lo) or (v >= hi if open_hi else v > hi):
            raise argparse.ArgumentTypeError(
                f"must be in {'(' if open_lo else '['}{lo:g}, {hi:g}{')' if open_hi else ']'}, "
                f"got {text!r}")
        return v
    parse.__name__ = "number"
    return parse


def _whole(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def positive_int(text: str) -> int:
    v = _whole(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
    return v


def seed_arg(text: str) -> int:
    """A random seed: a whole number in [0, 2**63)."""
    v = _whole(text)
    if not 0 <= v < 2 ** 63:
        raise argparse.ArgumentTypeError(f"must be in [0, 2**63), got {text!r}")
    return v


fov_degrees = in_range(0.0, 180.0)
zoom_factor = in_range(1e-3, 1e3, open_lo=False, open_hi=False)


def size_arg(text: str):
    try:
        if "x" in text:
            w, h = text.lower().split("x")
            size = (int(w), int(h))
        else:
            size = (int(text), int(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size is W or WxH in pixels, got {text!r}") from None
    if min(size) < 1:
        raise argparse.ArgumentTypeError(f"size must be at least 1 pixel, got {text!r}")
    return size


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
    """Camera, light and extra-output options (render, scene, turntable, batch)."""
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
    fit.add_argument("--fit", action="store_true",
                     help="frame the objects' bounding spheres (the default)")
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
    g.add_argument("--float", metavar="FILE.npy", default=None, dest="float_image",
                   help="the unclamped float32 image (rendered with msaa 1)")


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


def add_common(p: argparse.ArgumentParser, size=(512, 512)):
    """The scene options every rendering command takes (``size``: its default size)."""
    g = p.add_argument_group("scene options (all techniques)")
    w, h = size
    g.add_argument("--size", type=size_arg, default=tuple(size), metavar="W[xH]",
                   help=f"output size in pixels (default {w if w == h else f'{w}x{h}'})")
    g.add_argument("--rotate", type=angles, default=(0.0, 0.0, 0.0), metavar="RX,RY,RZ",
                   help="model rotation in degrees, about x, then y, then z (default 0,0,0)")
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
    g.add_argument("--explain", action="store_true", help="print the compiled render plan")


def add_technique_options(p: argparse.ArgumentParser):
    g = p.add_argument_group("technique options")
    g.add_argument("--model", help="mesh file (.t, or any mesh format trimesh reads: .obj .ply "
                                   ".stl .off .glb .gltf ...; scenes flattened with their node "
                                   "transforms); default: a built-in torus knot (carve) or "
                                   "sphere (mirror)")
    g.add_argument("--volume", metavar="NAME|FILE",
                   help="carve: 'marble' or 'wood', a procedural volume generated on the GPU, or "
                        "a raw RGB volume file, x fastest ('./marble' for a file of that name; "
                        "default: the 128^3 marble made on the CPU)")
    g.add_argument("--volume-size", type=positive_int, nargs=3, metavar=("X", "Y", "Z"),
                   help="carve: volume dimensions (default 128 128 128, or n^3 inferred from the "
                        "file size); without --volume: the marble generated on the GPU at this size")
    g.add_argument("--seed", type=seed_arg, default=None,
                   help="carve: random seed of a procedural --volume, 0 or more (default 0)")
    g.add_argument("--envmap", help="mirror: sphere-map image (default: the generated hills probe)")
    g.add_argument("--lookup", choices=("normal", "reflect"), default=None,
                   help="mirror: texture lookup, 'normal' (the course's, exact for a parallel view) "
                        "or 'reflect' (reflected eye ray, exact under perspective; default)")
    g.add_argument("--subpixels", type=int, choices=(1, 2, 3), default=None, metavar="K",
                   help="mirror: reflection lookups at K x K points of each pixel, for curved "
                        "meshes whose reflection turns within a pixel (1, 2 or 3; default 1; on "
                        "lavapipe 2x2 supersampling is about as fast)")
    g.add_argument("--taps", type=int, choices=range(0, 5), default=None, metavar="N",
                   help="carve, torus: N trilinear taps along the pixel footprint's major axis "
                        "(0: one hardware tap; default 0 for carve, 2 for the torus)")
    g.add_argument("--texture", help="torus: tileable 2D texture (default: procedural brick)")
    g.add_argument("--radii", default=None, metavar="R,r", help="torus: major and minor radius (default 1,0.4)")
    g.add_argument("--segments", default=None, metavar="N,M",
                   help="torus: segments around the tube and around the ring (default auto)")
    g.add_argument("--tiles", default=None, metavar="U,V",
                   help="torus: texture repeats around the tube and the ring (default: keeps the "
                        "texture's aspect ratio)")
    g.add_argument("--cut", type=numbers(4, "four comma-separated numbers NX,NY,NZ,D"),
                   action="append", default=None, metavar="NX,NY,NZ,D",
                   help="carve: remove the part where n.p > d (model frame) and cap the opening "
                        "with the cross-section; repeatable, up to 4 (default: no cut)")


# The technique options each technique reads (options for another are warned about).
USED_BY = {"volume_size": ("carve",), "seed": ("carve",), "radii": ("torus",), "segments": ("torus",),
           "tiles": ("torus",), "lookup": ("mirror",), "cut": ("carve",),
           "subpixels": ("mirror",), "taps": ("carve", "torus")}


def warn_unused(args, technique) -> list[str]:
    """One warning line on stderr for each option given that has no effect for
    ``technique`` (or without the option it modifies); returns the lines."""
    notes = []
    for name, users in USED_BY.items():
        if getattr(args, name, None) is not None and technique not in users:
            flag = "--" + name.replace("_", "-")
            notes.append(f"{flag} has no effect with {technique} (only {', '.join(users)})")
    if getattr(args, "seed", None) is not None and technique == "carve" \
            and not _procedural(args):
        notes.append("--seed has no effect without a procedural volume (--volume marble|wood "
                     "or --volume-size)")
    if getattr(args, "border_color", None) is not None and getattr(args, "wrap", None) != "border":
        notes.append("--border-color has no effect without --wrap border")
    for note in notes:
        print(f"wgpu-tex: warning: {note}", file=sys.stderr)
    return notes


def _procedural(args) -> bool:
    """Whether carve's volume is generated on the GPU: a procedural --volume name, or a
    --volume-size without a --volume (the marble at that size)."""
    from wgpu_tex import techniques
    volume = getattr(args, "volume", None)
    if volume is None:
        return getattr(args, "volume_size", None) is not None
    return volume in techniques.get("carve").texture.procedural


def object_from_args(args, technique):
    from wgpu_tex.api import make_object
    warn_unused(args, technique)
    volume = args.volume
    if technique == "carve" and volume is None and args.volume_size is not None:
        volume = "marble"
    texture = {"carve": volume, "mirror": args.envmap, "torus": args.texture}[technique]
    with warnings.catch_warnings(record=True) as caught:   # as the CLI's warning lines
        warnings.simplefilter("always", UserWarning)
        obj = make_object(technique, args.model, texture, volume_size=args.volume_size,
                          rotate=args.rotate, wrap=args.wrap, filter=args.filter,
                          border_color=args.border_color, lookup=args.lookup, radii=args.radii,
                          segments=args.segments, tiles=args.tiles,
                          cuts=getattr(args, "cut", None), seed=getattr(args, "seed", None),
                          **{k: getattr(args, k) for k in ("taps", "subpixels")
                             if getattr(args, k, None) is not None})
    for w in caught:
        print(f"wgpu-tex: warning: {w.message}", file=sys.stderr)
    return obj


def scene_from_args(args, objects):
    from wgpu_tex.api import make_scene
    return make_scene(objects, size=args.size, projection=args.projection, fovy=args.fov,
                      zoom=args.zoom, light=light_from_args(args), background=args.background,
                      msaa=args.msaa, camera=camera_from_args(args))


def check_output(path, suffixes=IMAGE_SUFFIXES, what: str = "output image"):
    """Refuse, before any rendering, an output we cannot write: the one check every
    command that writes a file runs (suffix, folder exists and takes new files, not a
    directory, not under a file; see io.atomic.check_output_path)."""
    from wgpu_tex.io.atomic import check_output_path
    return check_output_path(path, suffixes, what)


QUIET = False   # -q: no "wrote ..." lines (errors and warnings still go to stderr)


def say(message: str) -> None:
    """An informational line on stdout, unless -q was given."""
    if not QUIET:
        print(message)


def save(path, img):
    from wgpu_tex.io import save_image
    save_image(path, img)
    say(f"wrote {path} ({img.shape[1]}x{img.shape[0]})")
