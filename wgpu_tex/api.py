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


MODEL_KINDS = ("a path (.t or any mesh format trimesh reads: .obj .ply .stl .off .glb "
               ".gltf ...)", "a trimesh.Trimesh or trimesh.Scene", "a (vertices, faces) pair "
               "of arrays", "a wgpu_tex Mesh", "'builtin:NAME'", "None (the built-in model)")


def _array_mesh(pair) -> Mesh:
    """A Mesh from (vertices (V, 3) of any real dtype, faces (T, 3) of integers)."""
    verts, faces = (np.asarray(a) for a in pair)
    if verts.dtype.kind not in "uif" or verts.ndim != 2 or verts.shape[1] != 3:
        raise BadInputError(f"vertices must be a (V, 3) array of real numbers, got shape "
                            f"{verts.shape} of {verts.dtype}", "model (vertices, faces)")
    if faces.size == 0:
        raise BadInputError("no faces: a point cloud cannot be drawn", "model (vertices, faces)")
    if faces.dtype.kind not in "ui" or faces.ndim != 2 or faces.shape[1] != 3:
        raise BadInputError(f"faces must be a (T, 3) array of integers, got shape "
                            f"{faces.shape} of {faces.dtype}", "model (vertices, faces)")
    if faces.min() < 0 or faces.max() >= len(verts):
        raise BadInputError(f"faces index vertices {int(faces.min())}..{int(faces.max())}, "
                            f"outside 0..{len(verts) - 1}", "model (vertices, faces)")
    with np.errstate(over="ignore"):        # float128 beyond float64: refused as non-finite
        verts = verts.astype(np.float64)
    return Mesh(verts, faces, name="arrays")


def _mesh(model) -> Mesh | None:
    """``model`` (see :data:`MODEL_KINDS`) as a validated Mesh; BadInputError naming what
    was given and what is accepted."""
    from wgpu_tex.io.meshes import mesh_from_trimesh, validate_mesh
    if model is None:
        return None
    if isinstance(model, Mesh):
        return validate_mesh(model, f"model (Mesh {model.name!r})")
    if isinstance(model, str) and model.startswith("builtin:"):
        return builtin_mesh(model.split(":", 1)[1])
    if isinstance(model, (str, os.PathLike)):
        from wgpu_tex.io import load_mesh
        return load_mesh(model)
    if type(model).__module__.split(".")[0] == "trimesh":
        where = f"model ({type(model).__name__})"
        return validate_mesh(mesh_from_trimesh(model, where, name="trimesh"), where)
    if isinstance(model, (tuple, list)) and len(model) == 2:
        return validate_mesh(_array_mesh(model), "model (vertices, faces)")
    raise BadInputError(f"model: got {type(model).__module__}.{type(model).__qualname__}; "
                        "accepted: " + "; ".join(MODEL_KINDS))


def _texture(tech, texture, volume_size=None) -> Texture | None:
    from wgpu_tex.scene.texels import texture_data
    dim = tech.texture.dimension
    if texture is None:
        return None
    if isinstance(texture, Texture):
        if texture.dimension != dim:
            raise BadInputError(f"the {tech.name} technique needs a {dim.upper()} texture, got "
                                f"a {texture.dimension.upper()} one ({texture.label!r})")
        return texture
    if isinstance(texture, (str, os.PathLike)):
        if dim == "3d":
            return volume_from_file(texture, volume_size)
        return texture_from_file(texture)
    data = texture_data(texture, dim, f"{tech.name} texture ({type(texture).__name__})")
    return Texture3D(data, label="array") if dim == "3d" else Texture2D(data, label="array")


def make_object(technique: str, model=None, texture=None, *, volume_size=None,
                rotate=(0.0, 0.0, 0.0), wrap=None, filter=None, border_color=None,
                offset=(0.0, 0.0, 0.0), **options) -> SceneObject:
    """One scene object for ``technique`` (carve, mirror, torus, or any registered).

    ``model``: a path (every mesh format trimesh reads; glTF/GLB and other scenes are
    flattened with their node transforms), a ``trimesh.Trimesh`` or ``trimesh.Scene``, a
    ``(vertices, faces)`` pair of arrays, a Mesh, "builtin:NAME", or None for the
    technique's built-in model (techniques with a compute stage generate their geometry
    and take none). ``texture``: a path (a raw volume for 3D textures), an array (uint8,
    uint16 or float in [0, 1]; grey, RGB or RGBA), a PIL image or a Texture; None for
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

    ``model``: a path (.t or any mesh format trimesh reads), a trimesh Trimesh or Scene,
    a ``(vertices, faces)`` pair, a Mesh, or None for the built-in one. ``texture``: a
    path, an array, a PIL image or a Texture (a raw volume or a (D, H, W, C) array for
    carve), None for the built-in default. Other options: see :func:`make_object`."""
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
