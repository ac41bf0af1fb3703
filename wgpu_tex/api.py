"""The Python API: build a scene for one technique from paths/arrays and render it."""
from __future__ import annotations

import os

import numpy as np

from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.view import object_radius
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.scene import Light, Scene, SceneObject
from wgpu_tex.scene.textures import Texture, Texture2D, Texture3D, texture_from_file, volume_from_file

BUILTIN_MODELS = ("knot", "sphere", "tetrahedron")


def shipped_file(name: str):
    """A file from the shipped ``resources/`` folder (inside the package in a wheel, the
    top-level folder in a source checkout)."""
    from pathlib import Path
    here = Path(__file__).resolve().parent
    for cand in (here / "resources" / name, here.parent / "resources" / name):
        if cand.is_file():
            return cand
    raise BadInputError(f"shipped resource {name!r} not found next to {here}")


def builtin_mesh(name: str = "knot") -> Mesh:
    """A model the project generates (knot, sphere) or ships (tetrahedron)."""
    from wgpu_tex.scene import procedural
    if name == "knot":
        pos, tri = procedural.torus_knot_mesh()
    elif name == "sphere":
        pos, tri = procedural.icosphere(4)
    elif name == "tetrahedron":
        from wgpu_tex.io import read_t
        return read_t(shipped_file("tetrahedron.t"))
    else:
        raise BadInputError(f"unknown built-in model {name!r} ({', '.join(BUILTIN_MODELS)})")
    return Mesh(pos, tri, name=name)


def _mesh(model) -> Mesh | None:
    if model is None:
        return None
    if isinstance(model, Mesh):
        return model
    if isinstance(model, str) and model.startswith("builtin:"):
        return builtin_mesh(model.split(":", 1)[1])
    from wgpu_tex.io import load_mesh
    return load_mesh(model)


def _texture(tech, texture, volume_size=None) -> Texture | None:
    if texture is None or isinstance(texture, Texture):
        return texture
    if isinstance(texture, (str, os.PathLike)):
        if tech.texture.dimension == "3d":
            return volume_from_file(texture, volume_size)
        return texture_from_file(texture)
    arr = np.asarray(texture)
    return Texture3D(arr) if arr.ndim == 4 else Texture2D(arr)


def make_object(technique: str, model=None, texture=None, *, volume_size=None,
                rotate=(0.0, 0.0, 0.0), wrap=None, filter=None, border_color=None,
                offset=(0.0, 0.0, 0.0), **options) -> SceneObject:
    """One scene object for ``technique`` (carve, mirror, torus, or any registered).

    ``model``: a mesh path, a Mesh, "builtin:NAME", or None for the technique's built-in
    model (techniques with a compute stage generate their geometry and take none).
    ``texture``: a path (a raw volume for 3D textures), an array or a Texture; None for
    the technique's built-in default; ``wrap``/``filter``/``border_color`` set its
    sampling. ``options``: the technique's own (mirror ``lookup``; torus ``radii``,
    ``segments``, ``tiles``); options a technique does not take are ignored."""
    from wgpu_tex import techniques
    tech = techniques.get(technique)
    mesh = None
    if tech.compute is None:
        mesh = _mesh(model) or builtin_mesh(tech.default_model or "knot")
    tex = _texture(tech, texture, volume_size)
    if tex is not None or wrap or filter or border_color:
        if tex is None:
            base = techniques.default_texture(tech.texture.default)
            tex = Texture(base.data, filter=base.filter, wrap=base.wrap, mipmaps=base.mipmaps,
                          label=base.label)
        if filter:
            tex.set_filter(filter)
        if wrap or border_color:
            tex.set_wrap(wrap or tex.wrap, border_color)
    params = tech.params_for(options, tex)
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
    from wgpu_tex.gpu.renderer import default_renderer
    obj = make_object(technique, model, texture, **object_options)
    scene = make_scene([obj], size=size, projection=projection, fovy=fovy, zoom=zoom,
                       light=light, background=background, msaa=msaa)
    return (renderer or default_renderer()).render(scene)


def layout_row(objects, spacing: float = 2.1) -> list:
    """Scale every object to unit radius and place them side by side along x, centred."""
    n = len(objects)
    for k, obj in enumerate(objects):
        obj.scale = 1.0 / object_radius(obj)
        obj.offset = ((k - (n - 1) / 2.0) * spacing, 0.0, 0.0)
    return list(objects)
