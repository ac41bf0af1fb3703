"""wgpu_tex: texturing 3D models with WebGPU (wgpu-py): solid carving, sphere-map
mirrors, a compute-generated torus, and a model's own texture (uv)."""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, Iterable, Iterator

from wgpu_tex.api import (RenderResult, export_html, make_object, make_objects, make_scene,
                          render)
from wgpu_tex.display import inline, show, view
from wgpu_tex.errors import BadInputError, GPUError
from wgpu_tex.scene import CameraSpec, Light
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.scene.textures import Texture, Texture2D, Texture3D

if TYPE_CHECKING:
    from wgpu_tex.apps.batch import Result
    from wgpu_tex.gpu.renderer import Renderer

__all__ = ["render", "export_html", "batch", "make_object", "make_objects", "make_scene", "RenderResult", "show",
           "inline", "view", "Renderer", "CameraSpec",
           "Light", "BadInputError", "GPUError", "Mesh", "Texture", "Texture2D", "Texture3D"]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    """``wgpu_tex.Renderer``, imported on first use: the GPU modules stay out of
    ``import wgpu_tex``."""
    if name == "Renderer":
        from wgpu_tex.gpu.renderer import Renderer
        return Renderer
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


def batch(jobs: Iterable[Any], executor: str = "local", **options: Any) -> Iterator[Result]:
    """Render many jobs, yielding results as they finish: see :func:`wgpu_tex.apps.batch.batch`."""
    from wgpu_tex.apps.batch import batch as run
    results: Iterator[Result] = run(jobs, executor, **options)
    return results
