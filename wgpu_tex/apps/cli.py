"""The ``wgpu-tex`` command line: render, demo, make-volume, make-probe, export-torus,
export-cut, info, explain, completion. Every failure ends with a one-line message and its
exit status (:data:`EXIT_STATUSES`, the table below and in ``--help``); never a traceback.

Conventions every command follows: ``-v``/``-q`` before or after the command name (the
counts add up; ``-q`` also silences progress); ``-o -`` writes the image (PNG) to stdout
for a pipe (refused on a terminal; status lines then go to stderr); ``--json`` (info,
render/scene, batch) prints one JSON document on stdout; progress on a long wait goes to
stderr: a bar or spinner on a terminal, at most one line elsewhere."""
from __future__ import annotations

import argparse
import atexit
import json
import os
import sys
import threading
import time
from pathlib import Path


from wgpu_tex.apps import batch, export, export_cut, export_html, outputs, turntable, window
from wgpu_tex.apps.options import (add_camera_light_outputs, add_common, allow_negative_values,
                                   add_technique_options, check_output,
                                   objects_from_args, positive_int, save, say,
                                   scene_from_args, seed_arg, size_arg, technique_names,
                                   technique_options, texture_arg, add_render_arguments)
from wgpu_tex import techniques
from wgpu_tex.harness import benchmark
from wgpu_tex.errors import EX_DATAERR, EX_NOINPUT, BadInputError, GPUError, InputFileError

STDOUT = "-"     # -o -: the image goes to stdout


def _stdout_image(args) -> bool:
    """Whether ``-o -`` asks for the image on stdout: refused (one line) when stdout is a
    terminal or --json wants stdout too; status lines then go to stderr."""
    from wgpu_tex.apps import options
    if getattr(args, "output", None) != STDOUT:
        return False
    if getattr(args, "json", None) is True:
        raise BadInputError("-o - and --json both write to stdout: give -o FILE.png with --json")
    if options.is_tty(sys.stdout):
        raise BadInputError("-o - writes a PNG to stdout, which is a terminal: pipe it "
                            "(wgpu-tex ... -o - | display) or redirect it (> image.png)")
    options.STATUS_TO_STDERR = True
    return True


def _check_outputs(args, to_stdout: bool) -> None:
    """The output checks before any rendering (the image's path unless it goes to stdout:
    a PNG, which keeps alpha)."""
    if not to_stdout:
        check_output(args.output)
        outputs.check_paths(args)
        return
    outputs.check_paths(argparse.Namespace(**{**vars(args), "output": None}))


def write_png_stdout(img) -> None:
    """Encode ``img`` as a PNG (as save_image writes it) and write it to stdout."""
    import tempfile
    from wgpu_tex.io.images import write_image
    with tempfile.TemporaryDirectory(prefix="wgpu-tex-stdout.") as folder:
        tmp = Path(folder) / "image.png"
        write_image(tmp, img, "stdout.png")
        data = tmp.read_bytes()
    sys.stdout.flush()
    sys.stdout.buffer.write(data)
    sys.stdout.buffer.flush()


def _save_image(args, img, to_stdout: bool) -> None:
    if to_stdout:
        write_png_stdout(img)
        say(f"wrote the PNG to stdout ({img.shape[1]}x{img.shape[0]})")
    else:
        save(args.output, img)


def _written(args, to_stdout: bool) -> list[dict]:
    """--json: the files a render wrote (the image, the extras, a depth PNG's sidecar)."""
    out = [{"what": "image", "path": None if to_stdout else str(args.output)}]
    for dest, flag in outputs.FLAGS.items():
        path = getattr(args, dest, None)
        if path:
            out.append({"what": flag[2:], "path": str(path)})
            if dest == "depth" and Path(path).suffix.lower() == ".png":
                out.append({"what": "depth sidecar", "path": str(path) + ".json"})
    return out


def _print_json(doc) -> None:
    print(json.dumps(doc, indent=1, default=str))


def cmd_render(args):
    from wgpu_tex.apps import tiles
    from wgpu_tex.gpu.renderer import default_renderer
    to_stdout = _stdout_image(args)
    args.tile_side = tiles.tile_side(args)
    _check_outputs(args, to_stdout)
    scene = scene_from_args(args, objects_from_args(args, args.technique))
    if args.tile_side:
        _render_tiled(args, scene, default_renderer())
        return
    if args.verify and args.max_error is None:
        raise BadInputError("--verify checks an error budget: give --max-error E too")
    if args.max_error is not None:
        _render_budget(args, scene, default_renderer(), to_stdout)
        return
    _render_and_save(args, scene, default_renderer(), to_stdout)


def _render_tiled(args, scene, r) -> None:
    """``render`` in tiles (apps.tiles): progress per tile on a terminal."""
    from wgpu_tex.apps import tiles
    from wgpu_tex.apps.options import note
    w, h = scene.size
    side = args.tile_side
    n = tiles.render_png(scene, r, args.output, side,
                         lambda done, total: note(f"tile {done}/{total}"))
    say(f"wrote {args.output} ({w}x{h}, {n} tiles of up to {side}x{side})")
    if getattr(args, "json", False):
        _print_json({"written": _written(args, False)})


def _measured_line(entry: dict) -> str:
    knobs = ", ".join(f"{k}={v}" for k, v in entry["settings"].items())
    pm = "" if entry.get("exact") else f" +- {entry['se']:.2f}"
    return (f"  measured {knobs}: {entry['rms']:.2f}{pm} levels RMS "
            f"({'within' if entry['ok'] else 'over'} the budget)")


def _render_budget(args, scene, r, to_stdout: bool = False):
    """--max-error: the error model's cheapest settings within E (wgpu_tex.budget); with
    --explain, the settings, predicted error and cost; --verify says a line (stderr, a
    terminal) per candidate measured."""
    from wgpu_tex import budget
    from wgpu_tex.apps import options
    from wgpu_tex.budget import verified
    if outputs.requested(args) != ("color",) or args.float_image or args.camera:
        raise BadInputError("--max-error writes the colour image only (no --depth, --normals, "
                            "--coverage, --float, --camera or --transparent)")
    tech = args.technique
    texture = texture_arg(args, tech)
    if texture is None and (args.wrap or args.filter or args.border_color):
        texture = "the built-in texture with --wrap/--filter"
    opts = technique_options(args, tech)
    choice = budget.plan(tech, args.model, texture, opts, scene, args.max_error, args.verify)
    on_measured = None
    if args.verify:
        say("measuring the candidate settings against the float64 truth of this scene ...")
        on_measured = lambda entry: options.note(_measured_line(entry))   # noqa: E731
    image, choice = verified.render_budget(r, scene, choice, args.verify, on_measured)
    _save_image(args, image, to_stdout)
    if getattr(args, "json", False):
        doc = {"written": _written(args, to_stdout)}
        if args.explain:
            doc["budget"] = budget_json(choice)
        _print_json(doc)
    elif args.explain:
        print(choice.explain(), file=sys.stderr if to_stdout else sys.stdout)


def budget_json(choice) -> dict:
    """--max-error --explain --json: the choice's fields (the table left out)."""
    import dataclasses
    return {f.name: getattr(choice, f.name) for f in dataclasses.fields(choice)
            if f.name != "table"}


def plan_json(plan) -> dict:
    """--explain --json: the compiled plan as data (read from the plan, as explain() is):
    the requested outputs; each pass run, in order, with its kind, subject, reads and
    writes and why it ran (the requested outputs it writes, the later passes that read
    what it writes); each pass culled and why."""
    from wgpu_tex.graph.resources import describe
    requested = set(plan.outputs)
    run = []
    for i, p in enumerate(plan.order):
        writes = set(p.writes)
        readers = [q.name for q in plan.order[i + 1:] if writes & set(q.reads)]
        outs = [describe(w) for w in p.writes if w in requested]
        why = []
        if outs:
            why.append(f"writes the requested {', '.join(outs)}")
        if readers:
            why.append(f"read by {', '.join(readers)}")
        run.append({"step": i + 1, "name": p.name, "kind": p.kind, "subject": p.subject,
                    "reads": [describe(x) for x in p.reads],
                    "writes": [describe(x) for x in p.writes],
                    "requested_outputs": outs, "read_by": readers,
                    "why": "; ".join(why) or "run"})
    return {"outputs": [describe(o) for o in plan.outputs], "run": run,
            "culled": [{"name": name, "why": why} for name, why in plan.culled.items()]}


def _render_and_save(args, scene, r, to_stdout: bool = False):
    """Render ``scene`` with the outputs the flags ask for and save them all; print the
    plan with --explain (after the files: a closed stdout must not lose them)."""
    rendered = outputs.render(args, scene, r)
    if to_stdout:
        outputs.save_all(args, rendered, lambda path, img: write_png_stdout(img))
        img = rendered.image
        say(f"wrote the PNG to stdout ({img.shape[1]}x{img.shape[0]})")
    else:
        outputs.save_all(args, rendered)
    if getattr(args, "json", False):
        doc = {"written": _written(args, to_stdout)}
        if args.explain:
            doc["plan"] = plan_json(rendered.plan)
        _print_json(doc)
    elif args.explain:
        print(rendered.plan.explain(), file=sys.stderr if to_stdout else sys.stdout)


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
    to_stdout = _stdout_image(args)
    _check_outputs(args, to_stdout)
    objects = []
    for item in args.items:
        tech, path = _parse_item(item)
        generated = techniques.get(tech).compute is not None  # PATH is then its texture
        model, tex = (None, path) if generated else (path, None)
        objects.append(make_object(tech, model, tex, rotate=args.rotate, lookup=args.lookup,
                                   up=args.up or "+y", front=args.front))
    scene = scene_from_args(args, layout_row(objects))
    _render_and_save(args, scene, default_renderer(), to_stdout)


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


MAKE_VOLUME_BYTES_PER_VOXEL = 4


def cmd_make_volume(args):
    """The procedural volume generated on the GPU and read back (the CPU generator's
    within 1 level of 255)."""
    from wgpu_tex.gpu.renderer import default_renderer
    from wgpu_tex.io.volumes import save_volume_slabs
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
    # RGBA8 on the GPU (host memory on a software device); read back and written a
    # slab of 8 MiB at a time, so the host never holds the volume
    limits.check_memory(nx * ny * nz * MAKE_VOLUME_BYTES_PER_VOXEL + (64 << 20),
                        f"make-volume --size {nx} {ny} {nz}")
    tex = SolidTexture(args.volume, tuple(args.size) if args.size else 128, seed=args.seed,
                       mipmaps=False)
    from wgpu_tex.apps.options import waiting
    with waiting(f"generating the {nx}x{ny}x{nz} {args.volume} volume on the GPU"):
        z, y, x = save_volume_slabs(args.output, default_renderer().read_texture_slabs(tex))
    say(f"wrote {args.output} ({x}x{y}x{z} RGB, {x * y * z * 3} bytes)")


def cmd_make_probe(args):
    from wgpu_tex.scene.procedural import equirect_to_spheremap, hills_probe
    to_stdout = _stdout_image(args)
    if not to_stdout:
        check_output(args.output)
    if args.from_equirect:
        from wgpu_tex.io import load_image
        # a panorama is not a texture: no side limit, the pixel and memory limits still
        img = equirect_to_spheremap(load_image(args.from_equirect, max_side=None)[..., :3],
                                    args.size)
    else:
        img = hills_probe(args.size)
    _save_image(args, img, to_stdout)


def cmd_info(args):
    from wgpu_tex.gpu.device import get_gpu, list_adapters
    adapters = list_adapters()
    gpu = get_gpu()
    if getattr(args, "json", False):
        _print_json({
            "adapters": [{"summary": a.summary, "info": dict(getattr(a, "info", {}) or {})}
                         for a in adapters],
            "selected": {"name": gpu.name, "backend": gpu.backend,
                         "adapter_type": gpu.adapter_type, "description": gpu.description,
                         "summary": gpu.summary()}})
        return
    for a in adapters:
        print("available:", a.summary)
    print("selected: ", gpu.summary())


COMPLETION_SHELLS = ("bash", "zsh", "fish", "tcsh")


def cmd_completion(args):
    """The shell's completion script, generated by shtab from this very parser."""
    try:
        import shtab
    except ImportError:
        raise BadInputError("completion scripts are made by shtab: pip install shtab") from None
    sys.stdout.write(shtab.complete(build_parser(), shell=args.shell))


class _Formatter(argparse.HelpFormatter):
    """argparse's help, except that a text with line breaks (the exit-status table) keeps
    them."""

    def _fill_text(self, text, width, indent):
        if "\n" in text:
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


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
        prog="wgpu-tex", formatter_class=_Formatter, epilog=exit_status_epilog(),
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
    p.add_argument("-v", "--verbose", action="count", default=0, help=VERBOSE_HELP)
    p.add_argument("-q", "--quiet", action="store_true", help=QUIET_HELP)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("render", help="render one technique to an image file",
                       description="Render one technique offscreen to an image (PNG, PPM, JPEG).")
    add_render_arguments(r)
    _add_json(r, "print one JSON document on stdout: the files written and, with "
                 "--explain, the plan (each pass, why it ran or was culled) or the budget's "
                 "choice")
    r.set_defaults(func=cmd_render)

    sc = sub.add_parser(
        "scene", help="render several objects side by side in one image",
        description="Render several objects in one image, side by side, each scaled to the "
                    "same size. ITEM is TECHNIQUE[:PATH]: a model for carve and mirror, a "
                    "texture for torus, e.g. carve:torus.ply mirror:builtin:sphere torus.")
    sc.add_argument("items", nargs="+", metavar="ITEM",
                    help="TECHNIQUE or TECHNIQUE:PATH (a model for carve and mirror, a "
                         "texture for torus)")
    sc.add_argument("-o", "--output", required=True,
                    help="output image (.png, .ppm, .jpg; - for a PNG on stdout)")
    sc.add_argument("--lookup", choices=("normal", "reflect"), default=None,
                    help="mirror lookup (default reflect)")
    add_common(sc, size=(1024, 400))
    add_camera_light_outputs(sc)
    _add_json(sc, "print one JSON document on stdout: the files written and, with "
                  "--explain, the plan (each pass, why it ran or was culled)")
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
    m.add_argument("-o", "--output", required=True,
                   help="output image (.ppm, .png, ...; - for a PNG on stdout)")
    m.add_argument("--size", type=positive_int, default=256, help="probe size in pixels (default 256)")
    m.add_argument("--from-equirect", metavar="PANO", help="convert this equirectangular panorama instead")
    m.set_defaults(func=cmd_make_probe)

    i = sub.add_parser("info", help="list adapters and show the one selected")
    _add_json(i, "print the adapters and the one selected as one JSON document")
    i.set_defaults(func=cmd_info)

    for module in (export, export_cut, export_html, turntable, window, benchmark, batch):
        module.add_commands(sub, add_common, add_technique_options)

    c = sub.add_parser("completion", help="print a shell completion script (bash, zsh, fish, "
                                          "tcsh)",
                       description="Print the completion script for SHELL, generated by shtab "
                                   "from this parser, e.g. "
                                   "wgpu-tex completion bash > ~/.local/share/bash-completion/"
                                   "completions/wgpu-tex; "
                                   "wgpu-tex completion zsh > ~/.zfunc/_wgpu-tex; "
                                   "wgpu-tex completion fish > "
                                   "~/.config/fish/completions/wgpu-tex.fish.")
    c.add_argument("shell", choices=COMPLETION_SHELLS, help="the shell: "
                   + ", ".join(COMPLETION_SHELLS))
    c.set_defaults(func=cmd_completion)

    for command in sub.choices.values():     # -v and -q after the command name too
        _add_verbosity(command)
    return allow_negative_values(p)          # --rotate -90,0,0 as --rotate=-90,0,0


VERBOSE_HELP = ("say more: -v the library's info messages, -vv wgpu's own debug log (before "
                "or after the command name)")
QUIET_HELP = ("print no 'wrote ...' lines and no progress (errors and warnings still; before "
              "or after the command name)")


def _add_verbosity(command: argparse.ArgumentParser) -> None:
    """-v/-q on a subcommand, into their own names (the subcommand's namespace would
    otherwise overwrite what was given before it); :func:`main` adds them up."""
    have = command._option_string_actions
    if "-v" not in have and "--verbose" not in have:
        command.add_argument("-v", "--verbose", action="count", default=0, dest="sub_verbose",
                             help=VERBOSE_HELP)
    if "-q" not in have and "--quiet" not in have:
        command.add_argument("-q", "--quiet", action="store_true", dest="sub_quiet",
                             help=QUIET_HELP)


def _add_json(command: argparse.ArgumentParser, text: str) -> None:
    command.add_argument("--json", action="store_true", help=text)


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


# Exit statuses (keep EXIT_STATUSES, this comment and the module docstring in sync):
#   0 done; 1 a failed job or render (a batch with failed jobs); 2 usage: a bad command
#   line, option value or output path, or a limit refusing a file (--max-pixels,
#   --max-memory, the device's texture size; one line naming what and where); 3 GPU trouble;
#   4 out of memory; 65 (EX_DATAERR) an input file whose content is invalid; 66
#   (EX_NOINPUT) an input file that is missing or cannot be read; 70 (EX_SOFTWARE) an
#   internal error (a defect: one line, the traceback with -v); 130 interrupted; 141 the
#   reader of stdout went away.
EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_GPU = 3
EXIT_MEMORY = 4
EXIT_DATAERR = EX_DATAERR
EXIT_NOINPUT = EX_NOINPUT
EXIT_INTERNAL = 70
EXIT_INTERRUPTED = 130
EXIT_PIPE = 141
EXIT_STATUSES = {
    EXIT_OK: "done",
    EXIT_FAILED: "a failed job or render (batch: some jobs failed)",
    EXIT_USAGE: "usage: a bad command line, option value or output path, or a limit "
                "(--max-pixels, --max-memory, the device's) refusing an input",
    EXIT_GPU: "GPU trouble (no adapter, a lost device, a shader that does not compile)",
    EXIT_MEMORY: "out of memory",
    EXIT_DATAERR: "an input file whose content is invalid (EX_DATAERR)",
    EXIT_NOINPUT: "an input file that is missing or cannot be read (EX_NOINPUT)",
    EXIT_INTERNAL: "an internal error, a defect (the traceback with -v)",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C)",
    EXIT_PIPE: "the reader of stdout went away",
}


def exit_status_epilog() -> str:
    return "exit statuses:\n" + "\n".join(f"  {code:>3}  {what}"
                                           for code, what in EXIT_STATUSES.items()) + "\n"


#: Arguments that name files a command reads (the input files of 65/66), besides the
#: techniques' texture flags; ``items`` are scene items (TECHNIQUE:PATH) or a manifest.
INPUT_DESTS = ("model", "from_equirect", "folder", "items")


def _input_paths(args) -> set[str]:
    """The files the command line names for reading, normalised."""
    from wgpu_tex.apps.batch import texture_dests
    values = []
    for dest in (*INPUT_DESTS, *texture_dests()):
        value = getattr(args, dest, None)
        values += value if isinstance(value, (list, tuple)) else [value]
    out = set()
    for value in values:
        if not isinstance(value, (str, os.PathLike)):
            continue
        text = os.fspath(value)
        for candidate in (text, text.partition(":")[2]):   # a scene item's PATH
            if candidate and not candidate.startswith("builtin:"):
                out.add(_norm(candidate))
    return out


def _norm(path) -> str:
    return os.path.normcase(os.path.normpath(os.path.abspath(os.fspath(path))))


def _a_limit(exc: BaseException) -> bool:
    """Whether ``exc`` (or the error it replaced) was raised by io.limits: a limit the
    options set (--max-pixels, --max-memory) or the device's, not a fault of the file."""
    seen = 0
    while exc is not None and seen < 8:
        tb = exc.__traceback__
        while tb is not None and tb.tb_next is not None:
            tb = tb.tb_next
        if tb is not None:
            where = Path(tb.tb_frame.f_code.co_filename)
            if where.name == "limits.py" and where.parent.name == "io":
                return True
        exc, seen = exc.__cause__ or exc.__context__, seen + 1
    return False


def input_status(exc: BadInputError, args) -> int:
    """The exit status of ``exc``: 66 for an input file that is missing or cannot be read
    (not a regular file, no permission), 65 for one that was read but is invalid, 2 for
    everything else (options, outputs, a limit refusing a valid file: io.limits)."""
    if isinstance(exc, InputFileError):
        return exc.exit_status
    path = getattr(exc, "path", None)
    if not path or args is None or str(path).startswith("builtin:") or _a_limit(exc):
        return EXIT_USAGE
    try:
        if _norm(path) not in _input_paths(args):
            return EXIT_USAGE
    except (TypeError, ValueError):
        return EXIT_USAGE
    readable = os.path.isfile(path) and os.access(path, os.R_OK)
    return EXIT_DATAERR if readable else EXIT_NOINPUT


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:   # a usage error (one line, printed) ends with status 2
        if exc.code == 2:
            return 2
        raise
    # -v counts before and after the command name add up; -q in either place
    args.verbose = args.verbose + getattr(args, "sub_verbose", 0)
    args.quiet = bool(args.quiet or getattr(args, "sub_quiet", False))
    _set_verbosity(args.verbose, args.quiet)
    from wgpu_tex.apps import options
    options.STATUS_TO_STDERR = getattr(args, "json", None) is True   # stdout: the document
    try:
        args.func(args)
    except BadInputError as exc:  # one line, even when a library's message had several
        print(f"wgpu-tex: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return input_status(exc, args)
    except GPUError as exc:
        print(f"wgpu-tex: GPU error: {exc}", file=sys.stderr)
        return EXIT_GPU
    except KeyboardInterrupt:
        print("wgpu-tex: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader went away (`... --explain | head`): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_PIPE
    except SystemExit as exc:    # a command's own status (batch: 1 when a job failed)
        if isinstance(exc.code, int):
            return exc.code
        raise
    except MemoryError:
        print("wgpu-tex: error: out of memory (a smaller --size, model or texture, or fewer "
              "--jobs, needs less)", file=sys.stderr)
        return EXIT_MEMORY
    except StdoutError as exc:
        print(f"wgpu-tex: error: cannot write to standard output: {exc.strerror or exc}",
              file=sys.stderr)
        return EXIT_FAILED
    except Exception as exc:     # a defect of ours: one line, the traceback with -v
        return _internal_error(exc, args)
    return 0


class StdoutError(OSError):
    """Standard output cannot be written: full (/dev/full, a full disk), closed, an I/O
    error. A reader that went away is BrokenPipeError, handled apart (status 141)."""


class GuardedStream:
    """Standard output (text, or its ``buffer``) whose write and flush failures are
    :class:`StdoutError`; everything else is the stream's. ``stream`` None: the process
    started with it closed, and writing says so."""

    def __init__(self, stream):
        self._stream = stream

    def _call(self, name: str, *a):
        import errno
        if self._stream is None:
            raise StdoutError(errno.EBADF, "it is closed")
        try:
            return getattr(self._stream, name)(*a)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutError(exc.errno, exc.strerror) from None

    def write(self, data):
        return self._call("write", data)

    def flush(self):
        return self._call("flush") if self._stream is not None else None

    def isatty(self) -> bool:
        return self._stream is not None and self._stream.isatty()

    @property
    def buffer(self):
        return GuardedStream(getattr(self._stream, "buffer", None))

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _guard_standard_streams() -> None:
    """Standard output's failures become one line (:class:`GuardedStream`). Streams closed
    at start (``cmd >&-``) get /dev/null on their descriptor, so that no file opened later
    takes the number and receives what others print; writing to a closed stdout fails."""
    for fd, name in ((0, "stdin"), (1, "stdout"), (2, "stderr")):
        if getattr(sys, name) is None:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
            if name == "stderr":
                sys.stderr = open(os.devnull, "w")
    if not isinstance(sys.stdout, GuardedStream):
        sys.stdout = GuardedStream(sys.stdout)


def _internal_error(exc: BaseException, args) -> int:
    """A defect of ours: one line naming the exception and where (the traceback with -v).
    The GPU running out of memory is not a defect: one line, status 4."""
    if _gpu_out_of_memory(exc):
        print(f"wgpu-tex: error: the GPU is out of memory ({_gpu_what(exc)}): a smaller "
              "--size, --volume-size, --msaa or model needs less", file=sys.stderr)
        return EXIT_MEMORY
    if args.verbose:
        raise exc
    where = exc.__traceback__
    while where is not None and where.tb_next is not None:
        where = where.tb_next
    at = (f" at {Path(where.tb_frame.f_code.co_filename).name}:{where.tb_lineno}"
          if where is not None else "")
    print(f"wgpu-tex: internal error: {type(exc).__name__}: "
          f"{' '.join(str(exc).split())}{at} (rerun with -v for the traceback, and "
          "please report it)", file=sys.stderr)
    return EXIT_INTERNAL


def _gpu_out_of_memory(exc: BaseException) -> bool:
    """wgpu's own errors saying an allocation failed (wgpu-native words it "Not enough
    memory left", or raises GPUOutOfMemoryError)."""
    if "wgpu" not in type(exc).__module__:
        return False
    text = str(exc)
    return (type(exc).__name__ == "GPUOutOfMemoryError" or "Not enough memory" in text
            or "OutOfMemory" in text)


def _gpu_what(exc: BaseException) -> str:
    """The label of what was being made, from wgpu's message (or "an allocation")."""
    import re
    found = re.search(r"label = '([^']*)'", str(exc))
    return f"making {found.group(1)!r}" if found else "an allocation"


def run() -> None:
    """The ``wgpu-tex`` command (and ``python -m wgpu_tex``): :func:`main`, then
    :func:`quick_exit` with its status."""
    _guard_standard_streams()
    from wgpu_tex.apps import heap
    try:
        heap.map_big_blocks()      # this process is the command's own (apps/heap.py)
    except ValueError as exc:
        print(f"wgpu-tex: error: {exc}", file=sys.stderr)
        quick_exit(2)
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

