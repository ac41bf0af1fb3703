"""Raw RGB volumes (the course's headerless ``marble.rgb`` layout): uint8 (Z, Y, X, 3),
x fastest, then y, then z; voxel (i, j, k) starts at byte 3 * (i + X * (j + Y * k)).

Reading is bounded: the size (given or inferred) is checked against the file's length and
``io.limits`` (side and voxel limits) before a byte is read; only regular files are
opened; the body is read in chunks straight into the result. Writing is atomic."""
from __future__ import annotations

import numbers
import os
from pathlib import Path

import numpy as np

from wgpu_tex.errors import BadInputError
from wgpu_tex.io import limits
from wgpu_tex.io._checks import open_regular
from wgpu_tex.io.atomic import atomic_path

DEFAULT_SIZE = (128, 128, 128)
CHUNK_BYTES = 16 << 20


def _cube_side(n_bytes: int) -> int | None:
    """n when n_bytes == 3 * n**3 for a positive integer n, else None."""
    if n_bytes <= 0 or n_bytes % 3:
        return None
    voxels = n_bytes // 3
    guess = round(voxels ** (1.0 / 3.0))
    for n in (guess - 1, guess, guess + 1):
        if n > 0 and n ** 3 == voxels:
            return n
    return None


def _check_size(size, path) -> tuple[int, int, int]:
    if isinstance(size, (str, bytes)) or not hasattr(size, "__len__") or len(size) != 3:
        raise BadInputError(f"volume size must be (X, Y, Z), got {size!r}", path)
    out = []
    for s in size:
        if isinstance(s, bool) or not isinstance(s, numbers.Integral) or s <= 0:
            raise BadInputError(f"volume size must be positive integers, got {size!r}", path)
        out.append(int(s))
    return tuple(out)


def load_volume(path, size=None) -> np.ndarray:
    """Read a raw RGB volume as uint8 (Z, Y, X, 3). `size` is (X, Y, Z); when None a cube
    is inferred from the file size (3 * n**3 bytes), falling back to 128**3."""
    path = Path(path)
    with open_regular(path) as f:
        actual = os.fstat(f.fileno()).st_size
        if size is None:
            n = _cube_side(actual)
            size = (n, n, n) if n else DEFAULT_SIZE
        nx, ny, nz = _check_size(size, path)
        expected = 3 * nx * ny * nz
        if actual != expected:
            raise BadInputError(f"raw RGB volume {nx}x{ny}x{nz} needs {expected} bytes, the "
                                f"file has {actual}", path)
        limits.check_voxels(nx, ny, nz, path)
        vol = np.empty(expected, np.uint8)
        got = 0
        while got < expected:
            k = f.readinto(memoryview(vol)[got:got + CHUNK_BYTES])
            if not k:
                break
            got += k
    if got != expected:  # the file changed under us
        raise BadInputError(f"expected {expected} bytes, read {got}", path)
    return vol.reshape(nz, ny, nx, 3)


def save_volume_slabs(path, slabs) -> tuple:
    """Write uint8 (d, Y, X, 3 or 4) slabs, front to back, as one raw RGB volume
    (alpha dropped), atomically; returns the volume's (Z, Y, X)."""
    shape = None
    with atomic_path(Path(path)) as tmp, open(tmp, "wb") as f:
        for slab in slabs:
            if shape is None:
                shape = [0, *slab.shape[1:3]]
            shape[0] += slab.shape[0]
            f.write(memoryview(np.ascontiguousarray(slab[..., :3])))
    return tuple(shape or (0, 0, 0))


def save_volume(path, vol) -> None:
    """Write uint8 (Z, Y, X, 3) (alpha of 4 channels dropped) as raw bytes."""
    path = Path(path)
    arr = np.asarray(vol)
    if arr.dtype != np.uint8 or arr.ndim != 4 or arr.shape[3] not in (3, 4):
        raise BadInputError(f"expected a uint8 (Z, Y, X, 3) volume, got {arr.dtype} "
                            f"{arr.shape}", path)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        for z in range(arr.shape[0]):   # one slice at a time: no copy of the whole volume
            f.write(np.ascontiguousarray(arr[z, ..., :3]).tobytes())
