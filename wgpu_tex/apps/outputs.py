"""The command line's extra outputs: which the flags ask for, and their files.

``--depth`` (linear eye-space depth), ``--normals`` (camera-space unit normals),
``--coverage`` (per-pixel coverage) each go to ``.npy`` (float32, as rendered) or an
image: depth as a 16-bit PNG whose 0..65534 span near..far (65535: nothing there), with
``FILE.json`` beside it giving near, far and that convention; normals as an 8-bit PNG of
(n + 1) / 2; coverage as an 8-bit grey PNG. ``--float FILE.npy`` is the unclamped float32
image. Every file is written to a temporary name in its folder and renamed into place.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wgpu_tex.apps.options import say
from wgpu_tex.errors import BadInputError
from wgpu_tex.io.atomic import atomic_path, write_text

ARRAY_SUFFIXES = {"depth": (".npy", ".png"), "normals": (".npy", ".png"),
                  "coverage": (".npy", ".png"), "float_image": (".npy",)}
FLAGS = {"depth": "--depth", "normals": "--normals", "coverage": "--coverage",
         "float_image": "--float"}
OUTPUT_OF = {"depth": "depth", "normals": "normal", "coverage": "coverage"}


def check_paths(args):
    """Refuse, before any rendering, an extra output that cannot be written: a suffix
    that cannot hold it, or a path the one output check refuses (io.atomic)."""
    from wgpu_tex.io.atomic import check_output_path
    for dest, suffixes in ARRAY_SUFFIXES.items():
        path = getattr(args, dest, None)
        if path is None:
            continue
        if Path(path).suffix.lower() not in suffixes:
            raise BadInputError(f"{FLAGS[dest]} must end in {' or '.join(suffixes)}", path)
        check_output_path(path, suffixes, FLAGS[dest])


def requested(args) -> tuple:
    """The renderer outputs the flags ask for: color, plus coverage (``--transparent``,
    ``--coverage``), depth, normal."""
    out = ["color"]
    if getattr(args, "transparent", False) or getattr(args, "coverage", None):
        out.append("coverage")
    for dest in ("depth", "normals"):
        if getattr(args, dest, None):
            out.append(OUTPUT_OF[dest])
    return tuple(out)


def save_array(path, arr: np.ndarray):
    with atomic_path(path) as tmp:
        np.save(tmp, arr, allow_pickle=False)


def _save_png(path, img: np.ndarray):
    import imageio.v3 as iio
    with atomic_path(path) as tmp:
        iio.imwrite(tmp, img, extension=".png")


def depth_png(depth: np.ndarray) -> tuple[np.ndarray, dict]:
    """uint16 depth image and its sidecar: 0..65534 span near..far, 65535 empty."""
    finite = np.isfinite(depth)
    near = float(depth[finite].min()) if finite.any() else 0.0
    far = float(depth[finite].max()) if finite.any() else 1.0
    span = far - near if far > near else 1.0
    q = np.full(depth.shape, 65535, np.uint16)
    q[finite] = np.round((depth[finite] - near) / span * 65534).astype(np.uint16)
    return q, {"near": near, "far": far, "empty": 65535,
               "depth": "near + value / 65534 * (far - near); linear eye-space depth along "
                        "the view axis"}


@dataclass
class Rendered:
    """A render the flags asked for: the image to save (straight alpha with
    --transparent), the renderer's outputs, the float image (--float), the plan."""

    image: np.ndarray
    got: dict
    float_image: np.ndarray | None
    plan: object


def render(args, scene, r) -> Rendered:
    """Render ``scene`` with ``r`` producing what the flags ask for (the CLI's render and
    scene commands, and each batch job)."""
    return render_submit(args, scene, r)()


def render_submit(args, scene, r):
    """:func:`render` up to the GPU submit: returns a function that waits for the frame
    (and the ``--float`` one) and gives the :class:`Rendered` (a batch encodes the next
    job in between)."""
    from wgpu_tex.gpu.renderer import COLOR_FORMAT, FLOAT_FORMAT, HALF_FORMAT
    # transparent: resolved in half floats, so straight alpha loses nothing on faint edges
    transparent = getattr(args, "transparent", False)
    pending = r.render_outputs_submit(scene, requested(args),
                                      HALF_FORMAT if transparent else COLOR_FORMAT)
    float_pending = None
    if getattr(args, "float_image", None):
        scene.msaa = 1
        float_pending = r.render_submit(scene, FLOAT_FORMAT)

    def finish() -> Rendered:
        from wgpu_tex.api import straight_alpha
        got = pending.result()
        img = got["color"]
        if transparent:
            img = straight_alpha(img, scene.background, np.uint8)
        elif "coverage" in got:
            img = img.copy()
            img[..., 3] = 255
        float_image = float_pending.result() if float_pending is not None else None
        return Rendered(img, got, float_image, pending.plan)
    return finish


def paths(args) -> list:
    """Every file the flags name besides the image (for a batch's skip check)."""
    return [getattr(args, d) for d in ARRAY_SUFFIXES if getattr(args, d, None)]


def save_all(args, rendered: Rendered, save_image=None):
    """Save the image (``save_image(path, img)``; default the CLI's) and every extra
    output the flags name."""
    from wgpu_tex.apps.options import save
    (save_image or save)(args.output, rendered.image)
    write(args, rendered.got, rendered.float_image)


def write(args, got: dict, float_image=None):
    """Write the extra outputs the flags name from ``got`` (the renderer's outputs)."""
    for dest, name in OUTPUT_OF.items():
        path = getattr(args, dest, None)
        if path is None:
            continue
        arr = got[name]
        if Path(path).suffix.lower() == ".npy":
            save_array(path, arr)
        elif name == "depth":
            q, meta = depth_png(arr)
            _save_png(path, q)
            sidecar = Path(str(path) + ".json")
            write_text(sidecar, json.dumps(meta, indent=1))
        elif name == "normal":
            _save_png(path, np.round((np.clip(arr, -1, 1) + 1) * 127.5).astype(np.uint8))
        else:
            _save_png(path, np.round(np.clip(arr, 0, 1) * 255).astype(np.uint8))
        say(f"wrote {path} ({name})")
    if float_image is not None:
        save_array(args.float_image, float_image)
        say(f"wrote {args.float_image} (float32 image)")
