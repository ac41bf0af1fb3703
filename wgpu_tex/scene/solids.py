"""Procedural solid textures generated on the GPU, as plain data.

:class:`SolidTexture` is a 3D :class:`~wgpu_tex.scene.textures.Texture` whose level 0 a
compute shader writes (``wgsl/solids_gen.wgsl``) at any size the device allows, from the
random lattices its seed gives (``procedural.solid_lattices``, cheap: at most 32^3
values each), uploaded as one small buffer. Its CPU twin, the generator in
``procedural.SOLIDS``, is the truth it is tested against (within 1 level of 255); the CPU
texels are made only when something on the host asks for ``data`` (the CPU reference, an
export, clamp-to-border padding). :class:`GeneratedTexels` is what the GPU side is given.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from wgpu_tex.errors import BadInputError
from wgpu_tex.scene import procedural
from wgpu_tex.scene.textures import Texture, _versions

SOLID_NAMES = tuple(procedural.SOLIDS)        # marble, wood
MAX_SIDE = 2048                               # WebGPU's default max-texture-dimension-3d


@dataclass(frozen=True, eq=False)
class GeneratedTexels:
    """Level 0 of a texture made by a compute shader: ``entry_point`` in the solids
    shader, ``size`` (X, Y, Z), ``lattice`` (flat float32) and ``layers`` ((offset, nx, ny,
    nz) of each lattice in it). ``key`` identifies the texels."""

    entry_point: str
    size: tuple
    lattice: np.ndarray
    layers: tuple
    key: tuple


def check_solid(name) -> str:
    if name not in procedural.SOLIDS:
        raise BadInputError(f"unknown procedural volume {name!r}; choose from "
                            f"{', '.join(SOLID_NAMES)}")
    return name


def solid_dims(size) -> tuple:
    """(X, Y, Z) of ``size`` (an int: a cube), each side 1..MAX_SIDE (the device may
    allow less: checked when the texture is made)."""
    if isinstance(size, (int, np.integer)) and not isinstance(size, bool):
        size = (size,) * 3
    try:
        dims = tuple(int(s) for s in size)
    except (TypeError, ValueError):
        raise BadInputError(f"volume size must be an int or (X, Y, Z), got {size!r}") from None
    if len(dims) != 3 or not all(1 <= d <= MAX_SIDE for d in dims):
        raise BadInputError(f"volume size must be 3 sides in [1, {MAX_SIDE}], got {size!r}")
    return dims


def check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise BadInputError(f"volume seed must be a whole number >= 0, got {seed!r}")
    return int(seed)


@functools.lru_cache(maxsize=16)      # asked for by every frame's passes
def _texels(name: str, dims: tuple, seed: int) -> GeneratedTexels:
    lats = procedural.solid_lattices(name, seed)
    layers, offset = [], 0
    for lat in lats:
        nz, ny, nx = lat.shape
        layers.append((offset, nx, ny, nz))
        offset += lat.size
    flat = np.concatenate([lat.ravel() for lat in lats]).astype(np.float32)
    flat.setflags(write=False)
    return GeneratedTexels(f"cs_{name}", dims, flat, tuple(layers), (name, dims, seed))


def generated_texels(name: str, size, seed: int = 0) -> GeneratedTexels:
    """What the GPU needs to make solid ``name`` at ``size`` for ``seed``."""
    return _texels(check_solid(name), solid_dims(size), check_seed(seed))


class SolidTexture(Texture):
    """Procedural volume ``solid`` (marble, wood) of ``size`` (int or (X, Y, Z)) and
    ``seed``, made on the GPU; sampled like any 3D texture (clamped and mipmapped by
    default). ``data`` is the CPU generator's volume, made on first use."""

    def __init__(self, solid: str = "marble", size=128, seed: int = 0, **kw):
        self.solid = check_solid(solid)
        self.dims = solid_dims(size)
        self.seed = check_seed(seed)
        self._cpu = None
        kw.setdefault("wrap", "clamp")
        kw.setdefault("mipmaps", True)
        X, Y, Z = self.dims
        kw.setdefault("label", f"{solid} {X}x{Y}x{Z} seed {seed} (GPU)")
        super().__init__(None, **kw)

    @property
    def data(self):
        if self._cpu is None:
            self._cpu = procedural.SOLIDS[self.solid](self.dims, self.seed)
            self._cpu.setflags(write=False)
        return self._cpu

    @data.setter
    def data(self, value):
        if value is not None:
            raise BadInputError(f"{self.label}: a procedural volume's texels are generated; "
                                "make a Texture3D from an array instead")

    def _check_data(self):
        pass

    def set_data(self, data):
        self.data = data
        return self

    @property
    def dimension(self) -> str:
        return "3d"

    @property
    def size(self) -> tuple:
        return self.dims

    def generator(self):
        # clamp-to-border pads the texels by one texel: that padding is the CPU's
        return None if self.wrap == "border" else generated_texels(self.solid, self.dims, self.seed)

    def copy(self) -> "SolidTexture":
        out = SolidTexture(self.solid, self.dims, self.seed, filter=self.filter,
                           wrap=self.wrap, border_color=self.border_color,
                           mipmaps=self.mipmaps, label=self.label,
                           anisotropy=self.anisotropy, mip_filter=self.mip_filter)
        out._cpu = self._cpu
        out.version = next(_versions)
        return out
