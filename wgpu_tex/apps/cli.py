"""The ``wgpu-tex`` command line: render, demo, make-volume, make-probe, export-torus,
export-cut, info, explain. Bad input ends with a one-line message and exit status 2, GPU trouble with
status 3; never a traceback."""
from __future__ import annotations

import argparse
import atexit
import os
import sys
import threading
import time
from pathlib import Path


from wgpu_tex.apps import batch, export, export_cut, outputs, turntable, window
from wgpu_tex.apps.options import (add_camera_light_outputs, add_common,
                                   add_technique_options, check_output,
                                   objects_from_args, positive_int, save, say,
                                   scene_from_args, seed_arg, size_arg, technique_names,
                                   technique_options, texture_arg, add_render_arguments)
from wgpu_tex import techniques
from wgpu_tex.harness import benchmark
from wgpu_tex.errors import BadInputError, GPUError

def cmd_render(args):
    from wgpu_tex.gpu.renderer import default_renderer
    check_output(args.output)
    outputs.check_paths(args)
    scene = scene_from_args(args, objects_from_args(args, args.technique))
    if args.verify and args.max_error is None:
        raise BadInputError("--verify checks an error budget: give --max-error E too")
    if args.max_error is not None:
        _render_budget(args, scene, default_renderer())
        return
    _render_and_save(args, scene, default_renderer())


def _render_budget(args, scene, r):
    """--max-error: the error model's cheapest settings within E (wgpu_tex.budget); with
    --explain, the settings, predicted error and cost."""
    from wgpu_tex import budget
    from wgpu_tex.budget import verified
    if outputs.requested(args) != ("color",) or args.float_image:
        raise BadInputError("--max-error writes the colour image only (no --depth, --normals, "
                            "--coverage, --float or --transparent)")
    tech = args.technique
    texture = texture_arg(args, tech)
    if texture is None and (args.wrap or args.filter or args.border_color):
        texture = "the built-in texture with --wrap/--filter"
    opts = technique_options(args, tech)
    choice = budget.plan(tech, args.model, texture, opts, scene, args.max_error, args.verify)
    if args.verify:
        say("measuring the candidate settings against the float64 truth of this scene ...")
    image, choice = verified.render_budget(r, scene, choice, args.verify)
    save(args.output, image)
    if args.explain:
        print(choice.explain())


def _render_and_save(args, scene, r):
    """Render ``scene`` with the outputs the flags ask for and save them all; print the
    plan with --explain (after the files: a closed stdout must not lose them)."""
    rendered = outputs.render(args, scene, r)
    outputs.save_all(args, rendered)
    if args.explain:
        print(rendered.plan.explain())


def _parse_item(item: str):
    """TECHNIQUE[:MODEL_OR_TEXTURE] -> (technique, path or None)."""
    tech, _, path = item.partition(":")
    if tech not in technique_names():
        raise BadInputError(f"scene item {item!r}: technique must be one of "
                            f"{', '.join(technique_names())}")
    return tech, path or None


def cmd_scene(args):
    from wgpu_tex.api import layout_row, make_object
    from wgpu_tex.gpu.renderer import default_renderer
    check_output(args.output)
    outputs.check_paths(args)
    objects = []
    for item in args.items:
        tech, path = _parse_item(item)
        generated = techniques.get(tech).compute is not None  # PATH is then its texture
        model, tex = (None, path) if generated else (path, None)
        objects.append(make_object(tech, model, tex, rotate=args.rotate, lookup=args.lookup))
    scene = scene_from_args(args, layout_row(objects))
    _render_and_save(args, scene, default_renderer())


def cmd_demo(args):
    from wgpu_tex.api import make_objects, make_scene
    from wgpu_tex.gpu.renderer import default_renderer
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInputError(f"cannot create the output folder: {os.strerror(exc.errno)}",
                            out) from None
    for tech in technique_names():
        check_output(out / f"{tech}.png")
    outputs.check_render_size(args.size)
    r = default_renderer()
    say(f"adapter: {r.gpu.summary()}")
    for tech, technique in techniques.registry().items():
        t0 = time.perf_counter()
        objs = make_objects(tech, rotate=technique.demo_rotation)
        img = r.render(make_scene(objs, size=args.size))
        save(out / f"{tech}.png", img)
        say(f"  {tech}: {time.perf_counter() - t0:.2f} s")


MAKE_VOLUME_BYTES_PER_VOXEL = 16


def cmd_make_volume(args):
    """The procedural volume generated on the GPU and read back (the CPU generator's
    within 1 level of 255)."""
    from wgpu_tex.gpu.renderer import default_renderer
    from wgpu_tex.io import save_volume
    from wgpu_tex.scene.solids import SolidTexture
    from wgpu_tex.io import limits
    check_output(args.output, None, "output volume")
    size = tuple(args.size or (128,) * 3)
    limits.check_voxels(*size)     # the host's copy of what comes back
    side = limits.texture_limit("3d")
    if max(size) > side:
        raise BadInputError(f"--size {'x'.join(map(str, size))}: each side must be at most "
                            f"{side} (the device's 3D texture limit)")
    nx, ny, nz = size
    # RGBA8 on the GPU, in the readback buffer, the host copy and the copy out of the
    # mapping: 4 x 4 bytes a voxel (measured: 2.2 GB for 512^3)
    limits.check_memory(nx * ny * nz * MAKE_VOLUME_BYTES_PER_VOXEL,
                        f"make-volume --size {nx} {ny} {nz}")
    tex = SolidTexture(args.volume, tuple(args.size) if args.size else 128, seed=args.seed,
                       mipmaps=False)
    vol = default_renderer().read_texture(tex)[..., :3]
    save_volume(args.output, vol)
    z, y, x = vol.shape[:3]
    say(f"wrote {args.output} ({x}x{y}x{z} RGB, {vol[..., :3].nbytes} bytes)")


def cmd_make_probe(args):
    from wgpu_tex.scene.procedural import equirect_to_spheremap, hills_probe
    check_output(args.output)
    if args.from_equirect:
        from wgpu_tex.io import load_image
        # a panorama is not a texture: no side limit, the pixel and memory limits still
        img = equirect_to_spheremap(load_image(args.from_equirect, max_side=None)[..., :3],
                                    args.size)
    else:
        img = hills_probe(args.size)
    save(args.output, img)


def cmd_info(args):
    from wgpu_tex.gpu.device import get_gpu, list_adapters
    for a in list_adapters():
        print("available:", a.summary)
    print("selected: ", get_gpu().summary())


class _Parser(argparse.ArgumentParser):
    """argparse with the project's one-line errors (status 2) instead of the usage text."""

    def error(self, message):
        self.exit(2, f"wgpu-tex: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def _max_pixels(text: str) -> int:
    """--max-pixels: sets WGPU_TEX_MAX_PIXELS for this run (io.limits reads it)."""
    os.environ["WGPU_TEX_MAX_PIXELS"] = str(positive_int(text))
    return int(text)


def _max_memory(text: str) -> int:
    """--max-memory: sets WGPU_TEX_MAX_MEMORY for this run (io.limits reads it)."""
    from wgpu_tex.io.limits import parse_bytes
    try:
        value = parse_bytes(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    os.environ["WGPU_TEX_MAX_MEMORY"] = str(value)
    return value


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="wgpu-tex",
        description="Texture 3D models with WebGPU: "
                    + "; ".join(f"{t.name} ({t.summary})" for t in techniques.registry().values())
                    + ". Set WGPU_TEX_ADAPTER to a part of an adapter's name to force it.")
    from wgpu_tex import __version__
    p.add_argument("--version", action="version", version=f"wgpu-tex {__version__}")
    p.add_argument("--max-pixels", type=_max_pixels, metavar="N",
                   help="largest input image in pixels (default 67108864 = 8192x8192; "
                        "also WGPU_TEX_MAX_PIXELS)")
    p.add_argument("--max-memory", type=_max_memory, metavar="BYTES",
                   help="host memory a command may allocate for its images and volumes "
                        "(render targets, decoded images, volumes, turntable frames), in "
                        "bytes or with K/M/G/T (default 1G; also WGPU_TEX_MAX_MEMORY)")
    p.add_argument("-v", "--verbose", action="count", default=0,
                   help="say more: -v the library's info messages, -vv wgpu's own debug log")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="print no 'wrote ...' lines (errors and warnings still)")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("render", help="render one technique to an image file",
                       description="Render one technique offscreen to an image (PNG, PPM, JPEG).")
    add_render_arguments(r)
    r.set_defaults(func=cmd_render)

    sc = sub.add_parser(
        "scene", help="render several objects side by side in one image",
        description="Render several objects in one image, side by side, each scaled to the "
                    "same size. ITEM is TECHNIQUE[:PATH]: a model for carve and mirror, a "
                    "texture for torus, e.g. carve:torus.ply mirror:builtin:sphere torus.")
    sc.add_argument("items", nargs="+", metavar="ITEM",
                    help="TECHNIQUE or TECHNIQUE:PATH (a model for carve and mirror, a "
                         "texture for torus)")
    sc.add_argument("-o", "--output", required=True, help="output image (.png, .ppm, .jpg)")
    sc.add_argument("--lookup", choices=("normal", "reflect"), default=None,
                    help="mirror lookup (default reflect)")
    add_common(sc, size=(1024, 400))
    add_camera_light_outputs(sc)
    sc.set_defaults(func=cmd_scene)

    d = sub.add_parser("demo", help="render every technique from built-in resources into out/")
    d.add_argument("--out", default="out", help="output folder (default out/)")
    d.add_argument("--size", type=size_arg, default=(512, 512), metavar="W[xH]",
                   help="image size in pixels (default 512)")
    d.set_defaults(func=cmd_demo)

    v = sub.add_parser("make-volume", help="write a procedural volume (generated on the GPU) "
                                           "as raw RGB")
    v.add_argument("-o", "--output", required=True,
                   help="output volume file (headerless RGB, x fastest; e.g. marble.rgb)")
    v.add_argument("--size", type=positive_int, nargs=3, metavar=("X", "Y", "Z"),
                   help="volume size in voxels (default 128 128 128)")
    v.add_argument("--seed", type=seed_arg, default=0, help="random seed, 0 or more (default 0)")
    v.add_argument("--volume", choices=("marble", "wood"), default="marble",
                   help="which procedural volume (default marble)")
    v.set_defaults(func=cmd_make_volume)

    m = sub.add_parser("make-probe", help="write the synthetic hills sphere map, or convert a panorama")
    m.add_argument("-o", "--output", required=True, help="output image (.ppm, .png, ...)")
    m.add_argument("--size", type=positive_int, default=256, help="probe size in pixels (default 256)")
    m.add_argument("--from-equirect", metavar="PANO", help="convert this equirectangular panorama instead")
    m.set_defaults(func=cmd_make_probe)

    i = sub.add_parser("info", help="list adapters and show the one selected")
    i.set_defaults(func=cmd_info)

    for module in (export, export_cut, turntable, window, benchmark, batch):
        module.add_commands(sub, add_common, add_technique_options)
    return p


def _set_verbosity(verbose: int, quiet: bool) -> None:
    """-v: info messages of wgpu_tex and wgpu on stderr; -vv: wgpu's debug log too (its
    native log follows the "wgpu" logger's level); -q: no informational lines."""
    import logging
    from wgpu_tex.apps import options
    options.QUIET = bool(quiet)
    if verbose:
        level = logging.DEBUG if verbose >= 2 else logging.INFO
        logging.basicConfig(level=level, format="%(name)s: %(levelname)s: %(message)s")
        from wgpu_tex.gpu.device import set_log_level
        set_log_level(level)
        logging.getLogger("wgpu_tex").setLevel(level)


# Exit statuses: 0 done; 1 a batch with failed jobs; 2 bad input or usage (one line naming
# what and where); 3 GPU trouble; 4 out of memory; 70 an internal error (a defect: one
# line, the traceback with -v); 130 interrupted; 141 the reader of stdout went away.
EXIT_MEMORY = 4
EXIT_INTERNAL = 70


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:   # a usage error (one line, printed) ends with status 2
        if exc.code == 2:
            return 2
        raise
    _set_verbosity(args.verbose, args.quiet)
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
    except MemoryError:
        print("wgpu-tex: error: out of memory (a smaller --size, model or texture, or fewer "
              "--jobs, needs less)", file=sys.stderr)
        return EXIT_MEMORY
    except Exception as exc:     # a defect of ours: one line, the traceback with -v
        if args.verbose:
            raise
        where = exc.__traceback__
        while where is not None and where.tb_next is not None:
            where = where.tb_next
        at = (f" at {Path(where.tb_frame.f_code.co_filename).name}:{where.tb_lineno}"
              if where is not None else "")
        print(f"wgpu-tex: internal error: {type(exc).__name__}: "
              f"{' '.join(str(exc).split())}{at} (rerun with -v for the traceback, and "
              "please report it)", file=sys.stderr)
        return EXIT_INTERNAL
    return 0


def run() -> None:
    """The ``wgpu-tex`` command (and ``python -m wgpu_tex``): :func:`main`, then
    :func:`quick_exit` with its status."""
    try:
        code = main()
    except SystemExit as exc:    # --help, --version: argparse's own exit
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    quick_exit(code)


def quick_exit(code: int) -> None:
    """End the process without the interpreter's teardown (releasing every wgpu object,
    freeing every module: ~45 ms of a one-shot render on llvmpipe, bench/README.md "Cold
    start"), once everything a normal exit does that matters is done, in its order: the
    threads still running joined (the parse caches' writers; every file is written by
    rename, so a file is whole or absent either way), the ``atexit`` handlers run
    (logging's flush among them), stdout and stderr flushed (a failure there exits 120,
    as Python's own exit does)."""
    for thread in threading.enumerate():
        if thread is not threading.main_thread() and not thread.daemon:
            thread.join()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:
            code = code or 120
    os._exit(code)

