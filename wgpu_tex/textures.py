"""Texture objects (2D and 3D): data, filter, wrap, border colour, mipmaps, and upload.

Mirrors the course framework in Python terms: build from an array or a file, then
``.linear()/.nearest()``, ``.repeat()/.clamp()/.mirror()/.border(rgb)``. The plain-data part
(what to sample and how) is separate from :func:`upload`, the only function here that
calls wgpu.

Clamp-to-border: WebGPU core has no such address mode and wgpu-py 0.32's sampler exposes no
border colour, so it is emulated exactly for nearest and linear filtering: the texture is
padded by one texel of the border colour on every side, sampled clamp-to-edge, and the
shader remaps coordinates ``tc' = (tc * n + 1) / (n + 2)`` per axis (``TexParams``). Inside
the texture this reproduces clamp-to-border's blend of the edge texel with the border.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from .errors import BadInputError

FILTERS = ("nearest", "linear")
WRAPS = ("repeat", "clamp", "mirror", "border")
_ADDRESS = {"repeat": "repeat", "clamp": "clamp-to-edge", "mirror": "mirror-repeat",
            "border": "clamp-to-edge"}
_versions = itertools.count(1)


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
    border_color: tuple = (0.0, 0.0, 0.0)
    mipmaps: bool = False
    label: str = "texture"
    version: int = field(default_factory=lambda: next(_versions))

    def __post_init__(self):
        nd = np.asarray(self.data).ndim
        if nd not in (3, 4):
            raise BadInputError(f"texture data must be (H,W,C) or (D,H,W,C), got shape {np.shape(self.data)}")
        if any(s == 0 for s in np.shape(self.data)):
            raise BadInputError(f"texture {self.label!r} is empty: shape {np.shape(self.data)}")
        self.set_filter(self.filter)
        self.set_wrap(self.wrap, self.border_color)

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

    def set_wrap(self, mode: str, border_color=None) -> "Texture":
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
        return self.mipmaps and self.dimension == "2d" and self.wrap != "border"

    def sampler_key(self) -> tuple:
        return (self.filter, _ADDRESS[self.wrap], self.uses_mipmaps())

    def sampler_descriptor(self) -> dict:
        a = _ADDRESS[self.wrap]
        return dict(address_mode_u=a, address_mode_v=a, address_mode_w=a,
                    mag_filter=self.filter, min_filter=self.filter,
                    mipmap_filter="linear" if self.uses_mipmaps() else "nearest")


def Texture2D(data, **kw) -> Texture:
    """A 2D texture from a uint8 (H, W, 3|4) array (row 0 = top). Mipmapped by default."""
    kw.setdefault("mipmaps", True)
    if np.asarray(data).ndim != 3:
        raise BadInputError(f"a 2D texture needs (H, W, C) data, got shape {np.shape(data)}")
    return Texture(data, **kw)


def Texture3D(data, **kw) -> Texture:
    """A 3D texture from a uint8 (Z, Y, X, 3|4) array (x fastest, as the raw format)."""
    if np.asarray(data).ndim != 4:
        raise BadInputError(f"a 3D texture needs (Z, Y, X, C) data, got shape {np.shape(data)}")
    kw.setdefault("wrap", "clamp")
    return Texture(data, **kw)


def texture_from_file(path, **kw) -> Texture:
    """A 2D texture from an image file (PPM, PNG, JPEG, ...)."""
    from .io import load_image
    return Texture2D(load_image(path), label=str(path), **kw)


def volume_from_file(path, size=None, **kw) -> Texture:
    """A 3D texture from a headerless raw RGB volume."""
    from .io import load_volume
    return Texture3D(load_volume(path, size), label=str(path), **kw)


def mip_chain(rgba: np.ndarray) -> list[np.ndarray]:
    """Box-filtered mip levels of a 2D RGBA uint8 image, level 0 first."""
    levels = [rgba]
    cur = rgba.astype(np.float32)
    while cur.shape[0] > 1 or cur.shape[1] > 1:
        h, w = cur.shape[:2]
        if h % 2:
            cur = np.concatenate([cur, cur[-1:]], 0)
        if w % 2:
            cur = np.concatenate([cur, cur[:, -1:]], 1)
        h2, w2 = cur.shape[0] // 2, cur.shape[1] // 2
        cur = cur.reshape(h2, 2, w2, 2, 4).mean(axis=(1, 3))
        levels.append(np.round(cur).astype(np.uint8))
    return levels


def upload(device, tex: Texture, limits: dict | None = None):
    """Create the GPU texture for ``tex`` and write its texels; returns (texture, nbytes)."""
    import wgpu
    texels = tex.texels()
    if tex.dimension == "3d":
        d, h, w = texels.shape[:3]
        limit = (limits or {}).get("max-texture-dimension-3d", 2048)
        dim = "3d"
    else:
        (h, w), d = texels.shape[:2], 1
        limit = (limits or {}).get("max-texture-dimension-2d", 8192)
        dim = "2d"
    if max(w, h, d) > limit:
        raise BadInputError(f"texture {tex.label!r} is {w}x{h}x{d}, over this device's "
                            f"{dim} limit of {limit} texels per side")
    levels = mip_chain(texels) if tex.uses_mipmaps() else [texels]
    gtex = device.create_texture(
        label=tex.label, size=(w, h, d), dimension=dim, format="rgba8unorm",
        mip_level_count=len(levels),
        usage=wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST)
    nbytes = 0
    for level, img in enumerate(levels):
        lw, lh = img.shape[-2], img.shape[-3]
        ld = img.shape[0] if img.ndim == 4 else 1
        device.queue.write_texture(
            {"texture": gtex, "mip_level": level, "origin": (0, 0, 0)}, img,
            {"offset": 0, "bytes_per_row": 4 * lw, "rows_per_image": lh}, (lw, lh, ld))
        nbytes += img.nbytes
    return gtex, nbytes
