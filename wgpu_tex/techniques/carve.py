"""carve: solid texturing from a 3D texture, as if the model were cut from a block.

Texture coordinates are positions mapped uniformly into the bounding box (computed in the
vertex stage from the object's unit-box transform); the volume is sampled trilinearly
and clamped by default, since repeat wraps tc = 1.0 back to 0 and shows a seam along the
box's faces. ``lod_bias`` (default -0.75) sharpens the mip level of the mipmapped volume
(bench/TIME_VS_ERROR.md has the measurements). Phong is evaluated in texture-coordinate
space (the unit box), where tc is also the shaded point. The default volume is the
procedural marble, 128^3."""
from wgpu_tex.techniques import LOD_BIASES, Technique, TextureSlot


def marble():
    from wgpu_tex.scene.procedural import marble_volume
    from wgpu_tex.scene.textures import Texture3D
    return Texture3D(marble_volume(128, seed=0), wrap="clamp", label="marble (procedural)")


TECHNIQUE = Technique(
    name="carve",
    shader="carve.wgsl",
    attributes=("position", "normal"),
    texture=TextureSlot("3d", "marble", marble),
    lit=True,
    default_model="knot",
    overrides=(("lod_bias", "LOD_BIAS", LOD_BIASES, -0.75),),
    lighting_space="unit_box",
    summary="3D (solid) texture: the model looks carved from a block of marble",
)
