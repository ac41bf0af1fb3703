"""The ``wgpu-tex`` command line: render, demo, make-volume, make-probe, export-torus,
info, explain. Bad input ends with a one-line message and exit status 2, GPU trouble with
status 3; never a traceback."""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .errors import BadInputError, GPUError

TECHNIQUES = ("carve", "mirror", "torus")


def _triple(text: str):
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected three comma-separated numbers, got {text!r}")
    try:
        return tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers, got {text!r}") from None


def _size(text: str):
    try:
        if "x" in text:
            w, h = text.lower().split("x")
            return (int(w), int(h))
        return (int(text), int(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size is W or WxH in pixels, got {text!r}") from None


def _add_common(p: argparse.ArgumentParser):
    g = p.add_argument_group("scene options (all techniques)")
    g.add_argument("--size", type=_size, default=(512, 512), metavar="W[xH]",
                   help="output size in pixels (default 512)")
    g.add_argument("--rotate", type=_triple, default=(0.0, 0.0, 0.0), metavar="RX,RY,RZ",
                   help="model rotation in degrees, about x, then y, then z (default 0,0,0)")
    g.add_argument("--projection", choices=("perspective", "ortho"), default="perspective",
                   help="camera projection (default perspective)")
    g.add_argument("--fov", type=float, default=40.0, help="vertical field of view in degrees (perspective; default 40)")
    g.add_argument("--zoom", type=float, default=1.0, help="zoom factor, >1 is closer (default 1)")
    g.add_argument("--wrap", choices=("clamp", "repeat", "mirror", "border"), default=None,
                   help="texture wrap mode (default: clamp for carve and mirror, repeat for torus)")
    g.add_argument("--border-color", type=_triple, default=None, metavar="R,G,B",
                   help="border colour for --wrap border, values in [0,1] (default 0,0,0)")
    g.add_argument("--filter", choices=("linear", "nearest"), default=None,
                   help="texture filter (default linear)")
    g.add_argument("--no-light", action="store_true", help="show the bare texture, no Phong lighting")
    g.add_argument("--background", type=_triple, default=(0.1, 0.1, 0.12), metavar="R,G,B",
                   help="background colour, values in [0,1] (default 0.1,0.1,0.12)")
    g.add_argument("--msaa", type=int, choices=(1, 4), default=4, help="samples per pixel (default 4)")
    g.add_argument("--explain", action="store_true", help="print the compiled render plan")


def _add_technique_options(p: argparse.ArgumentParser):
    g = p.add_argument_group("technique options")
    g.add_argument("--model", help="mesh file (.t, .obj, .ply, .stl, .off); default: a built-in "
                                   "torus knot (carve) or sphere (mirror)")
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


def _object(args, technique):
    from .api import make_object
    texture = {"carve": args.volume, "mirror": args.envmap, "torus": args.texture}[technique]
    return make_object(technique, args.model, texture, volume_size=args.volume_size,
                       rotate=args.rotate, wrap=args.wrap, filter=args.filter,
                       border_color=args.border_color, lookup=args.lookup, radii=args.radii,
                       segments=args.segments, tiles=args.tiles)


def _scene(args, objects):
    from .api import make_scene
    return make_scene(objects, size=args.size, projection=args.projection, fovy=args.fov,
                      zoom=args.zoom, light=not args.no_light, background=args.background,
                      msaa=args.msaa)


IMAGE_SUFFIXES = (".png", ".ppm", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def _check_output(path):
    """Refuse an output name we cannot write before spending time on the render."""
    if Path(path).suffix.lower() not in IMAGE_SUFFIXES:
        raise BadInputError(f"output image must end in one of {', '.join(IMAGE_SUFFIXES)}",
                            path)


def _save(path, img):
    from .io import save_image
    save_image(path, img)
    print(f"wrote {path} ({img.shape[1]}x{img.shape[0]})")


def cmd_render(args):
    from .renderer import default_renderer
    _check_output(args.output)
    scene = _scene(args, [_object(args, args.technique)])
    r = default_renderer()
    img = r.render(scene)
    if args.explain:
        print(r.last_plan.explain())
    _save(args.output, img)


def _parse_item(item: str):
    """TECHNIQUE[:MODEL_OR_TEXTURE] -> (technique, path or None)."""
    tech, _, path = item.partition(":")
    if tech not in TECHNIQUES:
        raise BadInputError(f"scene item {item!r}: technique must be one of {', '.join(TECHNIQUES)}")
    return tech, path or None


def cmd_scene(args):
    from .api import layout_row, make_object
    from .renderer import default_renderer
    _check_output(args.output)
    objects = []
    for item in args.items:
        tech, path = _parse_item(item)
        model = path if tech != "torus" else None
        tex = path if tech == "torus" else None
        objects.append(make_object(tech, model, tex, rotate=args.rotate, lookup=args.lookup))
    scene = _scene(args, layout_row(objects))
    r = default_renderer()
    img = r.render(scene)
    if args.explain:
        print(r.last_plan.explain())
    _save(args.output, img)


def cmd_demo(args):
    from .api import make_object, make_scene
    from .renderer import default_renderer
    out = Path(args.out)
    r = default_renderer()
    print(f"adapter: {r.gpu.summary()}")
    for tech in TECHNIQUES:
        t0 = time.perf_counter()
        obj = make_object(tech, rotate=(20.0, -30.0, 0.0) if tech != "mirror" else (0, 0, 0))
        img = r.render(make_scene([obj], size=args.size))
        _save(out / f"{tech}.png", img)
        print(f"  {tech}: {time.perf_counter() - t0:.2f} s")


def cmd_make_volume(args):
    from .io import save_volume
    from .resources import marble_volume
    vol = marble_volume(tuple(args.size) if args.size else 128, seed=args.seed)
    save_volume(args.output, vol)
    z, y, x = vol.shape[:3]
    print(f"wrote {args.output} ({x}x{y}x{z} RGB, {vol[..., :3].nbytes} bytes)")


def cmd_make_probe(args):
    from .resources import equirect_to_spheremap, hills_probe
    if args.from_equirect:
        from .io import load_image
        img = equirect_to_spheremap(load_image(args.from_equirect)[..., :3], args.size)
    else:
        img = hills_probe(args.size)
    _save(args.output, img)


def cmd_info(args):
    from .device import get_gpu, list_adapters
    for a in list_adapters():
        print("available:", a.summary)
    print("selected: ", get_gpu().summary())


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="wgpu-tex",
        description="Texture 3D models with WebGPU: carve (solid 3D texture), mirror "
                    "(sphere-map reflection), torus (compute-generated, tileable texture). "
                    "Set WGPU_TEX_ADAPTER to a part of an adapter's name to force it.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("render", help="render one technique to an image file",
                       description="Render one technique offscreen to an image (PNG, PPM, JPEG).")
    r.add_argument("technique", choices=TECHNIQUES)
    r.add_argument("-o", "--output", required=True, help="output image (.png, .ppm, .jpg)")
    _add_technique_options(r)
    _add_common(r)
    r.set_defaults(func=cmd_render)

    sc = sub.add_parser(
        "scene", help="render several objects side by side in one image",
        description="Render several objects in one image, side by side, each scaled to the "
                    "same size. ITEM is TECHNIQUE[:PATH]: a model for carve and mirror, a "
                    "texture for torus, e.g. carve:bunny.t mirror:teapot.obj torus.")
    sc.add_argument("items", nargs="+", metavar="ITEM")
    sc.add_argument("-o", "--output", required=True)
    sc.add_argument("--lookup", choices=("normal", "reflect"), default=None,
                    help="mirror lookup (default reflect)")
    _add_common(sc)
    sc.set_defaults(func=cmd_scene, size=(1024, 400))

    d = sub.add_parser("demo", help="render every technique from built-in resources into out/")
    d.add_argument("--out", default="out", help="output folder (default out/)")
    d.add_argument("--size", type=_size, default=(512, 512), metavar="W[xH]")
    d.set_defaults(func=cmd_demo)

    v = sub.add_parser("make-volume", help="write the procedural marble volume as raw RGB")
    v.add_argument("-o", "--output", required=True)
    v.add_argument("--size", type=int, nargs=3, metavar=("X", "Y", "Z"), help="default 128 128 128")
    v.add_argument("--seed", type=int, default=0)
    v.set_defaults(func=cmd_make_volume)

    m = sub.add_parser("make-probe", help="write the synthetic hills sphere map, or convert a panorama")
    m.add_argument("-o", "--output", required=True)
    m.add_argument("--size", type=int, default=256, help="probe size in pixels (default 256)")
    m.add_argument("--from-equirect", metavar="PANO", help="convert this equirectangular panorama instead")
    m.set_defaults(func=cmd_make_probe)

    i = sub.add_parser("info", help="list adapters and show the one selected")
    i.set_defaults(func=cmd_info)

    from . import cli_extra
    cli_extra.register(sub, _add_common, _add_technique_options)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.func(args)
    except BadInputError as exc:  # one line, even when a library's message had several
        print(f"wgpu-tex: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except GPUError as exc:
        print(f"wgpu-tex: GPU error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("wgpu-tex: interrupted", file=sys.stderr)
        return 130
    return 0
