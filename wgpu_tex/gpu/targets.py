"""The attachments a plan renders into and the buffer its image is read back through.

:class:`Targets` creates a GPU texture for each :class:`~wgpu_tex.graph.Attachment` a plan
names, and keeps it while the next frame asks for the same one (a changed size, format or
sample count replaces it); a colour attachment supplied from outside (a window's current
texture) is used as given. A readback buffer is sized for the host image, rows padded
to 256 bytes, plus room for the GPU timestamps copied next to it; each frame in flight
holds its own (:meth:`Targets.readback` hands out one no other frame holds,
:meth:`Targets.release` takes it back once its pixels are copied out), so a frame
submitted before the last one's pixels were read never copies into a buffer being read.
"""
from __future__ import annotations

import numpy as np

from wgpu_tex.errors import BadInputError

# bytes per pixel and numpy dtype of the colour formats an image can be read back from
PIXEL = {"rgba8unorm": (4, np.uint8), "rgba16float": (8, np.float16),
         "rgba32float": (16, np.float32), "rgba16uint": (8, np.uint16)}
TIMESTAMP_BYTES = 256


class Targets:
    def __init__(self, device, counters):
        self.device = device
        self.counters = counters
        self._textures: dict[str, tuple] = {}    # name -> (attachment, texture, view)
        # host image name -> (key, [(buffer, row_bytes) free for the next frame])
        self._readbacks: dict[str, tuple] = {}

    def texture(self, att):
        """(GPU texture, view) for attachment ``att``, created when new or changed."""
        have = self._textures.get(att.name)
        if have is not None and have[0].same_texture(att):
            return have[1], have[2]
        import wgpu
        w, h = att.size
        lim = self.device.limits.get("max-texture-dimension-2d", 8192)
        if max(w, h) > lim:
            raise BadInputError(f"image size {w}x{h} is over this device's limit of {lim} "
                                "pixels per side")
        U = wgpu.TextureUsage
        usage = U.RENDER_ATTACHMENT | (U.COPY_SRC if att.samples == 1 else 0)
        if "sampled" in att.usage:          # read by a later pass as a texture
            usage |= U.TEXTURE_BINDING
        if "storage" in att.usage:          # written by a compute pass
            usage |= U.STORAGE_BINDING
        tex = self.device.create_texture(label=att.name, size=(w, h, 1), format=att.format,
                                         sample_count=att.samples, usage=usage)
        view = tex.create_view()
        self._textures[att.name] = (att, tex, view)
        self.counters["targets_created"] += 1
        return tex, view

    def readback(self, image, timestamps: bool):
        """(buffer, bytes per row) to copy host image ``image`` through: a free one of
        this image's size and format, else a new one. The frame holds it until it gives
        it back with :meth:`release`."""
        import wgpu
        bpp = PIXEL[image.format][0]
        w, h = image.size
        row = (bpp * w + 255) // 256 * 256
        key = (image, timestamps)
        have = self._readbacks.get(image.name)
        if have is None or have[0] != key:    # a new size or format: the old ones go
            have = self._readbacks[image.name] = (key, [])
        if have[1]:
            return have[1].pop()
        size = row * h + (TIMESTAMP_BYTES if timestamps else 0)
        buf = self.device.create_buffer(
            label=f"readback {image.name}", size=size,
            usage=wgpu.BufferUsage.COPY_DST | wgpu.BufferUsage.MAP_READ)
        self.counters["readback_buffers_created"] += 1
        return buf, row

    def release(self, image, timestamps: bool, buf, row: int):
        """Take back a readback buffer (unmapped) for the next frame of the same image."""
        have = self._readbacks.get(image.name)
        if have is not None and have[0] == (image, timestamps):
            have[1].append((buf, row))

    def clear(self):
        self._textures.clear()
        self._readbacks.clear()


def start_map(buf):
    """Ask for ``buf`` to be mapped for reading once the GPU has written it (call right
    after the submit that copies into it); returns the promise :func:`read_image` waits on.

    wgpu-py 0.32's ``map_async(READ)`` first submits an empty command buffer (a fix for
    data written through a mapping and not yet submitted, wgpu-native issue 305; ours is
    written by a copy already submitted), and on lavapipe that submit waits for the frame
    before it: the map would block for the whole frame. Its mode "READ_NOSYNC" skips
    that submit; a wgpu-py without it gets the plain READ."""
    try:
        return buf.map_async("READ_NOSYNC")
    except (ValueError, KeyError, TypeError, AttributeError):
        return buf.map_async(1)  # MapMode.READ


def read_image(buf, row_bytes: int, image, mapping=None) -> tuple[np.ndarray, memoryview]:
    """Map ``buf`` (or wait for ``mapping``, its :func:`start_map`) and copy host image
    ``image`` out of it: ((H, W, 4) array, the mapped memory for any timestamps behind
    the image). The caller unmaps ``buf``."""
    w, h = image.size
    bpp, dtype = PIXEL[image.format]
    (mapping or start_map(buf)).sync_wait()
    mem = buf.read_mapped(copy=False)  # a view of the mapping: one copy below
    raw = np.frombuffer(mem, np.uint8, row_bytes * h).reshape(h, row_bytes)
    img = raw[:, :bpp * w].copy().view(dtype).reshape(h, w, 4)
    del raw  # no array may point into the mapping once it is unmapped
    return img, mem
