"""The typed resources a frame's passes read and write (plain, hashable data).

A resource is named (the name is unique within a frame) and says what it is: a render
attachment with its format, size and sample count, an object's geometry (vertex and index
buffers), a texture sampled by draws with its dimension, the frame's uniform block, or the
image read back to the host. The graph compares resources by value; ``describe()`` is what
``--explain`` prints.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Attachment:
    """A texture rendered into: colour or depth, ``samples`` > 1 for MSAA. ``clear`` is
    the RGBA a colour attachment starts the frame with (alpha 0 where coverage is an
    output: the resolved alpha is then each pixel's coverage). ``usage``: what else a
    later pass does with it beyond rendering and copying, "sampled" (read as a texture)
    and "storage" (written by a compute pass); only what a pass needs is asked for, so
    the frame's targets keep the plainest usage (and a GPU its compression)."""

    name: str
    format: str
    size: tuple
    samples: int = 1
    clear: tuple = (0.0, 0.0, 0.0, 0.0)
    usage: tuple = ()

    def describe(self) -> str:
        w, h = self.size
        ms = f" x{self.samples}" if self.samples > 1 else ""
        return f"{self.name} ({self.format} {w}x{h}{ms})"

    def same_texture(self, other) -> bool:
        """Whether ``other`` can use this attachment's texture (the clear is per frame)."""
        return ((self.format, self.size, self.samples, self.usage)
                == (other.format, other.size, other.samples, other.usage))


@dataclass(frozen=True)
class SampledTexture:
    """A texture read by draws through a sampler."""

    name: str
    dimension: str          # "2d" or "3d"

    def describe(self) -> str:
        return f"{self.name} ({self.dimension} texture)"


@dataclass(frozen=True)
class Geometry:
    """One object's vertex buffers (by attribute) and its index buffer."""

    name: str
    attributes: tuple = ()

    def describe(self) -> str:
        return f"{self.name} ({'+'.join(self.attributes)} + index buffers)"


@dataclass(frozen=True)
class FrameUniforms:
    """The frame's uniform block (camera and light: ``common.wgsl``'s ``Frame``)."""

    name: str = "frame"

    def describe(self) -> str:
        return f"{self.name} (uniform buffer)"


@dataclass(frozen=True)
class HostImage:
    """Pixels copied back to the host: an (H, W, 4) array of ``dtype``."""

    name: str
    format: str
    size: tuple

    def describe(self) -> str:
        w, h = self.size
        return f"{self.name} (host {self.format} {w}x{h})"


def describe(resource) -> str:
    """What ``--explain`` prints for ``resource`` (a typed resource, or a plain name)."""
    return resource.describe() if hasattr(resource, "describe") else str(resource)


def name_of(resource) -> str:
    return getattr(resource, "name", resource)
