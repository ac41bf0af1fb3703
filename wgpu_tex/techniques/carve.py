"""carve: solid texturing from a 3D texture, as if the model were cut from a block.

Texture coordinates are positions mapped uniformly into the bounding box (computed in the
vertex stage from the per-object carve offset and scale); the volume is sampled trilinearly
and clamped by default, since repeat wraps tc = 1.0 back to 0 and shows a seam along the
box's faces. ``lod_bias`` (default -0.75) sharpens the mip level of a mipmapped volume
(3D mipmaps are on by default: measured RMS 3.68 -> 2.46 at 128 px, bench/TIME_VS_ERROR.md).
Phong is evaluated in texture-coordinate space, where tc is also the shaded point."""
from . import LOD_BIASES, Technique

TECHNIQUE = Technique(
    name="carve",
    shader="carve.wgsl",
    attributes=("position", "normal"),
    texture_dimension="3d",
    default_texture="marble",
    lit=True,
    overrides=(("lod_bias", "LOD_BIAS", LOD_BIASES, -0.75),),
    lighting_space="texture",
    summary="3D (solid) texture: the model looks carved from a block of marble",
)
