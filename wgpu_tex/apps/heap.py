"""The command line's heap policy: while a model loads, big blocks are mapped on their
own, so freeing them gives their memory back to the system.

glibc's malloc starts by mapping every block of 128 KiB or more on its own, then raises
that threshold to the size of each such block freed (up to 32 MiB), and trims a heap only
when twice that is free at its top. A render frees many arrays of a few MiB to a few tens
of MiB while it loads and prepares a model (the file's bytes, trimesh's arrays, the
preparation's temporaries), so from then on blocks of that size come from the heaps, and
what they free stays counted in the process's memory while lavapipe makes its device
memory, its staging copies and its binned triangles beside them.

So the command maps blocks of :data:`LOADING_THRESHOLD` or more on their own until its
models are loaded (:func:`map_big_blocks`, at start), then fixes the threshold at
:data:`DRAWING_THRESHOLD`, glibc's own ceiling (:func:`models_loaded`): the device's and
the draw's blocks then come from heaps that the load left clean, and are reused without
new page faults (a draw cut into pieces makes each piece's vertex outputs anew). Measured
on llvmpipe at 1 M triangles: 57 MiB less peak RSS than glibc's own policy, in the same
time; keeping the low threshold for the draw too costs 0.3-0.4 s at 4 M triangles in page
faults (bench/scale.md, bench/README.md "Scale").

Only the ``wgpu-tex`` command sets it (the process is its own); the library leaves an
embedding program's heap alone. ``WGPU_TEX_MAP_THRESHOLD=0`` keeps glibc's own policy;
another value sets the loading threshold in bytes. Elsewhere than glibc (musl, macOS,
Windows) this does nothing.
"""
from __future__ import annotations

import ctypes
import os
import sys

LOADING_THRESHOLD = 4 << 20      # bytes: while models load, blocks this big are mapped
DRAWING_THRESHOLD = 32 << 20     # and after: glibc's own ceiling for its moving threshold
THRESHOLD_ENV = "WGPU_TEX_MAP_THRESHOLD"
_M_MMAP_THRESHOLD, _M_TRIM_THRESHOLD = -3, -1   # glibc's mallopt parameters (malloc.h)
_active = False                  # map_big_blocks set a threshold in this process


def _set_threshold(threshold: int, param: int = _M_MMAP_THRESHOLD) -> bool:
    """glibc's ``mallopt(param, threshold)`` (M_MMAP_THRESHOLD; M_TRIM_THRESHOLD is -1);
    False where there is none."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):     # not glibc: musl has no mallopt
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return mallopt(param, int(threshold)) == 1


def map_big_blocks(threshold: int | None = None) -> int:
    """Set glibc's mmap threshold to ``threshold`` bytes (default: ``WGPU_TEX_MAP_THRESHOLD``
    or :data:`LOADING_THRESHOLD`); returns the threshold set, or 0 when nothing was
    (turned off, or not glibc)."""
    global _active
    if threshold is None:
        raw = os.environ.get(THRESHOLD_ENV, "").strip()
        try:
            threshold = int(raw) if raw else LOADING_THRESHOLD
        except ValueError:
            threshold = -1
        if threshold < 0:
            raise ValueError(f"{THRESHOLD_ENV} must be a number of bytes (0: glibc's own "
                             f"policy), not {raw!r}")
    _active = threshold > 0 and _set_threshold(threshold)
    return threshold if _active else 0


def models_loaded() -> int:
    """The command's models are loaded: where :func:`map_big_blocks` set a threshold,
    fix it at :data:`DRAWING_THRESHOLD` (returned; 0 where nothing was set)."""
    return _settle(trim_at_ceiling=False)


def many_jobs() -> int:
    """A command that draws job after job (batch): glibc's policy as it settles once a big
    block was freed (blocks of :data:`DRAWING_THRESHOLD` or more mapped, a heap trimmed
    when twice that is free at its top), where :func:`map_big_blocks` set a threshold.
    The fixed threshold alone trims at 128 KiB, and every job then faults its pages in
    again: the scale benchmark's 200-job batch took 11.0 s with this instead of 18.9 s,
    at a peak of 481 instead of 478 MiB. Returns the threshold set (0: none)."""
    return _settle(trim_at_ceiling=True)


def _settle(trim_at_ceiling: bool) -> int:
    """Fix the threshold at :data:`DRAWING_THRESHOLD` once, where the policy is on; with
    ``trim_at_ceiling``, trim a heap only when twice that is free at its top."""
    global _active
    if not _active:
        return 0
    _active = False
    if trim_at_ceiling:
        _set_threshold(2 * DRAWING_THRESHOLD, _M_TRIM_THRESHOLD)
    return DRAWING_THRESHOLD if _set_threshold(DRAWING_THRESHOLD) else 0
