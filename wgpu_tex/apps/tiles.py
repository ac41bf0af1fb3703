"""Tiled rendering: an image larger than the device's 2D texture limit or the memory
budget drawn as tiles, each a render of its own size whose projection is narrowed to its
pixels (Scene.tile: the camera's NDC window, wgpu_tex.scene.camera.tile_window), and
written a band of tiles at a time into a streaming PNG (wgpu_tex.io.png_stream): the host
holds one band, not the image.

``render --size 16384 -o big.png`` tiles by itself when one pass would be refused;
``--tile-size N`` tiles with N-pixel tiles whatever the size. Only the colour image tiles (no
--depth, --normals, --coverage, --transparent, --float, --camera, --max-error, --explain,
and only to a .png file): anything else over the limits is refused as before.

The tiles are the one-pass image up to rounding: WebGPU keeps a viewport inside its
target, so the tile's offset goes into the projection instead, and float32 arithmetic of
the narrowed projection moves a vertex by about 1e-7 of a pixel. A sample lying exactly on
a triangle's edge can then fall the other way: measured, 0 to 32 pixels in 65,536 of a
256 px image in 64 px tiles differ, most by 1 level of 255 (tests/test_tiles.py).
"""
from __future__ import annotations

from pathlib import Path

from wgpu_tex.apps import outputs
from wgpu_tex.errors import BadInputError
from wgpu_tex.io import limits

DEFAULT_TILE = 2048
# the largest side drawn in tiles: 65536^2 is 16 GiB of pixels, 16x the 16384^2 image
# measured at 29 s on lavapipe (bench/README.md "Scale")
MAX_TILED_SIDE = 65536


def _blocker(args) -> str | None:
    """What in ``args`` cannot be tiled (a flag), or None."""
    out = getattr(args, "output", None)
    if out in (None, "-") or Path(out).suffix.lower() != ".png":
        return "-o FILE.png"
    for dest, flag in (("transparent", "--transparent"), ("float_image", "--float"),
                       ("camera", "--camera"), ("explain", "--explain")):
        if getattr(args, dest, None):
            return flag
    if getattr(args, "max_error", None) is not None:
        return "--max-error"
    if outputs.requested(args) != ("color",):
        return "--depth, --normals or --coverage"
    return None


def band_bytes(width: int, side: int, msaa: int) -> int:
    """Host memory of one band: a tile's render, the band of rows and its PNG rows."""
    return outputs.render_bytes((side, side), msaa) + 2 * width * side * 4


def tile_side(args) -> int | None:
    """The tile side ``args`` are rendered with, or None for one pass: ``--tile-size N``, or
    ``DEFAULT_TILE`` (halved until a band fits the memory budget) when one pass would be
    refused. Refused (BadInputError) when tiling is asked for or needed and the other
    options rule it out, or no tile fits."""
    if not hasattr(args, "tile_size") or getattr(args, "size", None) is None:
        return None
    w, h = (int(s) for s in args.size)
    msaa = getattr(args, "msaa", 4) or 4
    asked = args.tile_size
    if asked is None:
        try:
            outputs.check_size(args)
            return None
        except BadInputError as one_pass:
            why = _blocker(args)
            if why is not None:
                raise one_pass from None
    else:
        why = _blocker(args)
        if why is not None:
            raise BadInputError(f"--tile-size draws the colour image alone, to a PNG file: "
                                f"not with {why}" if not why.startswith("-o") else
                                "--tile-size writes a PNG file: give -o FILE.png")
    if max(w, h) > MAX_TILED_SIDE:
        raise BadInputError(
            f"--size {w}x{h} is over {MAX_TILED_SIDE} pixels a side, the most drawn even in "
            f"tiles (its PNG would hold {w * h * 4 / 2 ** 30:.0f} GiB of pixels before "
            f"compression)")
    side = asked or min(DEFAULT_TILE, limits.texture_limit("2d"))
    if asked is None:
        while side > 64 and band_bytes(w, side, msaa) > limits.max_memory():
            side //= 2
    side = min(side, max(w, h))
    limits.check_texture_size(side, side, "--tile-size")
    limits.check_memory(band_bytes(w, side, msaa),
                        f"--size {w}x{h} in {side}-pixel tiles with msaa {msaa}")
    return side


def tiles(size, side: int):
    """The tiles (x0, y0, width, height) of an image of ``size``, by bands of rows, row 0
    at the top: a list of bands, each a list of tiles."""
    w, h = (int(s) for s in size)
    return [[(x, y, min(side, w - x), min(side, h - y)) for x in range(0, w, side)]
            for y in range(0, h, side)]


def render_png(scene, renderer, path, side: int, progress=None) -> int:
    """Render ``scene`` in ``side``-pixel tiles into the PNG ``path`` (RGBA, written a band
    at a time, atomically); the number of tiles. ``progress(done, total)`` after each."""
    import numpy as np
    from wgpu_tex.io.png_stream import png_rows
    w, h = (int(s) for s in scene.size)
    bands = tiles((w, h), side)
    total, done = sum(map(len, bands)), 0
    keep = scene.tile
    try:
        with png_rows(path, w, h, 4) as png:
            for band in bands:
                rows = np.empty((band[0][3], w, 4), np.uint8)
                for x, y, tw, th in band:
                    scene.tile = (x, y, tw, th)
                    rows[:, x:x + tw] = renderer.render(scene)
                    done += 1
                    if progress is not None:
                        progress(done, total)
                png.write(rows)
                del rows
    finally:
        scene.tile = keep
    return total
