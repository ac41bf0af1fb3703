"""wgpu_tex: texturing 3D models with WebGPU (wgpu-py): solid carving, sphere-map
mirrors, a compute-generated torus, and a model's own texture (uv)."""
from wgpu_tex.api import RenderResult, make_object, make_objects, make_scene, render
from wgpu_tex.display import show, view
from wgpu_tex.errors import BadInputError, GPUError
from wgpu_tex.scene import CameraSpec, Light
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.scene.textures import Texture, Texture2D, Texture3D

__all__ = ["render", "batch", "make_object", "make_objects", "make_scene", "RenderResult", "show", "view",
           "CameraSpec",
           "Light", "BadInputError", "GPUError", "Mesh", "Texture", "Texture2D", "Texture3D"]
__version__ = "0.1.0"


def batch(jobs, executor: str = "local", **options):
    """Render many jobs, yielding results as they finish: see :func:`wgpu_tex.apps.batch.batch`."""
    from wgpu_tex.apps.batch import batch as run
    return run(jobs, executor, **options)
