"""A window's canvas as a render target: configuring its surface and reading it back.

The viewer (``wgpu_tex.apps.window``) owns the canvas and its events; these are its only
wgpu calls. Formats are tried in ``SURFACE_FORMATS`` order, then the adapter's preferred
one; linear formats come first so the window shows the same bytes as an offscreen render.
"""
from __future__ import annotations

import numpy as np

from wgpu_tex.errors import GPUError

SURFACE_FORMATS = ("bgra8unorm", "rgba8unorm")


def configure(context, gpu) -> tuple[str, bool]:
    """Configure ``context`` for ``gpu``'s device: (the colour format, whether the
    window's texture can be copied from, for screenshots)."""
    import wgpu
    usage = wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.COPY_SRC
    preferred = context.get_preferred_format(gpu.adapter)
    tried = []
    for fmt in (*SURFACE_FORMATS, preferred):
        for use in (usage, wgpu.TextureUsage.RENDER_ATTACHMENT):
            try:
                context.configure(device=gpu.device, format=fmt, usage=use)
            except Exception as exc:
                tried.append(f"{fmt}: {exc}")
                continue
            return fmt, bool(use & wgpu.TextureUsage.COPY_SRC)
    raise GPUError("the window surface accepts none of our formats: " + "; ".join(tried))


def current_view(context):
    """The window's texture for this frame, and a view of it."""
    tex = context.get_current_texture()
    return tex, tex.create_view()


def read_texture(device, tex, w: int, h: int, fmt: str) -> np.ndarray:
    """The window's texture as uint8 RGBA (H, W, 4), row 0 = top, alpha 255."""
    data = device.queue.read_texture(
        {"texture": tex, "mip_level": 0, "origin": (0, 0, 0)},
        {"offset": 0, "bytes_per_row": 4 * w, "rows_per_image": h}, (w, h, 1))
    img = np.frombuffer(data, np.uint8).reshape(h, w, 4).copy()
    if fmt.startswith("bgra"):
        img[..., [0, 2]] = img[..., [2, 0]]
    img[..., 3] = 255
    return img
