"""carve: solid texturing from a 3D texture, as if the model were cut from a block.

Texture coordinates are positions mapped uniformly into the bounding box (computed in the
vertex stage from the per-object carve offset and scale); the volume is sampled trilinearly
and clamped by default, since repeat wraps tc = 1.0 back to 0 and shows a seam along the
box's faces."""
from . import Technique

TECHNIQUE = Technique(
    name="carve",
    shader="carve.wgsl",
    attributes=("position", "normal"),
    texture_dimension="3d",
    default_texture="marble",
    lit=True,
    summary="3D (solid) texture: the model looks carved from a block of marble",
)
