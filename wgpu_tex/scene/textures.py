"""Texture objects (2D and 3D): data, filter, wrap, border colour, mipmaps, and upload.

Mirrors the course framework in Python terms: build from an array or a file, then
``.linear()/.nearest()``, ``.repeat()/.clamp()/.mirror()/.border(rgb)``. The plain-data part
(what to sample and how) is separate from its upload, which is ``wgpu_tex.gpu.uploads``'s.

Mipmaps (2D and 3D; box-filtered by default, ``mip_filter`` picks a windowed-sinc kernel:
:func:`filtered_mip_chain`) and anisotropic filtering (``anisotropy`` > 1, linear
filtering only, as WebGPU requires all three sampler filters linear for it) are sampler
options; see bench/TIME_VS_ERROR.md for what they cost and buy.

Clamp-to-border: WebGPU core has no such address mode and wgpu-py 0.32's sampler exposes no
border colour, so it is emulated exactly for nearest and linear filtering: the texture is
padded by one texel of the border colour on every side, sampled clamp-to-edge, and the
shader remaps coordinates ``tc' = (tc * n + 1) / (n + 2)`` per axis (``TexParams``). Inside
the texture this reproduces clamp-to-border's blend of the edge texel with the border.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from wgpu_tex.errors import BadInputError

FILTERS = ("nearest", "linear")
MIP_FILTERS = ("box", "lanczos2", "lanczos3", "kaiser")
WRAPS = ("repeat", "clamp", "mirror", "border")
_ADDRESS = {"repeat": "repeat", "clamp": "clamp-to-edge", "mirror": "mirror-repeat",
            "border": "clamp-to-edge"}
_versions = itertools.count(1)
# Box-filtered mip chains of uploaded textures are made on the GPU above this many texels
# of level 0 (bench/README.md, "Procedural volumes and mip chains": on llvmpipe the GPU
# chain is as fast at 128^3 and faster from 256^3, but a cold process pays for compiling
# its compute pipeline, which a small texture's CPU chain does not repay). GPU_MIPS False:
# always on the CPU. Generated textures make theirs on the GPU whatever the size.
GPU_MIPS = True
GPU_MIPS_MIN_TEXELS = 128 ** 3


def to_rgba8(data: np.ndarray) -> np.ndarray:
    """uint8 RGB(A) -> contiguous RGBA (WebGPU has no RGB8 format)."""
    data = np.asarray(data)
    if data.dtype != np.uint8:
        raise BadInputError(f"texture data must be uint8, got {data.dtype}")
    if data.shape[-1] == 4:
        return np.ascontiguousarray(data)
    if data.shape[-1] != 3:
        raise BadInputError(f"texture data must have 3 or 4 channels, got shape {data.shape}")
    alpha = np.full(data.shape[:-1] + (1,), 255, np.uint8)
    return np.concatenate([data, alpha], axis=-1)


@dataclass(eq=False)
class Texture:
    """A texture: ``data`` is uint8 (H, W, C) for 2D or (D, H, W, C) for 3D, row 0 = top."""

    data: np.ndarray
    filter: str = "linear"
    wrap: str = "repeat"
    border_color: tuple[float, ...] = (0.0, 0.0, 0.0)
    mipmaps: bool = False
    label: str = "texture"
    anisotropy: int = 1        # sampler max_anisotropy (1..16); only with filter "linear"
    mip_filter: str = "box"    # how the mip levels are made (MIP_FILTERS)
    version: int = field(default_factory=lambda: next(_versions))

    def copy(self) -> "Texture":
        """A texture of its own with every setting of this one, sharing the data (so
        changing its sampling never changes this one)."""
        from dataclasses import replace
        return replace(self, version=next(_versions))

    def __post_init__(self):
        self._check_data()
        self.set_filter(self.filter)
        self.set_wrap(self.wrap, self.border_color)
        a = self.anisotropy
        if isinstance(a, bool) or not isinstance(a, (int, np.integer)) or not 1 <= a <= 16:
            raise BadInputError(f"anisotropy must be an integer in [1, 16], got {a!r}")
        if self.mip_filter not in MIP_FILTERS:
            raise BadInputError(f"mip_filter must be one of {', '.join(MIP_FILTERS)}, "
                                f"not {self.mip_filter!r}")

    def _check_data(self):
        nd = np.asarray(self.data).ndim
        if nd not in (3, 4):
            raise BadInputError(f"texture data must be (H,W,C) or (D,H,W,C), got shape {np.shape(self.data)}")
        if any(s == 0 for s in np.shape(self.data)):
            raise BadInputError(f"texture {self.label!r} is empty: shape {np.shape(self.data)}")

    def generator(self):
        """What a compute shader makes level 0 from (``GeneratedTexels``), or None: the
        texels are uploaded (see ``wgpu_tex.scene.solids``)."""
        return None

    def gpu_mips(self) -> bool:
        """Whether the mip chain is made on the GPU (the box filter of a texture over
        ``GPU_MIPS_MIN_TEXELS``: the GPU's equals :func:`mip_chain`, bit for bit on even
        axes) rather than built here and uploaded level by level."""
        return (GPU_MIPS and self.uses_mipmaps() and self.mip_filter == "box"
                and int(np.prod(self.size)) > GPU_MIPS_MIN_TEXELS)

    def mip_levels(self, texels: np.ndarray) -> list[np.ndarray]:
        """The levels to upload for ``texels`` (:meth:`texels`): level 0 alone without
        mipmaps, else the chain ``mip_filter`` makes."""
        if not self.uses_mipmaps():
            return [texels]
        if self.mip_filter == "box":
            return mip_chain(texels)
        return filtered_mip_chain(texels, self.mip_filter, self.wrap)

    @property
    def dimension(self) -> str:
        return "3d" if np.asarray(self.data).ndim == 4 else "2d"

    @property
    def size(self) -> tuple:
        """(width, height, depth) of the unpadded texture."""
        s = np.shape(self.data)
        return (s[-2], s[-3], s[0] if len(s) == 4 else 1)

    # -- the course-style setters (chainable) --------------------------------------
    def set_filter(self, mode: str) -> "Texture":
        if mode not in FILTERS:
            raise BadInputError(f"filter must be one of {', '.join(FILTERS)}, not {mode!r}")
        self.filter = mode
        return self

    def set_wrap(self, mode: str, border_color: Sequence[float] | None = None) -> "Texture":
        if mode not in WRAPS:
            raise BadInputError(f"wrap must be one of {', '.join(WRAPS)}, not {mode!r}")
        if border_color is not None:
            bc = tuple(float(c) for c in border_color)
            if len(bc) not in (3, 4) or not all(0.0 <= c <= 1.0 for c in bc):
                raise BadInputError(f"border colour must be 3 or 4 values in [0, 1], got {border_color}")
            if bc != tuple(self.border_color):
                self.version = next(_versions)
            self.border_color = bc
        if (mode == "border") != (self.wrap == "border"):
            self.version = next(_versions)  # padding changes the uploaded data
        self.wrap = mode
        return self

    def linear(self):
        return self.set_filter("linear")

    def nearest(self):
        return self.set_filter("nearest")

    def repeat(self):
        return self.set_wrap("repeat")

    def clamp(self):
        return self.set_wrap("clamp")

    def mirror(self):
        return self.set_wrap("mirror")

    def border(self, rgb=None):
        return self.set_wrap("border", rgb)

    def set_data(self, data: np.ndarray) -> "Texture":
        self.data = data
        self.version = next(_versions)
        return self

    # -- what gets uploaded and how it is sampled -----------------------------------
    def texels(self) -> np.ndarray:
        """RGBA uint8, padded by one border texel per side when wrap is 'border'."""
        rgba = to_rgba8(self.data)
        if self.wrap != "border":
            return rgba
        bc = np.round(np.array(list(self.border_color) + [1.0] * (4 - len(self.border_color))) * 255)
        pad = [(1, 1)] * (rgba.ndim - 1) + [(0, 0)]
        out = np.empty(tuple(s + 2 * p[0] for s, p in zip(rgba.shape, pad)), np.uint8)
        out[...] = bc.astype(np.uint8)
        inner = tuple(slice(1, -1) for _ in range(rgba.ndim - 1)) + (slice(None),)
        out[inner] = rgba
        return out

    def coord_transform(self) -> tuple[np.ndarray, np.ndarray]:
        """(scale, offset) per axis applied in the shader before sampling."""
        if self.wrap != "border":
            return np.ones(3), np.zeros(3)
        n = np.array(self.size, dtype=np.float64)
        return n / (n + 2.0), 1.0 / (n + 2.0)

    def uses_mipmaps(self) -> bool:
        return self.mipmaps and self.wrap != "border"

    def max_anisotropy(self) -> int:
        """The sampler's max_anisotropy: ``anisotropy`` with linear filtering, else 1."""
        return int(self.anisotropy) if self.filter == "linear" else 1

    def sampler_key(self) -> tuple:
        return (self.filter, _ADDRESS[self.wrap], self.uses_mipmaps(), self.max_anisotropy())

    def sampler_descriptor(self) -> dict:
        a = _ADDRESS[self.wrap]
        aniso = self.max_anisotropy()
        # max_anisotropy > 1 needs mag, min and mipmap filters linear (one level: no effect)
        mip_linear = self.uses_mipmaps() or aniso > 1
        out = dict(address_mode_u=a, address_mode_v=a, address_mode_w=a,
                   mag_filter=self.filter, min_filter=self.filter,
                   mipmap_filter="linear" if mip_linear else "nearest")
        if aniso > 1:
            out["max_anisotropy"] = aniso
        return out


def Texture2D(data: np.ndarray, **kw: Any) -> Texture:
    """A 2D texture from a uint8 (H, W, 3|4) array (row 0 = top). Mipmapped by default."""
    kw.setdefault("mipmaps", True)
    if np.asarray(data).ndim != 3:
        raise BadInputError(f"a 2D texture needs (H, W, C) data, got shape {np.shape(data)}")
    return Texture(data, **kw)


def Texture3D(data: np.ndarray, **kw: Any) -> Texture:
    """A 3D texture from a uint8 (Z, Y, X, 3|4) array (x fastest, as the raw format).
    Mipmapped by default (box-filtered 2x2x2; measured: less error when minified)."""
    if np.asarray(data).ndim != 4:
        raise BadInputError(f"a 3D texture needs (Z, Y, X, C) data, got shape {np.shape(data)}")
    kw.setdefault("wrap", "clamp")
    kw.setdefault("mipmaps", True)
    return Texture(data, **kw)


def texture_from_file(path, **kw) -> Texture:
    """A 2D texture from an image file (PPM, PNG, JPEG, ...)."""
    from wgpu_tex.io import load_image
    return Texture2D(load_image(path), label=str(path), **kw)


def volume_from_file(path, size=None, **kw) -> Texture:
    """A 3D texture from a headerless raw RGB volume."""
    from wgpu_tex.io import load_volume
    return Texture3D(load_volume(path, size), label=str(path), **kw)


def _halve_weights(n: int) -> np.ndarray:
    """(max(1, n // 2), n) area weights of one mip step along an axis of n texels: each
    new texel averages the n / m old texels under it (2 for even n; odd n, whose level
    WebGPU sizes n // 2, blends fractions of the texels at the ends of its footprint)."""
    m = max(1, n // 2)
    edges = np.arange(m + 1) * (n / m)
    lo, hi = edges[:-1, None], edges[1:, None]
    j = np.arange(n)[None, :]
    overlap = np.clip(np.minimum(hi, j + 1) - np.maximum(lo, j), 0.0, None)
    return overlap / (n / m)


def _halve_axis(cur: np.ndarray, ax: int, weights=None) -> np.ndarray:
    """One mip step of float ``cur`` along ``ax``: pairs averaged (even), area-weighted
    (odd; ``weights`` rows of _halve_weights for the part of the axis ``cur`` holds)."""
    n = cur.shape[ax]
    if weights is None and n > 1 and n % 2 == 0:   # pairs (the fast, common case)
        return cur.reshape(cur.shape[:ax] + (n // 2, 2) + cur.shape[ax + 1:]).mean(axis=ax + 1)
    if weights is None and n > 1:
        weights = _halve_weights(n).astype(np.float32)
    if weights is None:
        return cur
    return np.moveaxis(np.tensordot(weights, cur, axes=([1], [ax])), 0, ax)


SLAB_BYTES = 32 << 20   # float32 working set of one slab of level 0


def _first_level(rgba: np.ndarray) -> np.ndarray:
    """Mip level 1 as float32, computed slab by slab along axis 0 so that no float copy of
    the whole of ``rgba`` exists (each slab's rows are exactly the source rows under its
    output rows: the values equal those of halving the whole array at once)."""
    nd = rgba.ndim - 1
    n = rgba.shape[0]
    m = max(1, n // 2)
    row_bytes = 4 * rgba[0].size
    step = max(1, SLAB_BYTES // max(1, row_bytes) // max(1, n // m))
    w_full = _halve_weights(n).astype(np.float32) if n > 1 and n % 2 else None
    out = None
    for a in range(0, m, step):
        b = min(m, a + step)
        lo, hi = (a * n) // m, -((-b * n) // m)
        slab = rgba[lo:hi].astype(np.float32)
        w = None if w_full is None else w_full[a:b, lo:hi]
        slab = _halve_axis(slab, 0, w) if n > 1 else slab
        for ax in range(1, nd):
            slab = _halve_axis(slab, ax)
        if out is None:
            out = np.empty((m,) + slab.shape[1:], np.float32)
        out[a:b] = slab
    return out


def mip_chain(rgba: np.ndarray) -> list[np.ndarray]:
    """Box-filtered mip levels of a 2D (H, W, 4) or 3D (D, H, W, 4) RGBA uint8 texture,
    level 0 first, with WebGPU's level sizes (each axis max(1, n // 2) of the one before,
    down to 1 everywhere): an even axis averages texel pairs, an odd one weighs each
    source texel by the area of it a new texel covers. Level 1 is built by slabs (no float
    copy of level 0); later levels, each at most 1/4 the size, from the float level before.
    """
    levels = [rgba]
    nd = rgba.ndim - 1
    if max(rgba.shape[:nd]) <= 1:
        return levels
    cur = _first_level(rgba)
    levels.append(np.ascontiguousarray(np.round(cur).astype(np.uint8)))
    while max(cur.shape[:nd]) > 1:
        for ax in range(nd):
            cur = _halve_axis(cur, ax)
        levels.append(np.ascontiguousarray(np.round(cur).astype(np.uint8)))
    return levels


# -- windowed-sinc mip filters ----------------------------------------------------------------
def _kernel(name: str, x: np.ndarray) -> np.ndarray:
    """The continuous downsampling kernel at x, in units of the new level's texels."""
    x = np.abs(x)
    if name.startswith("lanczos"):
        a = int(name[7:])
        return np.where(x < a, np.sinc(x) * np.sinc(x / a), 0.0)
    # kaiser: width 3, alpha 4 (a common mipmap choice), normalised by I0(alpha)
    width, alpha = 3.0, 4.0
    inside = x < width
    arg = np.sqrt(np.clip(1.0 - (x / width) ** 2, 0.0, 1.0))
    return np.where(inside, np.sinc(x) * np.i0(alpha * arg) / np.i0(alpha), 0.0)


def _support(name: str) -> float:
    return float(name[7:]) if name.startswith("lanczos") else 3.0


def _filter_halve_axis(cur: np.ndarray, ax: int, name: str, wrap: str) -> np.ndarray:
    """One mip step along ``ax`` with kernel ``name`` (even length; odd lengths fall
    back to the box's area weights): new texel j, centred on old coordinate 2 j + 1,
    is the normalised kernel-weighted sum of the old texels within its support, indices
    wrapped (repeat, mirror) or clamped (clamp, border) as the sampler addresses them."""
    n = cur.shape[ax]
    if n <= 1 or n % 2:
        return _halve_axis(cur, ax)
    m = n // 2
    reach = int(np.ceil(2 * _support(name)))
    offs = np.arange(1 - reach, reach + 1)               # old texels 2 j + offs, centred
    w = _kernel(name, (offs - 0.5) / 2.0)                # at 2 j + offs + 1/2
    w = (w / w.sum()).astype(np.float32)
    out = np.zeros(cur.shape[:ax] + (m,) + cur.shape[ax + 1:], np.float32)
    base = 2 * np.arange(m)
    for o, wk in zip(offs, w):
        idx = base + o
        if wrap == "repeat":
            idx = np.mod(idx, n)
        elif wrap == "mirror":
            k = np.mod(idx, 2 * n)
            idx = np.where(k >= n, 2 * n - 1 - k, k)
        else:
            idx = np.clip(idx, 0, n - 1)
        out += wk * np.take(cur, idx, axis=ax)
    return out


def filtered_mip_chain(rgba: np.ndarray, name: str = "lanczos3", wrap: str = "repeat") -> list[np.ndarray]:
    """Mip levels of a 2D or 3D RGBA uint8 texture made with the separable kernel ``name``
    (MIP_FILTERS other than box: sharper than the 2x2 box, with less aliasing), each
    level from the float one before, WebGPU's level sizes, rounded and clipped to 0..255.
    Unlike :func:`mip_chain` it holds a float32 copy of level 0."""
    if name == "box":
        return mip_chain(rgba)
    if name not in MIP_FILTERS:
        raise BadInputError(f"mip_filter must be one of {', '.join(MIP_FILTERS)}, not {name!r}")
    levels = [rgba]
    nd = rgba.ndim - 1
    cur = rgba.astype(np.float32)
    while max(cur.shape[:nd]) > 1:
        for ax in range(nd):
            cur = _filter_halve_axis(cur, ax, name, wrap)
        levels.append(np.ascontiguousarray(np.clip(np.round(cur), 0, 255).astype(np.uint8)))
    return levels
