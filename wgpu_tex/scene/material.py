"""A model's own surface description, as its file gives it (OBJ/MTL, glTF, PLY): plain
data that the loaders fill in and the ``uv`` technique draws. Nothing here renders.

Conventions, decided once: ``Mesh.uvs`` keep the OBJ/trimesh convention (v runs up the
image: v = 0 is the bottom row), whatever the file's; the glTF reader converts its
(v-down) coordinates with v' = 1 - v. ``uv_transform`` (glTF's KHR_texture_transform)
acts in the image convention (origin at the top-left, v down), on ``(u, 1 - v, 1)``.
``image`` row 0 is the top of the image file. Metallic-roughness PBR, normal, occlusion
and emissive maps are not read: only the base colour."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")
WRAPS = ("repeat", "clamp", "mirror")
FILTERS = ("linear", "nearest")


@dataclass(eq=False)
class Material:
    """The base colour of one part of a model.

    ``base_color``: RGBA factor in [0, 1] (glTF baseColorFactor; OBJ Kd with d as alpha).
    ``image``: the base-colour texture, uint8 (H, W, 4), row 0 = top, or None (the factor
    alone); ``image_name`` names its file for messages. ``wrap`` (u, v) and ``filter``
    come from the file's sampler (glTF) or the defaults (repeat, linear). ``alpha_mode``
    MASK discards fragments whose alpha is below ``alpha_cutoff``; BLEND is drawn as MASK
    at 0.5 (no sorting of transparent surfaces). ``uv_transform``: 3x3 float64 matrix on
    (u, 1 - v, 1) (identity unless the file has KHR_texture_transform)."""

    name: str = "material"
    base_color: tuple = (1.0, 1.0, 1.0, 1.0)
    image: np.ndarray | None = None
    image_name: str = ""
    wrap: tuple = ("repeat", "repeat")
    filter: str = "linear"
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    uv_transform: np.ndarray = field(default_factory=lambda: np.eye(3))
    double_sided: bool = False

    @property
    def cutoff(self) -> float | None:
        """The alpha below which fragments are discarded, or None (opaque)."""
        if self.alpha_mode == "MASK":
            return float(self.alpha_cutoff)
        return 0.5 if self.alpha_mode == "BLEND" else None


@dataclass(eq=False)
class MeshPart:
    """Triangles ``first .. first + count - 1`` of a Mesh, drawn with ``material``."""

    first: int
    count: int
    material: Material
