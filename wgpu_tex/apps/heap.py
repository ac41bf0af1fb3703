"""The command line's heap policy: big blocks are mapped on their own, so freeing them
gives their memory back to the system.

glibc's malloc starts by mapping every block of 128 KiB or more on its own, then raises
that threshold to the size of each such block freed (up to 32 MiB), and trims a heap only
when twice that is free at its top. A render frees many arrays of a few MiB to a few tens
of MiB while it loads and prepares a model (the file's bytes, trimesh's arrays, the
preparation's temporaries), so from then on blocks of that size come from the heaps, and
what they free stays counted in the process's memory while lavapipe makes its device
memory, its staging copies and its binned triangles beside them. A fixed threshold of
:data:`MAP_THRESHOLD` keeps blocks of that size or more out of the heaps: measured on
llvmpipe at 1 M triangles, 60 MiB less peak RSS (bench/scale.md); smaller blocks stay in
the heaps, where reusing them costs no page faults.

Only the ``wgpu-tex`` command sets it (the process is its own); the library leaves an
embedding program's heap alone. ``WGPU_TEX_MAP_THRESHOLD=0`` keeps glibc's own policy;
another value sets the threshold in bytes. Elsewhere than glibc (musl, macOS, Windows)
this does nothing.
"""
from __future__ import annotations

import ctypes
import os
import sys

MAP_THRESHOLD = 4 << 20          # bytes: blocks this big or bigger are mapped on their own
THRESHOLD_ENV = "WGPU_TEX_MAP_THRESHOLD"
_M_MMAP_THRESHOLD = -3           # glibc's mallopt parameter (malloc.h)


def map_big_blocks(threshold: int | None = None) -> int:
    """Set glibc's mmap threshold to ``threshold`` bytes (default: ``WGPU_TEX_MAP_THRESHOLD``
    or :data:`MAP_THRESHOLD`); returns the threshold set, or 0 when nothing was (turned
    off, or not glibc)."""
    if threshold is None:
        raw = os.environ.get(THRESHOLD_ENV, "").strip()
        try:
            threshold = int(raw) if raw else MAP_THRESHOLD
        except ValueError:
            raise ValueError(f"{THRESHOLD_ENV} must be a number of bytes (0: glibc's own "
                             f"policy), not {raw!r}") from None
    if threshold <= 0 or not sys.platform.startswith("linux"):
        return 0
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):     # not glibc: musl has no mallopt
        return 0
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return threshold if mallopt(_M_MMAP_THRESHOLD, int(threshold)) == 1 else 0
