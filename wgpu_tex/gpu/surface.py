"""A window's canvas as a render target: configuring its surface and reading it back.

The viewer (``wgpu_tex.apps.window``) owns the canvas and its events; these are its only
wgpu calls. Formats are tried in ``SURFACE_FORMATS`` order, then the adapter's preferred
one. The renderer always writes linear bytes, so a window shows the same bytes as an
offscreen render: when the surface only takes an sRGB format (as some Windows and macOS
adapters prefer, ``bgra8unorm-srgb``), it is configured with the linear variant as a view
format and drawn through a linear view, so no sRGB encoding is applied on the way.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wgpu_tex.errors import GPUError

SURFACE_FORMATS = ("bgra8unorm", "rgba8unorm")


def linear_format(fmt: str) -> str:
    """The format without its sRGB encoding (``bgra8unorm-srgb`` -> ``bgra8unorm``)."""
    return fmt[:-len("-srgb")] if fmt.endswith("-srgb") else fmt


@dataclass
class Surface:
    """A configured canvas: the surface's own format, the (linear) format we draw in, and
    whether its texture can be copied from (screenshots)."""

    context: object
    format: str
    draw_format: str
    can_read: bool

    def current_view(self):
        """This frame's texture, and a view of it in the draw format."""
        tex = self.context.get_current_texture()
        if self.draw_format != self.format:
            return tex, tex.create_view(format=self.draw_format)
        return tex, tex.create_view()


def configure(context, gpu) -> Surface:
    """Configure ``context`` for ``gpu``'s device, preferring linear formats; an sRGB-only
    surface gets its linear variant as a view format."""
    import wgpu
    usage = wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.COPY_SRC
    preferred = context.get_preferred_format(gpu.adapter)
    tried = []
    for fmt in dict.fromkeys((*SURFACE_FORMATS, preferred)):
        draw = linear_format(fmt)
        extra = {"view_formats": [draw]} if draw != fmt else {}
        for use in (usage, wgpu.TextureUsage.RENDER_ATTACHMENT):
            try:
                context.configure(device=gpu.device, format=fmt, usage=use, **extra)
            except Exception as exc:
                tried.append(f"{fmt}: {exc}")
                continue
            return Surface(context, fmt, draw, bool(use & wgpu.TextureUsage.COPY_SRC))
    raise GPUError("the window surface accepts none of our formats: " + "; ".join(tried))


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
