"""The Mesh type shared by loaders, geometry and techniques."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from wgpu_tex.scene.material import MeshPart


@dataclass(eq=False)
class Mesh:
    """A triangle mesh: float64 positions (V, 3), int64 triangles (T, 3), optional float32
    vertex normals (V, 3), float32 texture coordinates (V, 2; v runs up the image, see
    :mod:`wgpu_tex.scene.material`) and float32 RGBA vertex colours (V, 4) in [0, 1].

    ``parts``: the model's materials, each over a range of triangles (empty: a bare
    mesh). ``frame``: the vertices whose bounding box centres and frames the mesh (bool
    (V,); None: those the triangles reference), so that the parts of one model, each drawn
    as its own object over the model's whole vertex array, share the model's centre."""

    positions: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    colors: np.ndarray | None = None
    parts: tuple[MeshPart, ...] = ()
    frame: np.ndarray | None = None
    name: str = field(default="mesh")
    # the analytic shape a generated mesh approximates ("sphere": the unit sphere about the
    # origin), for techniques that shade it exactly (mirror ``surface``); None: a plain mesh
    analytic: str | None = None

    def __post_init__(self):
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float64).reshape(-1, 3)
        self.triangles = np.ascontiguousarray(self.triangles, dtype=np.int64).reshape(-1, 3)
        if self.normals is not None:
            self.normals = np.ascontiguousarray(self.normals, dtype=np.float32).reshape(-1, 3)
        if self.uvs is not None:
            self.uvs = np.ascontiguousarray(self.uvs, dtype=np.float32).reshape(-1, 2)
        if self.colors is not None:
            self.colors = np.ascontiguousarray(self.colors, dtype=np.float32).reshape(-1, 4)
        self.parts = tuple(self.parts)

    @property
    def n_vertices(self) -> int:
        return len(self.positions)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)
