"""The command-line options shared by the subcommands (scene, technique, output), and
the scene they describe. Imported by ``cli`` and by each subcommand module, so that no
subcommand module imports ``cli``."""
from __future__ import annotations

import argparse
from pathlib import Path

from wgpu_tex.errors import BadInputError

TECHNIQUES = ("carve", "mirror", "torus")


def triple(text: str):
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected three comma-separated numbers, got {text!r}")
    try:
        return tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers, got {text!r}") from None


def size_arg(text: str):
    try:
        if "x" in text:
            w, h = text.lower().split("x")
            return (int(w), int(h))
        return (int(text), int(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size is W or WxH in pixels, got {text!r}") from None


def add_common(p: argparse.ArgumentParser):
    g = p.add_argument_group("scene options (all techniques)")
    g.add_argument("--size", type=size_arg, default=(512, 512), metavar="W[xH]",
                   help="output size in pixels (default 512)")
    g.add_argument("--rotate", type=triple, default=(0.0, 0.0, 0.0), metavar="RX,RY,RZ",
                   help="model rotation in degrees, about x, then y, then z (default 0,0,0)")
    g.add_argument("--projection", choices=("perspective", "ortho"), default="perspective",
                   help="camera projection (default perspective)")
    g.add_argument("--fov", type=float, default=40.0, help="vertical field of view in degrees (perspective; default 40)")
    g.add_argument("--zoom", type=float, default=1.0, help="zoom factor, >1 is closer (default 1)")
    g.add_argument("--wrap", choices=("clamp", "repeat", "mirror", "border"), default=None,
                   help="texture wrap mode (default: clamp for carve and mirror, repeat for torus)")
    g.add_argument("--border-color", type=triple, default=None, metavar="R,G,B",
                   help="border colour for --wrap border, values in [0,1] (default 0,0,0)")
    g.add_argument("--filter", choices=("linear", "nearest"), default=None,
                   help="texture filter (default linear)")
    g.add_argument("--no-light", action="store_true", help="show the bare texture, no Phong lighting")
    g.add_argument("--background", type=triple, default=(0.1, 0.1, 0.12), metavar="R,G,B",
                   help="background colour, values in [0,1] (default 0.1,0.1,0.12)")
    g.add_argument("--msaa", type=int, choices=(1, 4), default=4, help="samples per pixel (default 4)")
    g.add_argument("--explain", action="store_true", help="print the compiled render plan")


def add_technique_options(p: argparse.ArgumentParser):
    g = p.add_argument_group("technique options")
    g.add_argument("--model", help="mesh file (.t, or any mesh format trimesh reads: .obj .ply "
                                   ".stl .off .glb .gltf ...; scenes flattened with their node "
                                   "transforms); default: a built-in torus knot (carve) or "
                                   "sphere (mirror)")
    g.add_argument("--volume", help="carve: raw RGB volume file, x fastest (default: procedural marble)")
    g.add_argument("--volume-size", type=int, nargs=3, metavar=("X", "Y", "Z"),
                   help="carve: volume dimensions (default 128 128 128, or n^3 inferred from the file size)")
    g.add_argument("--envmap", help="mirror: sphere-map image (default: the generated hills probe)")
    g.add_argument("--lookup", choices=("normal", "reflect"), default=None,
                   help="mirror: texture lookup, 'normal' (the course's, exact for a parallel view) "
                        "or 'reflect' (reflected eye ray, exact under perspective; default)")
    g.add_argument("--texture", help="torus: tileable 2D texture (default: procedural brick)")
    g.add_argument("--radii", default=None, metavar="R,r", help="torus: major and minor radius (default 1,0.4)")
    g.add_argument("--segments", default=None, metavar="N,M",
                   help="torus: segments around the tube and around the ring (default auto)")
    g.add_argument("--tiles", default=None, metavar="U,V",
                   help="torus: texture repeats around the tube and the ring (default: keeps the "
                        "texture's aspect ratio)")


def object_from_args(args, technique):
    from wgpu_tex.api import make_object
    texture = {"carve": args.volume, "mirror": args.envmap, "torus": args.texture}[technique]
    return make_object(technique, args.model, texture, volume_size=args.volume_size,
                       rotate=args.rotate, wrap=args.wrap, filter=args.filter,
                       border_color=args.border_color, lookup=args.lookup, radii=args.radii,
                       segments=args.segments, tiles=args.tiles)


def scene_from_args(args, objects):
    from wgpu_tex.api import make_scene
    return make_scene(objects, size=args.size, projection=args.projection, fovy=args.fov,
                      zoom=args.zoom, light=not args.no_light, background=args.background,
                      msaa=args.msaa)


IMAGE_SUFFIXES = (".png", ".ppm", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def check_output(path):
    """Refuse an output name we cannot write before spending time on the render."""
    if Path(path).suffix.lower() not in IMAGE_SUFFIXES:
        raise BadInputError(f"output image must end in one of {', '.join(IMAGE_SUFFIXES)}",
                            path)


def save(path, img):
    from wgpu_tex.io import save_image
    save_image(path, img)
    print(f"wrote {path} ({img.shape[1]}x{img.shape[0]})")
