"""The built-in default textures each technique falls back to, generated on demand and
cached for the process."""
from __future__ import annotations

from functools import lru_cache

from .textures import Texture, Texture2D, Texture3D


@lru_cache(maxsize=None)
def _marble() -> Texture:
    from .resources import marble_volume
    return Texture3D(marble_volume(128, seed=0), wrap="clamp", label="marble (procedural)")


@lru_cache(maxsize=None)
def _hills() -> Texture:
    from .resources import hills_probe
    return Texture2D(hills_probe(256), wrap="clamp", label="hills probe (procedural)")


@lru_cache(maxsize=None)
def _brick() -> Texture:
    from .resources import brick_texture
    return Texture2D(brick_texture(), wrap="repeat", label="brick (procedural)")


MAKERS = {"marble": _marble, "hills": _hills, "brick": _brick}


def default_texture(name: str) -> Texture:
    """The shared default texture called ``name`` (marble, hills, brick)."""
    return MAKERS[name]()
