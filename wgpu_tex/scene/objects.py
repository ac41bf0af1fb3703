"""Scenes as plain data: objects (technique, mesh or generator parameters, texture,
rotation, placement) plus camera, lighting and output settings."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.scene.textures import Texture


@dataclass
class Light:
    """Directional light above the scene (no attenuation) and Phong coefficients."""

    direction: tuple = (0.3, 1.0, 0.6)   # toward the light, world space
    ambient: float = 0.25
    diffuse: float = 0.65
    specular: float = 0.35
    shininess: float = 32.0
    enabled: bool = True

    def unit_direction(self) -> np.ndarray:
        d = np.asarray(self.direction, dtype=np.float64)
        n = np.linalg.norm(d)
        if not np.isfinite(n) or n == 0:
            raise BadInputError(f"light direction must be a non-zero vector, got {self.direction}")
        return d / n


@dataclass(eq=False)
class SceneObject:
    """One object. ``mesh`` is None for generated geometry (the torus); ``texture`` None
    means the technique's built-in default; ``params`` holds technique options (mirror
    ``lookup``, torus ``radii``/``segments``/``tiles``). ``scale`` and ``offset`` place
    the object (centred on its bounding box) in a scene with several objects."""

    technique: str
    mesh: Mesh | None = None
    texture: Texture | None = None
    rotation: tuple = (0.0, 0.0, 0.0)
    offset: tuple = (0.0, 0.0, 0.0)
    scale: float = 1.0
    params: dict = field(default_factory=dict)
    visible: bool = True

    def __post_init__(self):
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise BadInputError(f"object scale must be positive and finite, got {self.scale}")


@dataclass(eq=False)
class Scene:
    objects: list = field(default_factory=list)
    size: tuple = (512, 512)
    projection: str = "perspective"
    fovy: float = 40.0
    zoom: float = 1.0
    background: tuple = (0.1, 0.1, 0.12)
    light: Light = field(default_factory=Light)
    msaa: int = 4

    def __post_init__(self):
        w, h = self.size
        if not (isinstance(w, (int, np.integer)) and isinstance(h, (int, np.integer)) and w > 0 and h > 0):
            raise BadInputError(f"image size must be positive integers, got {self.size}")
        if self.msaa not in (1, 4):
            raise BadInputError(f"msaa must be 1 or 4 (WebGPU supports these), got {self.msaa}")
        bg = tuple(float(c) for c in self.background)
        if len(bg) != 3 or not all(0.0 <= c <= 1.0 for c in bg):
            raise BadInputError(f"background must be three values in [0, 1], got {self.background}")
        self.background = bg
