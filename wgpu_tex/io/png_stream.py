"""A PNG written a band of rows at a time (8-bit RGBA or RGB, no interlace), so that an
image larger than memory allows is never whole in memory: the rows are filtered (type 0,
none) and deflated as they come, one IDAT chunk per band. Written atomically
(io.atomic): the file appears complete or not at all."""
from __future__ import annotations

import contextlib
import struct
import zlib

import numpy as np

from wgpu_tex.io.atomic import atomic_path

SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _chunk(kind: bytes, data: bytes) -> bytes:
    return (struct.pack(">I", len(data)) + kind + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))


class PngRows:
    """Feed :meth:`write` bands of rows, top to bottom, uint8 (rows, width, channels)."""

    def __init__(self, f, width: int, height: int, channels: int = 4, level: int = 6):
        if channels not in (3, 4):
            raise ValueError("channels must be 3 (RGB) or 4 (RGBA)")
        self.f, self.width, self.height, self.channels = f, int(width), int(height), channels
        self.rows = 0
        self._z = zlib.compressobj(level)
        colour_type = 6 if channels == 4 else 2
        f.write(SIGNATURE)
        f.write(_chunk(b"IHDR", struct.pack(">IIBBBBB", self.width, self.height, 8,
                                            colour_type, 0, 0, 0)))

    def write(self, band: np.ndarray) -> None:
        band = np.ascontiguousarray(band, dtype=np.uint8)
        if band.ndim != 3 or band.shape[1:] != (self.width, self.channels):
            raise ValueError(f"a band must be (rows, {self.width}, {self.channels}), "
                             f"got {band.shape}")
        if self.rows + len(band) > self.height:
            raise ValueError("more rows than the image's height")
        rows = np.zeros((len(band), 1 + self.width * self.channels), np.uint8)
        rows[:, 1:] = band.reshape(len(band), -1)       # filter byte 0: none
        data = self._z.compress(rows.tobytes())
        if data:
            self.f.write(_chunk(b"IDAT", data))
        self.rows += len(band)

    def close(self) -> None:
        if self.rows != self.height:
            raise ValueError(f"{self.rows} rows written of {self.height}")
        self.f.write(_chunk(b"IDAT", self._z.flush()))
        self.f.write(_chunk(b"IEND", b""))


@contextlib.contextmanager
def png_rows(path, width: int, height: int, channels: int = 4):
    """A :class:`PngRows` writing ``path`` atomically: the file is replaced when the block
    ends with every row written, and left untouched when it raises."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        writer = PngRows(f, width, height, channels)
        yield writer
        writer.close()
