"""mirror: a mirror object lit by a spherical environment map sampled as a 2D texture."""
from . import Technique

TECHNIQUE = Technique(
    name="mirror",
    shader="mirror.wgsl",
    attributes=("position", "normal"),
    texture_dimension="2d",
    default_texture="hills",
    lit=False,
    overrides=(("lookup", "LOOKUP", {"normal": 0, "reflect": 1}, "reflect"),),
    summary="sphere-map environment reflection, no cube map",
)
