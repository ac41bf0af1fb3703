"""The techniques, as plain data: what each draws with, reads and needs.

A :class:`Technique` names its WGSL file, the vertex attributes its vertex stage takes, the
texture it samples (dimension and the built-in default resource), whether Phong lighting
applies and in which space, its override constants, the entry points and object
parameters its shader takes for an object, and an optional compute stage that generates
geometry.
The renderer turns these descriptions into pipelines; nothing here calls wgpu.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class ComputeStage:
    """A compute shader that writes an object's vertex and index buffers."""

    shader: str
    workgroup_size: int = 64


@dataclass(frozen=True)
class Technique:
    name: str
    shader: str                     # file in wgsl/, entry points vs_main / fs_main
    attributes: tuple[str, ...]     # vertex buffers, in location order: position, normal, uv
    texture_dimension: str          # "2d" or "3d"
    default_texture: str            # resource name in resources.DEFAULTS
    lit: bool = True
    compute: ComputeStage | None = None
    summary: str = ""
    # Pipeline override constants chosen by object parameters:
    # (parameter, WGSL override name, {choice: value}, default choice)
    overrides: tuple = ()
    # Where Phong is evaluated (lit techniques): "object" (the uploaded positions) or
    # "texture" (carve's tc = p * scale + offset); the renderer puts the eye and the
    # light there (common.wgsl, Object.lit_*).
    lighting_space: str = "object"
    # (vertex, fragment) entry points for an object's params; None: vs_main, fs_main
    entry_points: Callable[[dict], tuple[str, str]] | None = None
    # Object.params (vec4) for an object's params; None: zeros
    shader_params: Callable[[dict], tuple] | None = None

    def constants_for(self, params: dict) -> dict:
        """The override constants for an object's ``params`` (validated)."""
        from ..errors import BadInputError
        out = {}
        for param, const, choices, default in self.overrides:
            choice = params.get(param, default)
            if choice not in choices:
                raise BadInputError(f"{self.name}: {param} must be one of "
                                    f"{', '.join(map(str, choices))}, not {choice!r}")
            out[const] = choices[choice]
        return out

    def entry_points_for(self, params: dict) -> tuple[str, str]:
        return self.entry_points(params) if self.entry_points else ("vs_main", "fs_main")

    def shader_params_for(self, params: dict) -> tuple:
        return tuple(self.shader_params(params)) if self.shader_params else (0.0, 0.0, 0.0, 0.0)

    def needed(self, scene) -> bool:
        """Whether ``scene`` draws anything with this technique."""
        return any(o.technique == self.name and o.visible for o in scene.objects)



# The LOD_BIAS override's choices (mip levels added to the footprint's; see the shaders)
LOD_BIASES = {b: b for b in (0.0, -0.25, -0.5, -0.75, -1.0, -1.25, -1.5)}


def registry() -> dict[str, Technique]:
    from . import carve, mirror, torus
    return {t.name: t for t in (carve.TECHNIQUE, mirror.TECHNIQUE, torus.TECHNIQUE)}


def get(name: str) -> Technique:
    from ..errors import BadInputError
    techs = registry()
    if name not in techs:
        raise BadInputError(f"unknown technique {name!r}; choose from {', '.join(techs)}")
    return techs[name]
