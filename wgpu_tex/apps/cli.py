"""The ``wgpu-tex`` command line: render, demo, make-volume, make-probe, export-torus,
info, explain. Bad input ends with a one-line message and exit status 2, GPU trouble with
status 3; never a traceback."""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from wgpu_tex.apps import batch, export, turntable, window
from wgpu_tex.apps.options import (TECHNIQUES, add_common, add_technique_options,
                                   check_output, object_from_args, save, scene_from_args,
                                   size_arg, triple)
from wgpu_tex import techniques
from wgpu_tex.bench import benchmark
from wgpu_tex.errors import BadInputError, GPUError

def cmd_render(args):
    from wgpu_tex.gpu.renderer import default_renderer
    check_output(args.output)
    scene = scene_from_args(args, [object_from_args(args, args.technique)])
    r = default_renderer()
    img = r.render(scene)
    save(args.output, img)   # first: a closed stdout must not lose the image
    if args.explain:
        print(r.last_plan.explain())


def _parse_item(item: str):
    """TECHNIQUE[:MODEL_OR_TEXTURE] -> (technique, path or None)."""
    tech, _, path = item.partition(":")
    if tech not in TECHNIQUES:
        raise BadInputError(f"scene item {item!r}: technique must be one of {', '.join(TECHNIQUES)}")
    return tech, path or None


def cmd_scene(args):
    from wgpu_tex.api import layout_row, make_object
    from wgpu_tex.gpu.renderer import default_renderer
    check_output(args.output)
    objects = []
    for item in args.items:
        tech, path = _parse_item(item)
        generated = techniques.get(tech).compute is not None  # PATH is then its texture
        model, tex = (None, path) if generated else (path, None)
        objects.append(make_object(tech, model, tex, rotate=args.rotate, lookup=args.lookup))
    scene = scene_from_args(args, layout_row(objects))
    r = default_renderer()
    img = r.render(scene)
    save(args.output, img)   # first: a closed stdout must not lose the image
    if args.explain:
        print(r.last_plan.explain())


def cmd_demo(args):
    from wgpu_tex.api import make_object, make_scene
    from wgpu_tex.gpu.renderer import default_renderer
    out = Path(args.out)
    r = default_renderer()
    print(f"adapter: {r.gpu.summary()}")
    for tech in TECHNIQUES:
        t0 = time.perf_counter()
        obj = make_object(tech, rotate=(20.0, -30.0, 0.0) if tech != "mirror" else (0, 0, 0))
        img = r.render(make_scene([obj], size=args.size))
        save(out / f"{tech}.png", img)
        print(f"  {tech}: {time.perf_counter() - t0:.2f} s")


def cmd_make_volume(args):
    from wgpu_tex.io import save_volume
    from wgpu_tex.scene.procedural import marble_volume
    vol = marble_volume(tuple(args.size) if args.size else 128, seed=args.seed)
    save_volume(args.output, vol)
    z, y, x = vol.shape[:3]
    print(f"wrote {args.output} ({x}x{y}x{z} RGB, {vol[..., :3].nbytes} bytes)")


def cmd_make_probe(args):
    from wgpu_tex.scene.procedural import equirect_to_spheremap, hills_probe
    if args.from_equirect:
        from wgpu_tex.io import load_image
        img = equirect_to_spheremap(load_image(args.from_equirect)[..., :3], args.size)
    else:
        img = hills_probe(args.size)
    save(args.output, img)


def cmd_info(args):
    from wgpu_tex.gpu.device import get_gpu, list_adapters
    for a in list_adapters():
        print("available:", a.summary)
    print("selected: ", get_gpu().summary())


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="wgpu-tex",
        description="Texture 3D models with WebGPU: carve (solid 3D texture), mirror "
                    "(sphere-map reflection), torus (compute-generated, tileable texture). "
                    "Set WGPU_TEX_ADAPTER to a part of an adapter's name to force it.")
    from wgpu_tex import __version__
    p.add_argument("--version", action="version", version=f"wgpu-tex {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("render", help="render one technique to an image file",
                       description="Render one technique offscreen to an image (PNG, PPM, JPEG).")
    r.add_argument("technique", choices=TECHNIQUES)
    r.add_argument("-o", "--output", required=True, help="output image (.png, .ppm, .jpg)")
    add_technique_options(r)
    add_common(r)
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
    add_common(sc)
    sc.set_defaults(func=cmd_scene, size=(1024, 400))

    d = sub.add_parser("demo", help="render every technique from built-in resources into out/")
    d.add_argument("--out", default="out", help="output folder (default out/)")
    d.add_argument("--size", type=size_arg, default=(512, 512), metavar="W[xH]")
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

    for module in (export, turntable, window, benchmark, batch):
        module.add_commands(sub, add_common, add_technique_options)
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
    except BrokenPipeError:  # the reader went away (`... --explain | head`): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    return 0
