"""``wgpu-tex export-html``: one self-contained web page of a scene (``wgpu_tex.export_html``).

The page draws, with the browser's WebGPU, the frame ``wgpu-tex render`` draws with the
same options: the same WGSL, plan and textures (``wgpu_tex.gpu.webplan``), and turns it
with the mouse. It takes the render command's scene, technique, camera and light
options; the extra outputs (--depth, --normals, ...) and the error budget are refused.
"""
from __future__ import annotations

from wgpu_tex.errors import BadInputError

REFUSED = (("depth", "--depth"), ("normals", "--normals"), ("coverage", "--coverage"),
           ("float_image", "--float"), ("transparent", "--transparent"),
           ("camera", "--camera"))


def cmd_export_html(args):
    from wgpu_tex.api import PAGE_SUFFIXES, export_html
    from wgpu_tex.apps.options import (check_output, objects_from_args, say,
                                       settings_from_args)
    from wgpu_tex.gpu.renderer import default_renderer
    given = [flag for dest, flag in REFUSED if getattr(args, dest, None)]
    if given:
        raise BadInputError(f"export-html writes the colour frame only: {', '.join(given)} "
                            f"{'belongs' if len(given) == 1 else 'belong'} to wgpu-tex render")
    check_output(args.output, PAGE_SUFFIXES, "output page")
    objs = objects_from_args(args, args.technique)
    settings = settings_from_args(args)
    fields = {name: getattr(settings, name) for name in settings.names()}
    r = default_renderer()
    size = export_html(args.output, objs, renderer=r, max_mb=args.max_page_mb,
                       title=args.title, **fields)
    if args.explain:
        print(r.last_plan.explain() if r.last_plan is not None else "")
    count = f"{len(objs)} object{'s' if len(objs) != 1 else ''}"
    say(f"wrote {args.output} ({size / 2 ** 20:.1f} MiB, {count})")


def add_commands(sub, add_common, add_technique_options):
    from wgpu_tex.api import DEFAULT_PAGE_MB
    from wgpu_tex.apps.options import add_camera_light_outputs, technique_names
    from wgpu_tex import techniques
    from wgpu_tex.parsing import in_range
    p = sub.add_parser(
        "export-html", help="write one self-contained web page (WebGPU) of the scene",
        description="Write one HTML file that draws the scene `wgpu-tex render` draws, in "
                    "the browser's WebGPU, from the same shaders, plan and textures, and "
                    "turns it with the mouse (drag: trackball, wheel: zoom, r: reset). It "
                    "needs no network and opens from file://.")
    p.add_argument("technique", choices=technique_names(),
                   help="; ".join(f"{t.name}: {t.summary}" for t in techniques.registry().values()))
    p.add_argument("-o", "--output", required=True, help="output page (.html)")
    p.add_argument("--max-page-mb", type=in_range(0.0, 4096.0, open_hi=False),
                   default=DEFAULT_PAGE_MB, metavar="MB",
                   help=f"the most data the page may embed, MiB uncompressed (default "
                        f"{DEFAULT_PAGE_MB:g}); a bigger scene is refused")
    p.add_argument("--title", default=None, help="the page's title (default: wgpu-tex: TECHNIQUE)")
    add_technique_options(p)
    add_common(p, size=(512, 512))
    add_camera_light_outputs(p)
    p.set_defaults(func=cmd_export_html)
