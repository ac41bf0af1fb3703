"""The command line's extra outputs: which the flags ask for, and their files.

``--depth`` (linear eye-space depth), ``--normals`` (camera-space unit normals),
``--coverage`` (per-pixel coverage) each go to ``.npy`` (float32, as rendered) or an
image; ``--ids`` (which object each pixel shows: 0 background, i + 1 for object i) to a
uint16 ``.npy`` or a 16-bit grey PNG of the same values; depth as a 16-bit PNG whose 0..65534 span near..far (65535: nothing there), with
``FILE.json`` beside it giving near, far and that convention; normals as an 8-bit PNG of
(n + 1) / 2; coverage as an 8-bit grey PNG. ``--float FILE.npy`` is the unclamped float32
image. ``--camera FILE.json`` is the image's camera: intrinsics and pose in the model
file's own frame (:func:`wgpu_tex.scene.poses.camera_of`).

Before any rendering (:func:`check_paths`): each path can be written, no two outputs are
the same file (resolved, compared as the filesystem compares names), ``--transparent``
goes to a format with alpha, the size fits the device's texture limit and the memory
the render will allocate (:func:`render_bytes`) fits ``io.limits.max_memory()``.

A set of outputs is written all or nothing (:func:`save_all`): every file is first
written to a temporary name in its folder, then, once all are complete, they are renamed
into place; if any write fails, none is renamed and the temporaries are removed.
"""
from __future__ import annotations

import contextlib
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wgpu_tex.apps.options import say
from wgpu_tex.errors import BadInputError
from wgpu_tex.io.atomic import atomic_path

ARRAY_SUFFIXES = {"depth": (".npy", ".png"), "normals": (".npy", ".png"),
                  "coverage": (".npy", ".png"), "ids": (".npy", ".png"),
                  "float_image": (".npy",)}
#: every extra file and the suffixes it may have: the arrays, and the camera's JSON
SUFFIXES = {**ARRAY_SUFFIXES, "camera": (".json",)}
FLAGS = {"depth": "--depth", "normals": "--normals", "coverage": "--coverage",
         "ids": "--ids", "float_image": "--float", "camera": "--camera"}
OUTPUT_OF = {"depth": "depth", "normals": "normal", "coverage": "coverage", "ids": "ids"}


def check_paths(args):
    """Refuse, before any rendering, outputs that cannot be written as asked: a suffix
    that cannot hold one, a path the one output check refuses (io.atomic), two outputs
    that are the same file, ``--transparent`` to a format without alpha, a size over the
    texture limit or the memory budget (:func:`check_size`)."""
    from wgpu_tex.io.atomic import check_output_path
    for dest, suffixes in SUFFIXES.items():
        path = getattr(args, dest, None)
        if path is None:
            continue
        if Path(path).suffix.lower() not in suffixes:
            raise BadInputError(f"{FLAGS[dest]} must end in {' or '.join(suffixes)}", path)
        check_output_path(path, suffixes, FLAGS[dest])
    check_distinct(args)
    check_alpha(args)
    check_size(args)


def _named_outputs(args) -> list[tuple[str, str]]:
    """(flag, path) of every file the flags name: the image, the extras, a depth PNG's
    FILE.json sidecar."""
    out = []
    if getattr(args, "output", None):
        out.append(("-o/--output", str(args.output)))
    for dest in SUFFIXES:
        path = getattr(args, dest, None)
        if path:
            out.append((FLAGS[dest], str(path)))
            if dest == "depth" and Path(path).suffix.lower() == ".png":
                out.append((f"{FLAGS[dest]}'s sidecar", str(path) + ".json"))
    return out


def _case_insensitive(folder: Path) -> bool:
    """Whether the filesystem holding ``folder`` compares names without case (probed: a
    temporary file's name, case swapped, found or not)."""
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".wgpu-tex-Case.", suffix=".probe")
    except OSError:
        return False
    os.close(fd)
    try:
        probe = Path(name)
        return os.path.exists(probe.parent / probe.name.swapcase())
    finally:
        with contextlib.suppress(OSError):
            os.unlink(name)


def same_file(a, b) -> bool:
    """Whether paths ``a`` and ``b`` name one file: both existing and the same inode, or
    resolved to the same folder with names the filesystem takes as equal (case compared
    as it compares)."""
    a, b = Path(a), Path(b)
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    ra, rb = a.resolve(), b.resolve()
    if ra == rb:
        return True
    if ra.name.lower() != rb.name.lower():
        return False
    try:
        same_folder = os.path.samefile(ra.parent, rb.parent)
    except OSError:
        same_folder = ra.parent == rb.parent
    return same_folder and _case_insensitive(ra.parent)


def check_distinct(args) -> None:
    """Refuse two outputs that are one file (the last written would be all that is
    left), naming both flags."""
    named = _named_outputs(args)
    for i, (flag_a, path_a) in enumerate(named):
        for flag_b, path_b in named[i + 1:]:
            if same_file(path_a, path_b):
                raise BadInputError(f"{flag_a} and {flag_b} name the same file: give each "
                                    "output its own path", path_b)


def check_alpha(args) -> None:
    """--transparent needs an image format that keeps alpha."""
    from wgpu_tex.io.images import ALPHA_SUFFIXES
    output = getattr(args, "output", None)
    if not getattr(args, "transparent", False) or output is None:
        return
    suffix = Path(output).suffix.lower()
    if suffix not in ALPHA_SUFFIXES:
        raise BadInputError(f"--transparent needs an image format with alpha "
                            f"({', '.join(ALPHA_SUFFIXES)}; or --coverage FILE.npy for the "
                            f"alpha alone): {suffix or 'no suffix'} has none", output)


def render_bytes(size, msaa: int = 4, outputs=("color",), transparent: bool = False,
                 float_image: bool = False) -> int:
    """The host memory a render of ``size`` (W, H) allocates, estimated per pixel from
    what it makes (measured at 2048^2 on lavapipe, whose GPU memory is host memory):
    the colour target (x msaa), the depth target (x msaa), the resolved colour (msaa >
    1), the readback buffer, the host image and its encoding; straight alpha's float64
    arithmetic (``transparent``: half-float colour); the coverage image; the aux pass
    (rgba32float target, depth, readback, host copy) with the depth and normals images
    and their PNG conversion; the ``--float`` render (msaa 1, rgba32float)."""
    w, h = (int(s) for s in size)
    c = 8 if transparent else 4
    per = c * msaa + 4 * msaa + (c if msaa > 1 else 0) + 3 * c
    if transparent:
        per += 150
    if "coverage" in outputs:
        per += 12
    if "depth" in outputs or "normal" in outputs:
        per += 52 + (20 if "depth" in outputs else 0) + (36 if "normal" in outputs else 0)
    if float_image:
        per += 52
    if "ids" in outputs:       # rgba16uint target, its depth, readback, host copy, uint16
        per += 8 + 4 + 8 + 8 + 2 + 2
    return w * h * per


def check_render_size(size, msaa: int = 4, outputs=("color",), transparent: bool = False,
                      float_image: bool = False, flag: str = "--size") -> None:
    """Refuse, before anything is allocated, a render of ``size`` over the device's 2D
    texture limit or the memory budget (io.limits)."""
    from wgpu_tex.io import limits
    w, h = (int(s) for s in size)
    limits.check_texture_size(w, h, flag, hint="no device can render larger")
    limits.check_memory(render_bytes((w, h), msaa, outputs, transparent, float_image),
                        f"{flag} {w}x{h} with msaa {msaa} ({', '.join(outputs)}"
                        f"{', --float' if float_image else ''})")


def check_size(args) -> None:
    """:func:`check_render_size` for what the flags ask for."""
    size = getattr(args, "size", None)
    if size is None or getattr(args, "tile_side", None):   # tiled: apps.tiles checked a tile
        return
    check_render_size(size, getattr(args, "msaa", 4) or 4, requested(args),
                      bool(getattr(args, "transparent", False)),
                      bool(getattr(args, "float_image", None)))


def requested(args) -> tuple:
    """The renderer outputs the flags ask for: color, plus coverage (``--transparent``,
    ``--coverage``), depth, normal."""
    out = ["color"]
    if getattr(args, "transparent", False) or getattr(args, "coverage", None):
        out.append("coverage")
    for dest in ("depth", "normals", "ids"):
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
    --transparent), the renderer's outputs, the float image (--float), the plan, the
    camera (--camera: :func:`wgpu_tex.scene.poses.camera_of`)."""

    image: np.ndarray
    got: dict
    float_image: np.ndarray | None
    plan: object
    camera: dict | None = None


def render(args, scene, r) -> Rendered:
    """Render ``scene`` with ``r`` producing what the flags ask for (the CLI's render and
    scene commands, and each batch job)."""
    return render_submit(args, scene, r)()


def render_submit(args, scene, r):
    """:func:`render` up to the GPU submit: returns a function that waits for the frame
    (and the ``--float`` one) and gives the :class:`Rendered` (a batch encodes the next
    job in between)."""
    from wgpu_tex.gpu.renderer import COLOR_FORMAT, FLOAT_FORMAT, HALF_FORMAT
    camera = None
    if getattr(args, "camera", None):        # the scene as this frame draws it
        from wgpu_tex.scene.poses import camera_of
        camera = camera_of(scene)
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
        return Rendered(img, got, float_image, pending.plan, camera)
    return finish


def paths(args) -> list:
    """Every file the flags name besides the image (for a batch's skip check)."""
    return [getattr(args, d) for d in SUFFIXES if getattr(args, d, None)]


def save_all(args, rendered: Rendered, save_image=None):
    """Save the image and every extra output the flags name, all or nothing: each is
    written to a temporary file first; once all are written they are renamed into place;
    if any write fails none is renamed and the temporaries are removed. ``save_image``:
    the caller's writer of the image (``save_image(path, img)``, called once every
    temporary is written, before the renames); default (or ``io.save_image``): the
    image is one of the temporaries."""
    from wgpu_tex.io import images
    from wgpu_tex.apps import options
    standard = save_image is None or save_image in (images.save_image, options.save)
    if standard:
        images.check_image_suffix(args.output)
    writes = []
    if standard:
        writes.append((args.output, lambda tmp: images.write_image(tmp, rendered.image,
                                                                   args.output)))
    writes += _extra_writes(args, rendered.got, rendered.float_image, rendered.camera)
    _write_all(writes, then=None if standard else
               (lambda: save_image(args.output, rendered.image)))
    if standard:
        img = rendered.image
        say(f"wrote {args.output} ({img.shape[1]}x{img.shape[0]})")
    _say_extras(args, rendered.float_image)


def _write_all(writes, then=None) -> None:
    """Write each (path, write(tmp)) to a temporary next to its path; when every one
    (and ``then()``) succeeded, rename them all into place; else remove them all."""
    with contextlib.ExitStack() as stack:
        for path, fn in writes:
            tmp = stack.enter_context(atomic_path(path))
            fn(tmp)
        if then is not None:
            then()
    # leaving the stack without an error renames every temporary (io.atomic.atomic_path)


def _extra_writes(args, got: dict, float_image=None, camera=None) -> list:
    """(path, write(tmp)) for every extra output the flags name, from ``got`` (and
    ``camera``, the --camera dict)."""
    writes = []
    for dest, name in OUTPUT_OF.items():
        path = getattr(args, dest, None)
        if path is None:
            continue
        arr = got[name]
        if Path(path).suffix.lower() == ".npy":
            writes.append((path, lambda tmp, arr=arr: _npy(tmp, arr)))
        elif name == "depth":
            q, meta = depth_png(arr)
            writes.append((path, lambda tmp, q=q: _png(tmp, q)))
            text = json.dumps(meta, indent=1).encode("utf-8")
            writes.append((Path(str(path) + ".json"), lambda tmp, t=text: tmp.write_bytes(t)))
        elif name == "ids":               # 16-bit grey: the ids as they are
            writes.append((path, lambda tmp, arr=arr: _png(tmp, np.ascontiguousarray(arr, np.uint16))))
        elif name == "normal":
            img = np.round((np.clip(arr, -1, 1) + 1) * 127.5).astype(np.uint8)
            writes.append((path, lambda tmp, img=img: _png(tmp, img)))
        else:
            img = np.round(np.clip(arr, 0, 1) * 255).astype(np.uint8)
            writes.append((path, lambda tmp, img=img: _png(tmp, img)))
    if float_image is not None:
        writes.append((args.float_image, lambda tmp: _npy(tmp, float_image)))
    if getattr(args, "camera", None):
        if camera is None:
            raise BadInputError("--camera: this render has no camera to write")
        from wgpu_tex.scene.poses import camera_json
        text = camera_json(camera)
        writes.append((args.camera, lambda tmp, t=text: tmp.write_bytes(t)))
    return writes


def _npy(tmp, arr) -> None:
    np.save(tmp, arr, allow_pickle=False)


def _png(tmp, img) -> None:
    import imageio.v3 as iio
    iio.imwrite(tmp, img, extension=".png")


def _say_extras(args, float_image=None) -> None:
    for dest, name in OUTPUT_OF.items():
        path = getattr(args, dest, None)
        if path is not None:
            say(f"wrote {path} ({name})")
    if float_image is not None:
        say(f"wrote {args.float_image} (float32 image)")
    if getattr(args, "camera", None):
        say(f"wrote {args.camera} (camera)")


def write(args, got: dict, float_image=None, camera=None):
    """Write the extra outputs the flags name from ``got`` (the renderer's outputs) and
    ``camera``, all or nothing."""
    _write_all(_extra_writes(args, got, float_image, camera))
    _say_extras(args, float_image)
