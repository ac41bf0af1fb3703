"""uv: the model's own texture coordinates and material, lit by Phong like carve.

The model's file says what to draw (:mod:`wgpu_tex.io.models` reads it into a Mesh with
``parts``, each a :class:`~wgpu_tex.scene.material.Material`): the base-colour texture
at the model's texture coordinates, times the base-colour factor and the vertex colours.
A model with several materials is drawn as several objects, one per part, sharing the
model's frame (centre, rotation, framing). ``--texture FILE`` (``texture=``) replaces the
model's image in every part; ``--filter`` and ``--wrap`` apply as elsewhere, over the
file's sampler.

Orientation, decided once: the mesh's uvs have v running up the image (OBJ's convention;
the glTF reader converts glTF's v-down coordinates), and the image's row 0 is its top, so
the shader samples at (u, 1 - v). Alpha: MASK discards fragments below the cutoff; BLEND
is drawn as MASK at 0.5 (no sorting of transparent surfaces). Not drawn: metallic-roughness
PBR, normal, occlusion and emissive maps (only the base colour is read), and per-axis
wrap modes that differ (the u axis's mode is used for both, with a warning).

Quality: ``lod_bias`` (default -1, as the torus's) sharpens the mip level the hardware
picks: measured against the truth on the built-in crate at two views and 128 / 256 / 512
px, bias 0 gives 2.5-3.3 levels RMS at 128-256 px, -1 gives at most 1.82 (bench/uv_error.py,
bench/TIME_VS_ERROR.md).

Ground truth (:mod:`wgpu_tex.truth`): the ray's hit on the triangle mesh, the barycentric
uv there, the same transform, the texture sampled with WebGPU's texel conventions at mip
level 0, times the factor and the interpolated vertex colour, lit by Phong.
"""
from __future__ import annotations

import warnings

import numpy as np

from wgpu_tex.errors import BadInputError
from wgpu_tex.techniques import LOD_BIASES, Technique, TextureSlot

OPAQUE = -1.0      # Object.params[1].x for a material without a cutoff


def white():
    """The texture of a part whose material has no image: one white texel."""
    from wgpu_tex.scene.textures import Texture2D
    return Texture2D(np.full((1, 1, 4), 255, np.uint8), wrap="repeat", label="white")


def load_model(path):
    from wgpu_tex.io.models import load_textured
    return load_textured(path)


def _material_of(mesh):
    from wgpu_tex.scene.material import Material
    return mesh.parts[0].material if mesh.parts else Material()


def make_params(given: dict, texture=None) -> dict:
    """The part's material as params: ``material`` (a Material) is required; lod_bias is
    checked against its override's choices."""
    params = dict(given)
    if "material" not in params:
        from wgpu_tex.scene.material import Material
        params["material"] = Material()
    return params


def shader_params(params: dict) -> tuple:
    """Object.params of uv.wgsl: the factor, the cutoff, the transform's first two rows."""
    m = params["material"]
    cutoff = m.cutoff
    T = np.asarray(m.uv_transform, np.float64).reshape(3, 3)
    return (*map(float, m.base_color), OPAQUE if cutoff is None else float(cutoff), 0.0, 0.0,
            0.0, *map(float, T[0]), 0.0, *map(float, T[1]), 0.0)


def part_texture(material):
    """The Texture of a part's material image (None: the shared white texel)."""
    from wgpu_tex.scene.textures import Texture2D
    if material.image is None:
        return None
    wrap_u, wrap_v = material.wrap
    if wrap_u != wrap_v:
        warnings.warn(f"uv: material {material.name!r} wraps u ({wrap_u}) and v ({wrap_v}) "
                      f"differently; both use {wrap_u}", stacklevel=3)
    return Texture2D(material.image, wrap=wrap_u, filter=material.filter, mipmaps=True,
                     label=material.image_name or material.name)


def split_model(mesh):
    """One (mesh, texture, options) per part of the model: each part's triangles over the
    model's whole vertex array, framed by the model's vertices; the texture is the part's
    image (None: the white texel); missing uvs are 0 and missing colours white."""
    from wgpu_tex.scene.geometry import referenced_mask
    from wgpu_tex.scene.material import Material, MeshPart
    from wgpu_tex.scene.mesh import Mesh
    if mesh.uvs is None and mesh.colors is None:
        raise BadInputError(f"model {mesh.name!r} has no texture coordinates and no vertex "
                            "colours: the uv technique has nothing to show (carve or mirror "
                            "draw any mesh)")
    V = mesh.n_vertices
    uvs = mesh.uvs if mesh.uvs is not None else np.zeros((V, 2), np.float32)
    colors = mesh.colors if mesh.colors is not None else np.ones((V, 4), np.float32)
    parts = mesh.parts or (MeshPart(0, mesh.n_triangles, Material()),)
    frame = referenced_mask(mesh) if len(parts) > 1 else None
    out = []
    for part in parts:
        tris = mesh.triangles[part.first:part.first + part.count]
        name = mesh.name if len(parts) == 1 else f"{mesh.name}:{part.material.name}"
        sub = Mesh(mesh.positions, tris, normals=mesh.normals, uvs=uvs, colors=colors,
                   parts=(MeshPart(0, len(tris), part.material),), frame=frame, name=name)
        out.append((sub, part_texture(part.material), {"material": part.material}))
    return out


def truth_shade(hits, shape, cam, light, texture, params, obj=None):
    """The base colour at the hit's barycentric uv (the object's mesh), lit by Phong."""
    from wgpu_tex.truth.sampling import sample_texture
    from wgpu_tex.truth.shading import phong
    m = params["material"]
    if m.cutoff is not None:
        raise BadInputError("the uv ground truth does not trace through alpha cut-outs "
                            f"(material {m.name!r} is {m.alpha_mode})")
    if hits.face is None:
        raise BadInputError("the uv ground truth needs the triangle mesh hit (a MeshShape)")
    mesh, bary = obj.mesh, hits.bary
    corners = shape.triangles[hits.face]          # the uploaded triangles' corner order
    uv = np.einsum("nk,nkj->nj", bary, mesh.uvs[corners].astype(np.float64))
    col = np.einsum("nk,nkj->nj", bary, mesh.colors[corners].astype(np.float64))
    img = np.stack([uv[:, 0], 1.0 - uv[:, 1], np.ones(len(uv))], -1)
    tc = img @ np.asarray(m.uv_transform, np.float64)[:2].T
    base = sample_texture(texture, tc) * np.asarray(m.base_color[:3]) * col[:, :3]
    return np.clip(phong(base, hits.n, hits.p, cam, light), 0, 1)


TECHNIQUE = Technique(
    name="uv",
    shader="uv.wgsl",
    attributes=("position", "normal", "uv", "color"),
    texture=TextureSlot("2d", "white", white, flag="--texture",
                        help="an image that replaces the model's own (default: the model's "
                             "material)"),
    lit=True,
    default_model="crate",
    overrides=(("lod_bias", "LOD_BIAS", LOD_BIASES, -1.0),),
    lighting_space="object",
    shader_params=shader_params,
    options=("material",),
    make_params=make_params,
    summary="the model's own texture coordinates and material (OBJ/MTL, glTF, PLY)",
    label="the model's own texture (uv)",
    keys=("4", "u"),
    draws_model_material=True,
    split_model=split_model,
    load_model=load_model,
    truth_shade=truth_shade,
    budget_models=True,
)
