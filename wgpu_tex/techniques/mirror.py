"""mirror: a mirror object lit by a spherical environment map sampled as a 2D texture.

Owns the technique description and the float64 CPU reference of its lookup (the same
rules as ``wgsl/mirror.wgsl``), which tests and benchmarks use as ground truth:

- ``normal`` lookup: ``tc = ((1 + nx) / 2, (1 + ny) / 2)``, exact for a parallel view;
- ``reflect`` lookup (default): ``r = u - 2 n (n.u)``, ``m = 2 sqrt(rx^2 + ry^2 + (rz+1)^2)``,
  ``tc = r.xy / m + 1/2``, exact under perspective too; identical to ``normal`` for u = -z.

World space is camera-aligned (camera on +z looking toward -z, y up) and fixed to the
environment. ``tc`` has t = 1 at the top of the map, so the texel is read at
``(tc.x, 1 - tc.y)``. Normals facing away and reflections straight back map to the rim
toward n.xy, and tc is kept ``1.5`` texels inside the disk so no bilinear tap reads a
texel outside it (the shader also caps the mip level near the rim for the same reason).

Override parameters (bench/TIME_VS_ERROR.md has the measurements behind the defaults):
``evaluate`` "fragment" (default) or "vertex" (tc per vertex, interpolated: no faster on
lavapipe, and no more accurate); ``lod_bias`` (default -0.25: a trilinear tap blurs about
twice the pixel footprint; with the sphere framed by its bounding sphere at 128 px, -0.25
matches a box-filtered pixel best, interior RMS 2.24 at bias 0 -> 1.98).
"""
from __future__ import annotations

import numpy as np

from wgpu_tex.techniques import LOD_BIASES, Technique, TextureSlot


def hills():
    """The default environment: the ray-traced synthetic hills probe, 256 px."""
    from wgpu_tex.scene.procedural import hills_probe
    from wgpu_tex.scene.textures import Texture2D
    return Texture2D(hills_probe(256), wrap="clamp", label="hills probe (procedural)")


TECHNIQUE = Technique(
    name="mirror",
    shader="mirror.wgsl",
    attributes=("position", "normal"),
    texture=TextureSlot("2d", "hills", hills),
    lit=False,
    default_model="sphere",
    overrides=(("lookup", "LOOKUP", {"normal": 0, "reflect": 1}, "reflect"),
               ("evaluate", "PER_VERTEX", {"fragment": 0, "vertex": 1}, "fragment"),
               ("lod_bias", "LOD_BIAS", LOD_BIASES, -0.25)),
    summary="sphere-map environment reflection, no cube map",
)

RIM_MARGIN_TEXELS = 1.5


def _rim_dir(xy: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(xy, axis=-1, keepdims=True)
    ok = length > 1e-15
    return np.where(ok, xy / np.where(ok, length, 1.0), np.array([1.0, 0.0]))


def sphere_map_tc(normals, rays, lookup: str = "reflect", texels: int | None = None) -> np.ndarray:
    """Sphere-map coordinates (..., 2), t up, of world normals seen along unit eye rays
    ``rays`` (both (..., 3), broadcast); ``texels`` (the map's size) applies the rim clamp."""
    n = np.asarray(normals, dtype=np.float64)
    u = np.broadcast_to(np.asarray(rays, dtype=np.float64), n.shape)
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    n = np.where(length > 1e-15, n / np.where(length > 1e-15, length, 1.0), -u)
    rim = 0.5 + 0.5 * _rim_dir(n[..., :2])
    if lookup == "normal":
        tc = np.where(n[..., 2:] < 0, rim, 0.5 + 0.5 * n[..., :2])
    elif lookup == "reflect":
        d = np.minimum(np.einsum("...i,...i->...", n, u), 0.0)[..., None]
        r = u - 2.0 * d * n
        m = 2.0 * np.sqrt(r[..., 0] ** 2 + r[..., 1] ** 2 + (r[..., 2] + 1.0) ** 2)[..., None]
        tc = np.where(m < 1e-4, rim, r[..., :2] / np.maximum(m, 1e-6) + 0.5)
    else:
        raise ValueError(f"lookup must be 'normal' or 'reflect', not {lookup!r}")
    if texels:
        rmax = max(0.5 - RIM_MARGIN_TEXELS / texels, 0.0)
        off = tc - 0.5
        rad = np.linalg.norm(off, axis=-1, keepdims=True)
        tc = np.where(rad > rmax, 0.5 + off * (rmax / np.maximum(rad, 1e-300)), tc)
    return tc


def sample_bilinear(image, tc) -> np.ndarray:
    """Bilinear, clamp-to-edge sample (float64, 0..255) of uint8 ``image`` (H, W, C) at
    sphere-map coordinates ``tc`` (..., 2) with t up (read at (s, 1 - t)): level 0, as a
    sampler with linear filtering and no mipmaps does."""
    img = np.asarray(image, dtype=np.float64)
    h, w = img.shape[:2]
    fx = np.asarray(tc[..., 0]) * w - 0.5
    fy = (1.0 - np.asarray(tc[..., 1])) * h - 0.5
    x0, y0 = np.floor(fx), np.floor(fy)
    wx, wy = (fx - x0)[..., None], (fy - y0)[..., None]
    x0i, y0i = x0.astype(np.int64), y0.astype(np.int64)
    xa, xb = np.clip(x0i, 0, w - 1), np.clip(x0i + 1, 0, w - 1)
    ya, yb = np.clip(y0i, 0, h - 1), np.clip(y0i + 1, 0, h - 1)
    top = img[ya, xa] * (1 - wx) + img[ya, xb] * wx
    bot = img[yb, xa] * (1 - wx) + img[yb, xb] * wx
    return top * (1 - wy) + bot * wy
