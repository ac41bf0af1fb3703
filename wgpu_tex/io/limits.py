"""The input limits, decided once and checked against headers before any body is read.

- Images: at most ``max_pixels()`` pixels (default 8192 x 8192 = 67,108,864, the largest
  2D texture the default WebGPU limits allow, below Pillow's decompression-bomb limit of
  89,478,485); ``WGPU_TEX_MAX_PIXELS`` (or ``wgpu-tex --max-pixels``) raises or lowers it.
  An image file larger than ``MAX_IMAGE_BYTES`` is refused before it is opened.
- Volumes: each side at most ``MAX_VOLUME_SIDE`` (2048, WebGPU's default
  max-texture-dimension-3d) and at most ``max_voxels()`` voxels: the memory available now
  divided by ``BYTES_PER_VOXEL`` (the peak of reading, padding to RGBA, the mip chain and
  the upload), capped at 1024^3; ``WGPU_TEX_MAX_VOXELS`` overrides it.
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
