"""The input limits, decided once and checked against headers before any body is read.

- Images: at most ``max_pixels()`` pixels (default 8192 x 8192 = 67,108,864, the largest
  2D texture the default WebGPU limits allow, below Pillow's decompression-bomb limit of
  89,478,485); ``WGPU_TEX_MAX_PIXELS`` (or ``wgpu-tex --max-pixels``) raises or lowers it.
  An image file larger than ``MAX_IMAGE_BYTES`` is refused before it is opened.
- Volumes: each side at most ``MAX_VOLUME_SIDE`` (2048, WebGPU's default
  max-texture-dimension-3d) and at most ``max_voxels()`` voxels: the memory available now
  divided by ``BYTES_PER_VOXEL`` (the peak of reading, padding to RGBA, the mip chain and
  the upload), capped at 1024^3; ``WGPU_TEX_MAX_VOXELS`` overrides it.
- Texture sides: ``texture_limit("2d"|"3d")``, the device's max texture dimension when a
  device already exists in this process (none is created to ask), else the documented
  constants ``MAX_TEXTURE_2D`` (16384, what the adapters we run on report; a device with
  a smaller limit still refuses at creation) and ``MAX_VOLUME_SIDE``.
- Host memory: the images and volumes a command will allocate (render targets, readback,
  decoded images, kept frames) are estimated before any is allocated and refused above
  ``max_memory()`` bytes (default ``DEFAULT_MAX_MEMORY``, 1 GiB);
  ``WGPU_TEX_MAX_MEMORY`` (or ``wgpu-tex --max-memory``) raises or lowers it, in bytes
  or with a K/M/G/T suffix (powers of 1024).
"""
from __future__ import annotations

import os

from wgpu_tex.errors import BadInputError

DEFAULT_MAX_PIXELS = 8192 * 8192
MAX_IMAGE_BYTES = 1 << 30
MAX_VOLUME_SIDE = 2048
BYTES_PER_VOXEL = 16            # loading and drawing a volume (measured: bench/stress_report.md)
GENERATE_BYTES_PER_VOXEL = 80   # generating the procedural marble (measured: 76)
VOXEL_CAP = 1024 ** 3
MAX_TEXTURE_2D = 16384
DEFAULT_MAX_MEMORY = 1 << 30
MEMORY_HINT = "raise it with --max-memory or WGPU_TEX_MAX_MEMORY"
DECODE_BYTES_PER_PIXEL = 12     # Pillow's raster, the RGBA array, one conversion (x 4 bytes)
_UNITS = {"": 1, "b": 1, "k": 1 << 10, "kb": 1 << 10, "kib": 1 << 10, "m": 1 << 20,
          "mb": 1 << 20, "mib": 1 << 20, "g": 1 << 30, "gb": 1 << 30, "gib": 1 << 30,
          "t": 1 << 40, "tb": 1 << 40, "tib": 1 << 40}


def _env_int(name: str, default: int) -> int:
    text = os.environ.get(name, "").strip()
    if not text:
        return default
    try:
        value = int(float(text)) if text.lower() not in ("inf", "nan") else -1
    except ValueError:
        value = -1
    if value < 1:
        raise BadInputError(f"{name} must be a positive number, got {text!r}")
    return value


def parse_bytes(text: str) -> int:
    """A byte count: a whole or decimal number, optionally with a K/M/G/T suffix (KiB,
    MiB, ...: powers of 1024); ValueError when it is not a positive count."""
    import math
    import re
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([A-Za-z]*)\s*", str(text))
    if not m or m.group(2).lower() not in _UNITS:
        raise ValueError(f"expected a number of bytes such as 1073741824, 512M or 2G, "
                         f"got {text!r}")
    value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if not math.isfinite(value) or value < 1:
        raise ValueError(f"expected a positive number of bytes, got {text!r}")
    return int(value)


def env_bytes(name: str, default: int) -> int:
    """A byte count from environment variable ``name`` (512M, 2G, ...), ``default`` when
    it is unset or empty; a bad value is refused naming the variable."""
    text = os.environ.get(name, "").strip()
    if not text:
        return default
    try:
        return parse_bytes(text)
    except ValueError as exc:
        raise BadInputError(f"{name}: {exc}") from None


def max_memory() -> int:
    """The host memory (bytes) a command may allocate for its images and volumes."""
    return env_bytes("WGPU_TEX_MAX_MEMORY", DEFAULT_MAX_MEMORY)


def show_bytes(n: int) -> str:
    """``n`` bytes for a message: '1.0 GiB (1073741824 bytes)'."""
    for unit, size in (("TiB", 1 << 40), ("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            return f"{n / size:.1f} {unit} ({n} bytes)"
    return f"{n} bytes"


def check_memory(nbytes: int, what: str, path=None, position: str | None = None) -> None:
    """Refuse ``what`` (e.g. "a 16384x16384 render with msaa 1") when it would allocate
    more than ``max_memory()`` bytes of host memory (``nbytes``: the estimate)."""
    limit = max_memory()
    if nbytes > limit:
        raise BadInputError(f"{what} needs about {show_bytes(nbytes)} of memory, more than "
                            f"the limit of {show_bytes(limit)} ({MEMORY_HINT})", path, position)


def texture_limit(dimension: str = "2d") -> int:
    """The largest texture side for ``dimension`` ("2d" or "3d"): this process's device's
    limit when one exists already (no device is created to ask), else MAX_TEXTURE_2D /
    MAX_VOLUME_SIDE."""
    default = MAX_TEXTURE_2D if dimension == "2d" else MAX_VOLUME_SIDE
    import sys
    device = sys.modules.get("wgpu_tex.gpu.device")
    gpu = getattr(device, "_gpu", None) if device is not None else None
    if gpu is None:
        return default
    try:
        return int(dict(gpu.device.limits).get(f"max-texture-dimension-{dimension}", default))
    except Exception:  # a device without readable limits: the documented constant
        return default


def check_texture_size(width: int, height: int, what: str = "image", path=None,
                       position: str | None = None, hint: str = "") -> None:
    """Refuse a 2D image with a side over ``texture_limit("2d")`` (``hint``: how to fix)."""
    lim = texture_limit("2d")
    if max(width, height) > lim:
        raise BadInputError(f"{what} is {width}x{height}: each side must be at most {lim} "
                            f"(the device's 2D texture limit{'; ' + hint if hint else ''})",
                            path, position)


def check_image_header(width: int, height: int, path=None, position: str | None = None,
                       max_side: int | None = -1) -> None:
    """Every check an image's header allows before its body is decoded: the pixel limit,
    the side limit (``max_side``; -1: ``texture_limit("2d")``, None: no side limit) and
    the memory the decoded image takes."""
    check_pixels(width, height, path, position)
    lim = texture_limit("2d") if max_side == -1 else max_side
    if lim is not None and max(width, height) > lim:
        raise BadInputError(f"image is {width}x{height}: each side must be at most {lim} "
                            "(the device's 2D texture limit)", path, position)
    check_memory(width * height * DECODE_BYTES_PER_PIXEL,
                 f"decoding a {width}x{height} image", path, position)


def max_pixels() -> int:
    """The largest image (width * height) any loader decodes."""
    return _env_int("WGPU_TEX_MAX_PIXELS", DEFAULT_MAX_PIXELS)


def available_memory() -> int:
    """Bytes of memory available to this process now (psutil; sysconf as a fallback)."""
    try:
        import psutil
        return int(psutil.virtual_memory().available)
    except Exception:  # psutil missing or unsupported here
        try:
            return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            return 4 << 30


def max_voxels(bytes_per_voxel: int = BYTES_PER_VOXEL) -> int:
    """The largest volume (X * Y * Z) loaded (or generated, with its cost per voxel),
    from the memory available now."""
    default = max(1, min(VOXEL_CAP, available_memory() // bytes_per_voxel))
    return _env_int("WGPU_TEX_MAX_VOXELS", default)


def check_pixels(width: int, height: int, path=None, position: str | None = None) -> None:
    """Refuse an image whose header says it is larger than ``max_pixels()``."""
    limit = max_pixels()
    if width * height > limit:
        raise BadInputError(
            f"image is {width}x{height} = {width * height} pixels, more than the limit of "
            f"{limit} (raise it with WGPU_TEX_MAX_PIXELS or --max-pixels)", path, position)


def check_voxels(nx: int, ny: int, nz: int, path=None,
                 bytes_per_voxel: int = BYTES_PER_VOXEL) -> None:
    """Refuse a volume larger than the side limit or ``max_voxels()``."""
    if max(nx, ny, nz) > MAX_VOLUME_SIDE:
        raise BadInputError(f"volume {nx}x{ny}x{nz}: each side must be at most "
                            f"{MAX_VOLUME_SIDE} (the 3D texture limit)", path)
    limit = max_voxels(bytes_per_voxel)
    if nx * ny * nz > limit:
        raise BadInputError(
            f"volume {nx}x{ny}x{nz} = {nx * ny * nz} voxels, more than the limit of {limit} "
            f"(from the memory available; WGPU_TEX_MAX_VOXELS overrides)", path)
