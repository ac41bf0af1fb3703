"""The Python API: build a scene for one technique from paths/arrays and render it."""
from __future__ import annotations

import os

import numpy as np

from .errors import BadInputError
from .mesh import Mesh
from .scene import Light, Scene, SceneObject
from .textures import Texture, Texture2D, Texture3D, texture_from_file, volume_from_file

BUILTIN_MODEL = "knot"


def resource_path(name: str):
    """A file from the shipped resources/ folder (inside the package in a wheel, the
    top-level folder in a source checkout)."""
    from pathlib import Path
    here = Path(__file__).resolve().parent
    for cand in (here / "resources" / name, here.parent / "resources" / name):
        if cand.is_file():
            return cand
    raise BadInputError(f"shipped resource {name!r} not found next to {here}")


def builtin_mesh(name: str = BUILTIN_MODEL) -> Mesh:
    """A model the project generates itself (no --model given)."""
    from . import resources
    if name == "knot":
        pos, tri = resources.torus_knot_mesh()
    elif name == "sphere":
        pos, tri = resources.icosphere(4)
    elif name == "tetrahedron":
        from .io import read_t
        return read_t(resource_path("tetrahedron.t"))
    else:
        raise BadInputError(f"unknown built-in model {name!r} (knot, sphere, tetrahedron)")
    return Mesh(pos, tri, name=name)


def _mesh(model) -> Mesh | None:
    if model is None:
        return None
    if isinstance(model, Mesh):
        return model
    if isinstance(model, str) and model.startswith("builtin:"):
        return builtin_mesh(model.split(":", 1)[1])
    from .io import load_mesh
    return load_mesh(model)


def _texture(technique: str, texture, volume_size=None) -> Texture | None:
    if texture is None or isinstance(texture, Texture):
        return texture
    if isinstance(texture, (str, os.PathLike)):
        if technique == "carve":
            return volume_from_file(texture, volume_size)
        return texture_from_file(texture)
    arr = np.asarray(texture)
    return Texture3D(arr) if arr.ndim == 4 else Texture2D(arr)


def _pair(value, name, cast=float):
    if value is None:
        return None
    if isinstance(value, str):
        parts = value.replace("x", ",").split(",")
    else:
        parts = list(value)
    if len(parts) != 2:
        raise BadInputError(f"{name} takes two values, got {value!r}")
    try:
        return tuple(cast(p) for p in parts)
    except (TypeError, ValueError):
        raise BadInputError(f"{name} takes two numbers, got {value!r}") from None


def make_object(technique: str, model=None, texture=None, *, volume_size=None,
                rotate=(0.0, 0.0, 0.0), wrap=None, filter=None, border_color=None,
                lookup=None, radii=None, segments=None, tiles=None, offset=(0.0, 0.0, 0.0)
                ) -> SceneObject:
    """One scene object for ``technique`` (carve, mirror, torus)."""
    from . import techniques
    tech = techniques.get(technique)
    params = {}
    if lookup is not None:
        params["lookup"] = lookup
    if technique == "torus":
        if radii is not None:
            params["radii"] = _pair(radii, "radii")
        if segments is not None and segments != "auto":
            params["segments"] = _pair(segments, "segments", int)
        if tiles is not None:
            params["tiles"] = _pair(tiles, "tiles")
    tech.constants_for(params)  # validate early
    mesh = None
    if technique != "torus":
        mesh = _mesh(model) or builtin_mesh("sphere" if technique == "mirror" else BUILTIN_MODEL)
    tex = _texture(technique, texture, volume_size)
    if tex is not None or wrap or filter or border_color:
        if tex is None:
            from .defaults import default_texture
            base = default_texture(tech.default_texture)
            tex = Texture(base.data, filter=base.filter, wrap=base.wrap, mipmaps=base.mipmaps,
                          label=base.label)
        if filter:
            tex.set_filter(filter)
        if wrap or border_color:
            tex.set_wrap(wrap or tex.wrap, border_color)
    if technique == "torus":  # tiles default from the texture's aspect; validate early
        from .techniques import torus
        params.setdefault("tiles", torus.default_tiles_for(params, tex))
        torus.radii(params), torus.segments(params), torus.tiles(params)
    return SceneObject(technique, mesh=mesh, texture=tex, rotation=tuple(rotate),
                       offset=tuple(offset), params=params)


def make_scene(objects, *, size=512, projection="perspective", fovy=40.0, zoom=1.0,
               light=True, background=(0.1, 0.1, 0.12), msaa=4) -> Scene:
    if isinstance(size, (int, np.integer)):
        size = (int(size), int(size))
    return Scene(list(objects), size=tuple(size), projection=projection, fovy=fovy, zoom=zoom,
                 background=background, light=Light(enabled=bool(light)), msaa=msaa)


def render(technique: str, model=None, texture=None, *, size=512, projection="perspective",
           fovy=40.0, zoom=1.0, light=True, background=(0.1, 0.1, 0.12), msaa=4,
           renderer=None, **object_options) -> np.ndarray:
    """Render one object with ``technique``; returns uint8 (H, W, 4), row 0 = top.

    ``model``: a path (.t, .obj, .ply, .stl, .off), a Mesh, or None for the built-in one.
    ``texture``: a path, an array or a Texture (a raw volume for carve), None for the
    built-in default. Other options: see :func:`make_object`."""
    from .renderer import default_renderer
    obj = make_object(technique, model, texture, **object_options)
    scene = make_scene([obj], size=size, projection=projection, fovy=fovy, zoom=zoom,
                       light=light, background=background, msaa=msaa)
    return (renderer or default_renderer()).render(scene)


def object_radius(obj: SceneObject) -> float:
    """The framing radius of ``obj`` before its scale (the renderer's: the bounding sphere
    about the bounding-box centre for meshes, R + r for the torus)."""
    if obj.mesh is not None:
        from .geometry import prepare_mesh
        return float(prepare_mesh(obj.mesh).radius)
    from .techniques import torus
    R, r = torus.radii(obj.params)
    return R + r


def layout_row(objects, spacing: float = 2.1) -> list:
    """Scale every object to unit radius and place them side by side along x, centred."""
    n = len(objects)
    for k, obj in enumerate(objects):
        obj.scale = 1.0 / object_radius(obj)
        obj.offset = ((k - (n - 1) / 2.0) * spacing, 0.0, 0.0)
    return list(objects)
