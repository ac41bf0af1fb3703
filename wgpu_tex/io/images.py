"""Image files: decoding through Pillow, with our own PPM/PGM header check and writer.

Arrays are uint8 (H, W, 3) or (H, W, 4) with row 0 = the first row stored in the file =
the TOP of the image (no vertical flip here; whoever uploads to a texture decides).

Reading is bounded (``io.limits``): the header's width x height is checked against the
pixel limit, the device's texture side limit and the memory budget before the body is
decoded (Pillow opens lazily: ``im.size`` is read before ``load()``), only regular files are opened, a PPM is read
only as far as its header says. Pillow modes are converted to RGB(A) by Pillow (CMYK,
YCbCr, LAB, palettes with transparency, 16-bit and float greys scaled). EXIF orientation
is applied, for every use, textures and sphere maps alike: an image is read as viewers
show it (a probe photographed with the camera on its side comes out upright).

Writing is atomic (``io.atomic``); JPEG and BMP get RGB (alpha dropped; ``ALPHA_SUFFIXES``
are the formats that keep it). ``write_image`` encodes to a path as given (a temporary
of ``atomic_path``: a set of outputs written all or nothing)."""
from __future__ import annotations

import io
import os
import re
from pathlib import Path

import numpy as np

from wgpu_tex.errors import BadInputError
from wgpu_tex.io import limits
from wgpu_tex.io._checks import open_regular, show_token as _show
from wgpu_tex.io.atomic import atomic_path, write_bytes

PNM_SUFFIXES = (".ppm", ".pgm", ".pnm")
_WS = b" \t\n\r\x0b\x0c"
_DIGITS = re.compile(rb"[0-9]+")
_CHANNELS = {b"P6": 3, b"P5": 1, b"P3": 3, b"P2": 1}
HEADER_BYTES = 1 << 16   # a PNM header (with its comments) longer than this is refused
ASCII_BYTES_PER_SAMPLE = 16  # P3/P2: read at most this many bytes per sample


def _header_token(path: Path, data: bytes, pos: int, what: str) -> tuple[int, int, int]:
    """Skip whitespace and '#' comments, read one decimal token: (value, start, end)."""
    n = len(data)
    while pos < n:
        if data[pos] in _WS:
            pos += 1
        elif data[pos] == ord("#"):
            end = data.find(b"\n", pos)
            pos = n if end < 0 else end + 1
        else:
            break
    if pos >= n:
        if n >= HEADER_BYTES:
            raise BadInputError(f"header longer than {HEADER_BYTES} bytes", path, f"byte {pos}")
        raise BadInputError(f"missing {what} (end of file in the header)", path, f"byte {pos}")
    start = pos
    while pos < n and data[pos] not in _WS and data[pos] != ord("#"):
        pos += 1
    tok = data[start:pos]
    if tok.startswith(b"-") and _DIGITS.fullmatch(tok[1:]):
        raise BadInputError(f"{what} {tok.decode()} is negative", path, f"byte {start}")
    if not _DIGITS.fullmatch(tok):
        raise BadInputError(f"{what} '{_show(tok)}' is not a decimal integer", path,
                            f"byte {start}")
    if len(tok) > 18:
        raise BadInputError(f"{what} {_show(tok)}... is absurdly large", path,
                            f"byte {start}")
    return int(tok), start, pos


def read_ppm(path, max_side: int | None = -1) -> np.ndarray:
    """Read a PPM/PGM file (P6, P5, P3, P2; maxval 1..65535, 16-bit big-endian) as uint8
    (H, W, 3), grey expanded to RGB, scaled to 0..255. Row 0 is the top of the image.
    Bytes after the raster are ignored (and not read); the header's size is checked
    against the limits before the raster is read (``max_side``: as :func:`load_image`)."""
    path = Path(path)
    with open_regular(path) as f:
        return _read_pnm(path, f, max_side)


def _read_pnm(path: Path, f, max_side: int | None = -1) -> np.ndarray:
    """Our header check (limits, byte-precise messages), then Pillow decodes the raster."""
    data = f.read(HEADER_BYTES)
    magic = data[:2]
    if magic not in _CHANNELS:
        raise BadInputError(f"bad magic {magic!r}: expected one of P6 P5 P3 P2", path,
                            "byte 0")
    channels = _CHANNELS[magic]
    if len(data) > 2 and data[2] not in _WS and data[2] != ord("#"):
        raise BadInputError(f"bad magic {data[:3]!r}: no whitespace after {magic.decode()}",
                            path, "byte 0")
    width, width_at, pos = _header_token(path, data, 2, "width")
    if width == 0:
        raise BadInputError("width is zero", path, f"byte {width_at}")
    height, start, pos = _header_token(path, data, pos, "height")
    if height == 0:
        raise BadInputError("height is zero", path, f"byte {start}")
    limits.check_image_header(width, height, path, f"byte {width_at}", max_side)
    maxval, start, pos = _header_token(path, data, pos, "maxval")
    if not 1 <= maxval <= 65535:
        raise BadInputError(f"maxval {maxval} outside 1..65535", path, f"byte {start}")
    if pos >= len(data) or data[pos] not in _WS:
        raise BadInputError("expected one whitespace byte after maxval", path, f"byte {pos}")
    pos += 1
    n_samples = width * height * channels  # Python int: compared before any allocation
    binary = magic in (b"P6", b"P5")
    per = (1 if maxval < 256 else 2) if binary else ASCII_BYTES_PER_SAMPLE
    data += f.read(max(0, pos + n_samples * per - len(data)))
    if binary:
        raster = _binary_raster(path, data, pos, n_samples, maxval)
    else:
        raster = _ascii_raster(path, data, pos, n_samples)
    # Pillow sees a canonical header (the file's comments and spacing were checked above)
    canonical = b"%s\n%d %d\n%d\n" % (magic, width, height, maxval)
    try:
        img = _decode(path, io.BytesIO(canonical + raster), max_side)
    except Exception as exc:    # the raster was checked above, except a plain one's samples
        if binary:
            raise BadInputError(f"cannot read image: {type(exc).__name__}: {exc}", path,
                                f"byte {pos}") from exc
        raise _ascii_sample_error(path, data, pos, n_samples, maxval, exc) from exc
    return _to_uint8(img, path)[:, :, :3]


def _binary_raster(path, data, pos, n_samples, maxval) -> bytes:
    """The raster's bytes, after the checks Pillow does not make: the length, and samples
    above maxval (Pillow clamps them)."""
    width = 1 if maxval < 256 else 2
    expected = n_samples * width
    available = len(data) - pos
    if available < expected:
        raise BadInputError(f"truncated raster: expected {expected} bytes, {available} "
                            "available", path, f"byte {pos}")
    if maxval not in (255, 65535):
        values = np.frombuffer(data, dtype=np.uint8 if width == 1 else np.dtype(">u2"),
                               count=n_samples, offset=pos)
        over = values > maxval
        if over.any():
            k = int(np.argmax(over))
            raise BadInputError(f"sample {values[k]} exceeds maxval {maxval}", path,
                                f"byte {pos + k * width}")
    return data[pos:pos + expected]


def _ascii_raster(path, data, pos, n_samples) -> bytes:
    """The plain raster's bytes (read at most ASCII_BYTES_PER_SAMPLE per sample)."""
    rest = data[pos:]
    if 2 * n_samples - 1 > len(rest):  # each sample: a digit, and separators between
        raise BadInputError(f"truncated raster: {n_samples} samples cannot fit in "
                            f"{len(rest)} bytes", path, f"byte {pos}")
    return rest


def _ascii_sample_error(path, data, pos, n_samples, maxval, exc) -> BadInputError:
    """Pillow refused a plain raster (its message names no byte): find the first sample it
    could not take, or count the samples there are."""
    found = 0
    for found, m in enumerate(re.finditer(rb"\S+", data[pos:]), 1):
        tok, where = m.group(), f"byte {pos + m.start()}"
        if not _DIGITS.fullmatch(tok):
            return BadInputError(f"sample '{_show(tok)}' is not a decimal integer", path,
                                 where)
        if len(tok) > 6 or int(tok) > maxval:
            return BadInputError(f"sample {_show(tok)} exceeds maxval {maxval}", path, where)
        if found == n_samples:
            break
    if found < n_samples:
        return BadInputError(f"truncated raster: expected {n_samples} samples, found "
                             f"{found}", path, f"byte {len(data)}")
    return BadInputError(f"cannot read raster: {exc}", path, f"byte {pos}")


def write_ppm(path, rgb, binary: bool = True) -> None:
    """Write uint8 (H, W, 3) (alpha of (H, W, 4) dropped; (H, W) grey expanded) as P6, or
    P3 when binary=False, maxval 255. Row 0 is written first (the top)."""
    path = Path(path)
    arr = _as_rgb(rgb)
    h, w = arr.shape[:2]
    if binary:
        write_bytes(path, b"P6\n%d %d\n255\n" % (w, h) + arr.tobytes())
        return
    flat = arr.reshape(-1).tolist()
    lines = [" ".join(map(str, flat[i:i + 15])) for i in range(0, len(flat), 15)]
    write_bytes(path, (f"P3\n{w} {h}\n255\n" + "\n".join(lines) + "\n").encode("ascii"))


def _as_rgb(rgb) -> np.ndarray:
    arr = np.asarray(rgb)
    if arr.dtype != np.uint8:
        raise BadInputError(f"expected a uint8 image, got dtype {arr.dtype}")
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[2] not in (1, 3, 4) or 0 in arr.shape:
        raise BadInputError(f"expected an (H, W, 3) image, got shape {arr.shape}")
    if arr.shape[2] == 1:
        arr = np.repeat(arr, 3, axis=2)
    return np.ascontiguousarray(arr[:, :, :3])


def _to_uint8(img: np.ndarray, path: Path) -> np.ndarray:
    if img.dtype == np.bool_:
        img = img.astype(np.uint8) * 255
    elif img.dtype == np.uint16:
        img = ((img.astype(np.uint32) * 510 + 65535) // 131070).astype(np.uint8)
    elif img.dtype.kind == "f":
        img = np.rint(np.clip(np.nan_to_num(img), 0.0, 1.0) * 255).astype(np.uint8)
    elif img.dtype != np.uint8:
        info = np.iinfo(img.dtype)
        if info.min < 0 or info.max > 2**32:
            raise BadInputError(f"unsupported pixel type {img.dtype}", path)
        img = (np.clip(img, 0, info.max).astype(np.float64) * 255 / info.max).round()
        img = img.astype(np.uint8)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.ndim != 3 or img.shape[2] not in (1, 2, 3, 4):
        raise BadInputError(f"unsupported image shape {img.shape}", path)
    if img.shape[2] in (1, 2):  # grey (+ alpha) -> RGB (+ alpha)
        img = np.concatenate([np.repeat(img[:, :, :1], 3, axis=2), img[:, :, 1:]], axis=2)
    return np.ascontiguousarray(img)


_DIRECT = ("L", "LA", "RGB", "RGBA", "I;16", "I;16L", "I;16B", "I;16N", "F")


def _pil_array(im) -> np.ndarray:
    """A Pillow image as an array _to_uint8 understands: conversions by Pillow for the
    modes whose samples are not RGB(A) or grey (CMYK, YCbCr, LAB, HSV, P, 1, ...)."""
    mode = im.mode
    if mode == "I":     # 32-bit integer grey: by convention 16-bit data (TIFF, PNG)
        return np.clip(np.asarray(im), 0, 65535).astype(np.uint16)
    if mode in _DIRECT:
        return np.asarray(im)
    if mode in ("P", "PA", "RGBa", "La") and (mode != "P" or "transparency" in im.info):
        return np.asarray(im.convert("RGBA"))
    if mode == "1":
        return np.asarray(im.convert("L"))
    return np.asarray(im.convert("RGB"))  # CMYK, YCbCr, LAB, HSV, P, RGBX, ...


def _decode(path: Path, f, max_side: int | None = -1) -> np.ndarray:
    from PIL import Image, ImageOps

    bomb = Image.MAX_IMAGE_PIXELS
    Image.MAX_IMAGE_PIXELS = None   # our own limit is checked from the header below
    try:
        im = Image.open(f)      # lazy: the header only, the raster is decoded below
        limits.check_image_header(im.size[0], im.size[1], path, None, max_side)
        im = ImageOps.exif_transpose(im) or im
        return _pil_array(im)
    finally:
        Image.MAX_IMAGE_PIXELS = bomb


def load_image(path, max_side: int | None = -1) -> np.ndarray:
    """Load an image as uint8 (H, W, 3) or (H, W, 4), row 0 = top, EXIF orientation
    applied. PPM/PGM/PNM through read_ppm, others through Pillow (first frame of
    multi-frame files). Refused before decoding: more than ``limits.max_pixels()``
    pixels, a side over ``max_side`` (default -1: the device's 2D texture limit,
    ``limits.texture_limit``; None: any, for an image that is not a texture), more
    decoded bytes than ``limits.max_memory()``, a file (other than a PNM) over
    ``limits.MAX_IMAGE_BYTES``, anything but a regular file."""
    path = Path(path)
    pnm = path.suffix.lower() in PNM_SUFFIXES   # read only as far as its header says
    with open_regular(path, max_bytes=None if pnm else limits.MAX_IMAGE_BYTES) as f:
        if pnm:
            return _read_pnm(path, f, max_side)
        try:
            img = _decode(path, f, max_side)
        except BadInputError:
            raise
        except Exception as exc:  # pillow raises many types on bad files
            raise BadInputError(f"cannot read image: {type(exc).__name__}: {exc}",
                                path) from exc
    return _to_uint8(img, path)


SAVE_FORMATS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".bmp": "BMP",
                ".tif": "TIFF", ".tiff": "TIFF"}
IMAGE_SUFFIXES = (".png", ".ppm", ".pnm", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
ALPHA_SUFFIXES = (".png", ".tif", ".tiff")   # the image outputs that keep an alpha channel


# zlib level for PNG output, chosen by measurement (a 1024x1024 RGBA render, Pillow 13, this
# machine): level 1 encodes in ~75 ms to 499 KB, Pillow's default 6 in ~210-260 ms to
# 396 KB, 9 in ~1000 ms to 380 KB. A one-shot render spends a tenth of its time here at
# level 6; level 1 costs a quarter more disk for a third of the time.
PNG_COMPRESS_LEVEL = 1


def save_image(path, arr) -> None:
    """Save uint8 (H, W, 3|4) atomically: .ppm/.pnm via write_ppm (alpha dropped); .png
    and .tif keep alpha; .jpg/.jpeg (quality 95) and .bmp get RGB. An existing file at ``path``
    is replaced only once the new one is complete."""
    path = Path(path)
    check_image_suffix(path)
    with atomic_path(path) as tmp:
        write_image(tmp, arr, path)


def check_image_suffix(path) -> str:
    """The lower-case suffix of image output ``path``; refused when save_image cannot
    write it."""
    suffix = Path(path).suffix.lower()
    if suffix not in SAVE_FORMATS and suffix not in (".ppm", ".pnm"):
        raise BadInputError(f"image output must end in one of {', '.join(IMAGE_SUFFIXES)}",
                            path)
    return suffix


def write_image(tmp, arr, path=None) -> None:
    """Encode uint8 (H, W, 3|4) to exactly ``tmp`` (not atomically: a temporary of
    ``atomic_path``), in the format ``path``'s suffix names (default ``tmp``'s), as
    :func:`save_image` does; messages name ``path``."""
    tmp = Path(tmp)
    path = Path(path) if path is not None else tmp
    suffix = check_image_suffix(path)
    if suffix in (".ppm", ".pnm"):
        arr = _as_rgb(arr)
        h, w = arr.shape[:2]
        with open(tmp, "wb") as f:
            f.write(b"P6\n%d %d\n255\n" % (w, h))
            f.write(arr.tobytes())
        return
    from PIL import Image

    img = np.asarray(arr)
    if img.dtype != np.uint8:
        raise BadInputError(f"expected a uint8 image, got dtype {img.dtype}", path)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if not (img.ndim == 2 or (img.ndim == 3 and img.shape[2] in (3, 4))) or 0 in img.shape:
        raise BadInputError(f"expected an (H, W, 3|4) image, got shape {img.shape}", path)
    fmt = SAVE_FORMATS[suffix]
    if fmt in ("JPEG", "BMP") and img.ndim == 3:
        img = img[:, :, :3]
    options = {"quality": 95} if fmt == "JPEG" else (
        {"compress_level": PNG_COMPRESS_LEVEL} if fmt == "PNG" else {})
    try:
        Image.fromarray(np.ascontiguousarray(img)).save(tmp, format=fmt, **options)
    except OSError:
        raise
    except Exception as exc:
        raise BadInputError(f"cannot write image: {type(exc).__name__}: {exc}",
                            path) from exc
