"""wgpu_tex: texturing 3D models with WebGPU (wgpu-py): solid carving, sphere-map
mirrors, and a compute-generated torus."""
from .api import make_object, make_scene, render
from .errors import BadInputError, GPUError
from .mesh import Mesh
from .textures import Texture, Texture2D, Texture3D

__all__ = ["render", "make_object", "make_scene", "BadInputError", "GPUError", "Mesh",
           "Texture", "Texture2D", "Texture3D"]
__version__ = "0.1.0"
