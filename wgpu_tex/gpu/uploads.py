"""Texture uploads: a :class:`~wgpu_tex.scene.textures.Texture`'s texels written into a
new GPU texture, with its mip chain built on the CPU, or (``gpu_mips``) level 0 alone
into a texture whose other levels compute passes write (``wgpu_tex.gpu.texgen``)."""
from __future__ import annotations

from wgpu_tex.errors import BadInputError
from wgpu_tex.gpu import texgen
from wgpu_tex.scene.textures import Texture


def upload(device, tex: Texture, limits: dict | None = None, gpu_mips: bool = False):
    """Create the GPU texture for ``tex`` and write its texels; returns (texture, nbytes,
    levels). With ``gpu_mips`` only level 0 is written, of a texture of ``levels``."""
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
    if gpu_mips:
        levels = [texels]
        count = texgen.level_count((w, h, d), dim)
        gtex = texgen.create_texture(device, tex.label, (w, h, d), dim, count)
    else:
        levels = tex.mip_levels(texels)
        count = len(levels)
        gtex = device.create_texture(
            label=tex.label, size=(w, h, d), dimension=dim, format="rgba8unorm",
            mip_level_count=count,
            usage=wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST
            | wgpu.TextureUsage.COPY_SRC)
    nbytes = 0
    for level, img in enumerate(levels):
        lw, lh = img.shape[-2], img.shape[-3]
        ld = img.shape[0] if img.ndim == 4 else 1
        device.queue.write_texture(
            {"texture": gtex, "mip_level": level, "origin": (0, 0, 0)}, img,
            {"offset": 0, "bytes_per_row": 4 * lw, "rows_per_image": lh}, (lw, lh, ld))
        nbytes += img.nbytes
    return gtex, nbytes, count
