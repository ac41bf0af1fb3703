"""Error metrics between a GPU render (uint8) and the CPU reference (float in [0, 1]).

All errors are in 0..255 units (one unit = one 8-bit level). RMS, max and PSNR are taken
over the reference's *interior*: pixels fully covered by the shape and at least ``band``
pixels away from any pixel that is not (the GPU mesh is a polyhedron inscribed in the
analytic shape, and MSAA and the reference's box filter sample edges differently).
Silhouettes are judged separately: a mismatch is a pixel the reference calls fully
outside that the GPU changed from the background, or fully inside that the GPU left at
the background. (An object coloured like the background would fool that count: test
with contrasting colours.)
"""
from __future__ import annotations

import numpy as np


def erode(mask: np.ndarray, band: int) -> np.ndarray:
    """Pixels of ``mask`` whose (2 band + 1)^2 neighbourhood lies in ``mask`` (off-image
    counts as inside, so the image border does not erode)."""
    out = mask.copy()
    if band <= 0:
        return out
    h, w = mask.shape
    padded = np.pad(mask, band, constant_values=True)
    for dy in range(-band, band + 1):
        for dx in range(-band, band + 1):
            out &= padded[band + dy:band + dy + h, band + dx:band + dx + w]
    return out


def _background(ref_rgb, coverage, background):
    if background is not None:
        return np.asarray(background, dtype=np.float64)[:3]
    outside = coverage <= 0.0
    return np.median(ref_rgb[outside], axis=0) if outside.any() else None


def compare(gpu, ref_rgb, ref_coverage, *, band: int = 1, background=None,
            tolerance: float = 2.0) -> dict:
    """Compare ``gpu`` uint8 (H, W, 3|4) with ``ref_rgb`` float (H, W, 3) whose coverage
    (bool or fraction, (H, W)) is ``ref_coverage``. Returns, in 0..255 units:
    rms, max, mean (absolute), psnr (dB, inf for a perfect match), covered (interior
    pixels measured), silhouette_mismatches (see the module docstring; ``tolerance`` is
    how far from the background, in levels, a pixel must be to count as changed)."""
    got = np.asarray(gpu)[..., :3].astype(np.float64)
    want = np.asarray(ref_rgb, dtype=np.float64)[..., :3] * 255.0
    if got.shape != want.shape:
        raise ValueError(f"image shapes differ: GPU {got.shape}, reference {want.shape}")
    cov = np.asarray(ref_coverage, dtype=np.float64)
    interior = erode(cov >= 1.0, band)
    err = got[interior] - want[interior]
    n = int(interior.sum())
    rms = float(np.sqrt(np.mean(err ** 2))) if n else 0.0
    out = {"rms": rms, "max": float(np.abs(err).max()) if n else 0.0,
           "mean": float(np.abs(err).mean()) if n else 0.0,
           "psnr": float(20 * np.log10(255.0 / rms)) if rms > 0 else float("inf"),
           "covered": n}
    bg = _background(want / 255.0, cov, background)
    mismatches = 0
    if bg is not None:
        changed = np.abs(got - bg * 255.0).max(axis=-1) > tolerance
        ref_changed = np.abs(want - bg * 255.0).max(axis=-1) > tolerance
        mismatches = int(((cov <= 0.0) & changed).sum()
                         + ((cov >= 1.0) & ref_changed & ~changed).sum())
    out["silhouette_mismatches"] = mismatches
    return out


def heat_ramp(x: np.ndarray) -> np.ndarray:
    """Black -> red -> yellow -> white for x in [0, 1]; uint8 (..., 3)."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    rgb = np.stack([np.clip(3 * x, 0, 1), np.clip(3 * x - 1, 0, 1), np.clip(3 * x - 2, 0, 1)], -1)
    return np.round(rgb * 255).astype(np.uint8)


def error_image(gpu, ref_rgb, path=None, vmax: float | None = None) -> np.ndarray:
    """Heat map (H, W, 3) uint8 of the per-pixel largest channel error; white at ``vmax``
    levels (default: the image's largest error, at least 1). Written to ``path`` as PNG
    when given."""
    got = np.asarray(gpu)[..., :3].astype(np.float64)
    err = np.abs(got - np.asarray(ref_rgb, dtype=np.float64)[..., :3] * 255.0).max(axis=-1)
    scale = float(vmax) if vmax else max(float(err.max()), 1.0)
    img = heat_ramp(err / scale)
    if path is not None:
        from wgpu_tex.io import save_image
        save_image(path, img)
    return img
