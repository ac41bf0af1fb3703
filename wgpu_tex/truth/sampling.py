"""CPU float64 texture sampling: the conventions the GPU samples with, in one place, shared
by the ground truth (:mod:`wgpu_tex.truth.reference`, :mod:`bench/stress_cases.py`), the mirror
technique's CPU lookup, the resource builders and the tests.

It owns:

- :func:`sample`: nearest or (bi/tri)linear filtering of a float array at level 0, texel
  centres at (i + 0.5) / n, coordinate k addressing data axis d - 1 - k ((u, v) -> (row,
  col) = (v, u); (u, v, w) -> (depth, row, col)), wrap repeat / clamp / mirror / border
  (one mode, or one per coordinate) and the border colour (missing channels 1);
- the uint8 convention on top of it: :func:`sample_2d` / :func:`sample_3d` read uint8 as
  ``/ 255``; :func:`sample_texture` samples a :class:`~wgpu_tex.scene.textures.Texture` as its
  sampler does (RGB, border colour rounded to 8 bits as the padded texels store it);
- the sphere-map lookup of ``wgsl/mirror.wgsl``: :func:`sphere_map_tc` ("normal" and
  "reflect") with its rim rule, and :func:`sample_bilinear`, the level-0 read of a map at
  ``(s, 1 - t)``.

Pure numpy: no GPU module is imported here.
"""
from __future__ import annotations

import numpy as np

from wgpu_tex.errors import BadInputError

WRAPS = ("repeat", "clamp", "mirror", "border")

# tc is kept this many texels inside the sphere map's disk (mirror.wgsl: rmax)
RIM_MARGIN_TEXELS = 1.5


# -- nearest / bilinear / trilinear -----------------------------------------------------------
def _axis_taps(coord, n, filter, wrap):
    """[(index, weight, inside)] along one axis: 1 tap (nearest) or 2 (linear)."""
    if filter == "nearest":
        taps = [(np.floor(coord * n), 1.0)]
    else:
        x = coord * n - 0.5
        i0 = np.floor(x)
        f = x - i0
        taps = [(i0, 1.0 - f), (i0 + 1.0, f)]
    out = []
    for i, w in taps:
        i = i.astype(np.int64)
        inside = np.ones(i.shape, bool)
        if wrap == "repeat":
            i = np.mod(i, n)
        elif wrap == "mirror":
            m = np.mod(i, 2 * n)
            i = np.where(m >= n, 2 * n - 1 - m, m)
        elif wrap in ("clamp", "border"):
            inside = (i >= 0) & (i < n)
            i = np.clip(i, 0, n - 1)
        else:
            raise BadInputError(f"wrap must be repeat, clamp, mirror or border, not {wrap!r}")
        out.append((i, w, inside))
    return out


def _border_colour(border, channels: int) -> np.ndarray:
    bc = np.zeros(channels)
    if border is not None:
        b = np.asarray(border, dtype=np.float64)
        bc[:min(len(b), channels)] = b[:channels]
        if len(b) < channels:
            bc[len(b):] = 1.0
    return bc


def sample(values, coords, filter="linear", wrap="clamp", border=None) -> np.ndarray:
    """Sample the float array ``values`` (d data axes, then channels: (H, W, C) or
    (D, H, W, C)) at ``coords`` (..., d), values taken as they are (no 8-bit scaling).
    ``wrap`` is one mode or a sequence of d, one per coordinate; where a coordinate's mode
    is "border", a tap outside along it reads ``border``. Returns float64 (..., C)."""
    tex = np.asarray(values, dtype=np.float64)
    coords = np.asarray(coords, dtype=np.float64)
    d = coords.shape[-1]
    if filter not in ("nearest", "linear"):
        raise BadInputError(f"filter must be nearest or linear, not {filter!r}")
    wraps = (wrap,) * d if isinstance(wrap, str) else tuple(wrap)
    if len(wraps) != d:
        raise BadInputError(f"need one wrap mode per coordinate ({d}), got {wrap!r}")
    axes = [_axis_taps(coords[..., k], tex.shape[d - 1 - k], filter, wraps[k]) for k in range(d)]
    bordered = [k for k in range(d) if wraps[k] == "border"]
    bc = _border_colour(border, tex.shape[-1])
    out = np.zeros(coords.shape[:-1] + (tex.shape[-1],))
    for combo in np.ndindex(*(len(a) for a in axes)):
        taps = [axes[k][c] for k, c in enumerate(combo)]
        w = np.ones(coords.shape[:-1])
        for _, wk, _ in taps:
            w = w * wk
        val = tex[tuple(taps[k][0] for k in reversed(range(d)))]
        if bordered:
            inside = np.ones(coords.shape[:-1], bool)
            for k in bordered:
                inside &= taps[k][2]
            val = np.where(inside[..., None], val, bc)
        out += w[..., None] * val
    return out


def _unit(data) -> np.ndarray:
    """Texel values as the shader reads them: uint8 -> / 255, anything else as float64."""
    data = np.asarray(data)
    return data.astype(np.float64) / 255.0 if data.dtype == np.uint8 else data.astype(np.float64)


def sample_2d(img, uv, filter="linear", wrap="repeat", border=None) -> np.ndarray:
    """Sample a (H, W, C) image (uint8 -> /255, or float) at uv (..., 2); u runs along a row,
    v down the rows (v = 0 is row 0). Returns float64 (..., C)."""
    return sample(_unit(img), uv, filter, wrap, border)


def sample_3d(vol, uvw, filter="linear", wrap="clamp", border=None) -> np.ndarray:
    """Sample a (D, H, W, C) volume (x fastest) at uvw (..., 3) -> float64 (..., C)."""
    return sample(_unit(vol), uvw, filter, wrap, border)


def sample_texture(tex, coords) -> np.ndarray:
    """Sample a :class:`~wgpu_tex.scene.textures.Texture` at level 0 as the GPU does (RGB)."""
    data = np.asarray(tex.data)[..., :3]
    border = np.round(np.asarray(tex.border_color, dtype=np.float64)[:3] * 255) / 255
    return sample(_unit(data), coords, tex.filter, tex.wrap, border)


# -- the sphere-map lookup (wgsl/mirror.wgsl) ---------------------------------------------------
def _rim_dir(xy: np.ndarray) -> np.ndarray:
    """Unit 2D vector, or (1, 0) where xy is (nearly) zero (mirror.wgsl's safe_dir2)."""
    length = np.linalg.norm(xy, axis=-1, keepdims=True)
    ok = length > 1e-15
    return np.where(ok, xy / np.where(ok, length, 1.0), np.array([1.0, 0.0]))


def sphere_map_tc(normals, rays, lookup: str = "reflect", texels: int | None = None) -> np.ndarray:
    """Sphere-map coordinates (..., 2), t up, of world normals seen along unit eye rays
    ``rays`` (both (..., 3), broadcast), as ``sphere_map_tc`` and ``fs_main`` of
    mirror.wgsl compute them:

    - normals are normalised; a zero normal is taken as -ray;
    - "normal": ``((1 + nx) / 2, (1 + ny) / 2)``; a normal facing away (nz < 0) maps to
      the rim point toward n.xy;
    - "reflect": ``r = u - 2 n min(n.u, 0)`` (a normal facing away reflects like one on
      the silhouette), ``m = 2 sqrt(rx^2 + ry^2 + (rz + 1)^2)``, ``tc = r.xy / m + 1/2``;
      r straight back (m < 1e-4) maps to the rim point toward n.xy;
    - rim clamp, with ``texels`` (the map's size): tc is pulled radially to within
      ``1/2 - 1.5 / texels`` of the centre so no bilinear tap reads a texel outside the
      disk."""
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
        raise BadInputError(f"lookup must be 'normal' or 'reflect', not {lookup!r}")
    if texels:
        rmax = max(0.5 - RIM_MARGIN_TEXELS / texels, 0.0)
        off = tc - 0.5
        rad = np.linalg.norm(off, axis=-1, keepdims=True)
        tc = np.where(rad > rmax, 0.5 + off * (rmax / np.maximum(rad, 1e-300)), tc)
    return tc


def sample_bilinear(image, tc) -> np.ndarray:
    """Bilinear, clamp-to-edge sample (float64, in the image's units: 0..255 for uint8) of
    ``image`` (H, W, C) at sphere-map coordinates ``tc`` (..., 2) with t up (read at
    (s, 1 - t)): level 0, as a sampler with linear filtering and no mipmaps does."""
    tc = np.asarray(tc, dtype=np.float64)
    return sample(image, np.stack([tc[..., 0], 1.0 - tc[..., 1]], -1), "linear", "clamp")
