"""carve: solid texturing from a 3D texture, as if the model were cut from a block.

Texture coordinates are positions mapped uniformly into the bounding box (computed in the
vertex stage from the object's unit-box transform); the volume is sampled trilinearly
and clamped by default, since repeat wraps tc = 1.0 back to 0 and shows a seam along the
box's faces. ``lod_bias`` (default -0.75) sharpens the mip level of the mipmapped volume
(bench/TIME_VS_ERROR.md has the measurements); ``taps`` (default 0, one hardware tap)
n >= 1 filters along the footprint's major axis instead (carve.wgsl), for oblique,
minified surfaces. Phong is evaluated in texture-coordinate
space (the unit box), where tc is also the shaded point. The default volume is the
procedural marble, 128^3, made on the CPU (and cached on disk); ``volume="marble"`` or
``"wood"`` (``--volume NAME``) asks for a procedural volume generated on the GPU instead,
at ``volume_size`` (default 128^3) from ``seed`` (default 0).

Cut planes (``cuts=[(nx, ny, nz, d), ...]``, up to four, in the model's own frame): the
part where n.p > d is removed and the opening is closed by the cross-section, carved from
the same volume at the same texture coordinates (those of the uncut model's box, so a cut
never shifts the marble) and lit with the plane's normal.

Method, and why: the fragment stage discards fragments on the removed side, and a back
face seen through the opening is shaded as the cap -- the view ray meets the first plane
on its way from that back face to the eye, and the volume is sampled there. It needs no
CPU mesh boolean (a plane moves every frame at no cost: only Object.params change), no
stencil pass or extra pipeline state in the engine, and one draw as before. For a closed
mesh it is exact: the back face a ray reaches first behind the plane is the cap's pixel
exactly when the plane point lies inside the solid. The cap keeps the back face's depth
rather than writing the plane's (frag_depth): where the plane point lies outside a
concave model (between a bunny's ear and its head), a kept front face behind it must win
the depth test, and only the back face's own depth (behind that front face) lets it.
Writing frag_depth would also turn early depth testing off. The price: the depth buffer
holds the back face's depth under the cap (another object poking into the opening sees
that depth). The depth and normal outputs are the cap's: the aux pass draws ``fs_cut_aux``,
the same discard and cap with the cap point's z and the plane's normal. Meshes that are not closed cannot be capped correctly
(through a hole the inside shows as a cap): ``check_mesh`` warns with the boundary edge
count, and the cut is still made. Pipelines: ``fs_cut`` with the override constant CUTS
(the plane count); no cuts draws ``fs_main``, the uncut shader unchanged.
"""
import math
import warnings

import numpy as np

from wgpu_tex.errors import BadInputError
from wgpu_tex.parsing import numbers, positive_int, seed_arg
from wgpu_tex.techniques import LOD_BIASES, TAP_CHOICES, GLPort, Option, Technique, TextureSlot

MAX_CUTS = 4   # Object.params holds four vec4f


def marble():
    from wgpu_tex.scene.procedural import marble_volume
    from wgpu_tex.scene.textures import Texture3D
    return Texture3D(marble_volume(128, seed=0), wrap="clamp", label="marble (procedural)")


def solid(name: str):
    """The maker of procedural volume ``name`` generated on the GPU: (size, seed) ->
    SolidTexture (size None: 128^3)."""
    def make(size=None, seed=0):
        from wgpu_tex.scene.solids import SolidTexture
        return SolidTexture(name, 128 if size is None else size, seed)
    return make


def unit_plane(plane, where: str = "cut") -> tuple:
    """(nx, ny, nz, d) scaled so that |n| = 1 (the same half-space n.p > d); refuses a
    plane that is not four finite numbers or has a zero normal."""
    try:
        values = tuple(float(v) for v in plane)
    except (TypeError, ValueError):
        raise BadInputError(f"{where}: expected four numbers NX,NY,NZ,D, got {plane!r}") from None
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise BadInputError(f"{where}: expected four finite numbers NX,NY,NZ,D, got {plane!r}")
    length = math.sqrt(sum(v * v for v in values[:3]))
    if not length > 0.0 or not math.isfinite(length):
        raise BadInputError(f"{where}: the normal (nx, ny, nz) must not be zero, got {plane!r}")
    return tuple(v / length for v in values)


def make_params(given: dict, texture=None) -> dict:
    """The options, with ``cuts`` validated and made unit (left out when empty)."""
    params = dict(given)
    cuts = params.pop("cuts", None) or ()
    if cuts:
        cuts = tuple(cuts)
        if len(cuts) > MAX_CUTS:
            raise BadInputError(f"carve: at most {MAX_CUTS} cut planes, got {len(cuts)}")
        params["cuts"] = tuple(unit_plane(c, f"cut {i + 1}") for i, c in enumerate(cuts))
    return params


def constants(params: dict) -> dict:
    """CUTS: the plane count, only when there are planes (no cuts: the uncut pipeline)."""
    cuts = params.get("cuts") or ()
    return {"CUTS": len(cuts)} if cuts else {}


def entry_points(params: dict) -> tuple:
    return ("vs_main", "fs_cut") if params.get("cuts") else ("vs_main", "fs_main")


def aux_entry_points(params: dict):
    """A cut model's depth and normals are the cap's where the cap is drawn."""
    return ("vs_main", "fs_cut_aux") if params.get("cuts") else None


def ids_entry_points(params: dict):
    """A cut model's ids are where the cut model shows (its removed part has none)."""
    return ("vs_main", "fs_cut_ids") if params.get("cuts") else None


def planes_in_unit_box(cuts, box) -> np.ndarray:
    """The model-frame planes (unit n, d) in texture-coordinate space, tc = (p - lo) / E
    with E the largest extent of the uncut box: n.p > d  <=>  n.tc > (d - n.lo) / E."""
    cuts = np.asarray(cuts, float).reshape(-1, 4)
    lo, hi = (np.asarray(b, float) for b in box)
    extent = float(np.max(hi - lo))
    out = cuts.copy()
    out[:, 3] = (cuts[:, 3] - cuts[:, :3] @ lo) / extent
    return out


def shader_params(params: dict, box) -> tuple:
    """Object.params of carve.wgsl: the cut planes in texture-coordinate space."""
    cuts = params.get("cuts") or ()
    if not cuts:
        return (0.0,) * 4
    if box is None:
        raise BadInputError("carve: cut planes need the model's bounding box")
    return tuple(planes_in_unit_box(cuts, box).ravel())


def boundary_edges(triangles) -> int:
    """How many undirected edges are used by one triangle only (0 for a closed mesh)."""
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return int(np.count_nonzero(counts == 1))


def open_mesh_note(mesh) -> str | None:
    """The warning for cutting ``mesh``, or None when it is closed."""
    n = boundary_edges(mesh.triangles)
    if not n:
        return None
    return (f"carve: mesh {mesh.name!r} is not closed ({n} boundary edge{'s' * (n != 1)}): "
            "its cut cannot be capped correctly (the inside shows through the holes)")


def check_mesh(params: dict, mesh) -> None:
    """Warn (UserWarning) when a cut is asked of a mesh that is not closed."""
    if params.get("cuts"):
        note = open_mesh_note(mesh)
        if note:
            warnings.warn(note, stacklevel=3)


def option_notes(given: dict, texture) -> list:
    """--seed only seeds a procedural volume."""
    procedural = (given.get("volume_size") is not None if texture is None
                  else isinstance(texture, str) and texture in TECHNIQUE.texture.procedural)
    if given.get("seed") is not None and not procedural:
        return ["--seed has no effect without a procedural volume (--volume marble|wood "
                "or --volume-size)"]
    return []


def truth_shade(hits, shape, cam, light, texture, params, obj=None):
    """Solid texturing: tc is the hit point in the uniformly scaled bounding box."""
    from wgpu_tex.truth.sampling import sample_texture
    from wgpu_tex.truth.shading import phong
    lo, hi = shape.bbox()
    tc = (hits.p_obj - lo) / np.max(hi - lo)
    return np.clip(phong(sample_texture(texture, tc), hits.n, hits.p, cam, light), 0, 1)


OPTIONS = (
    Option("volume_size", "volume dimensions (default 128 128 128, or n^3 inferred from "
           "the file size); without --volume: the marble generated on the GPU at this size",
           type=positive_int, nargs=3, metavar=("X", "Y", "Z")),
    Option("seed", "random seed of a procedural --volume, 0 or more (default 0)",
           type=seed_arg),
    Option("taps", "N trilinear taps along the pixel footprint's major axis (0: one "
           "hardware tap; default 0)", type=int, choices=range(0, 5), metavar="N"),
    Option("cuts", "remove the part where n.p > d (model frame) and cap the opening with "
           "the cross-section; repeatable, up to 4 (default: no cut)", flag="--cut",
           type=numbers(4, "four comma-separated numbers NX,NY,NZ,D"), action="append",
           metavar="NX,NY,NZ,D"),
)


# The moderngl peer's port of this shader's default path (wgpu_tex.harness.gl_peer): the
# GLSL 3.30 bodies after the peer's shared header
GL_VERTEX = """
in vec3 in_position; in vec3 in_normal;
out vec3 v_tc; out vec3 v_normal;
void main() {
    gl_Position = frame.view_proj * (object.model * vec4(in_position, 1.0));
    v_tc = in_position * object.unit_box.w + object.unit_box.xyz;
    v_normal = in_normal;
}"""

GL_FRAGMENT = """
uniform sampler3D volume;
in vec3 v_tc; in vec3 v_normal;
out vec4 color;
void main() {
    vec3 tc = v_tc * texp.scale.xyz + texp.offset.xyz;
    vec3 base = texture(volume, tc, LOD_BIAS).rgb;
    color = vec4(phong(base, v_normal, v_tc), 1.0);
}"""


TECHNIQUE = Technique(
    name="carve",
    shader="carve.wgsl",
    attributes=("position", "normal"),
    texture=TextureSlot("3d", "marble", marble,
                        procedural={name: solid(name) for name in ("marble", "wood")},
                        option="volume", flag="--volume", metavar="NAME|FILE",
                        sized_default="marble",
                        help="'marble' or 'wood', a procedural volume generated on the GPU, "
                             "or a raw RGB volume file, x fastest ('./marble' for a file of "
                             "that name; default: the 128^3 marble made on the CPU)"),
    lit=True,
    default_model="knot",
    overrides=(("lod_bias", "LOD_BIAS", LOD_BIASES, -0.75), ("taps", "TAPS", TAP_CHOICES, 0)),
    lighting_space="unit_box",
    entry_points=entry_points,
    aux_entry_points=aux_entry_points,
    ids_entry_points=ids_entry_points,
    shader_params=shader_params,
    box_params=True,
    constants=constants,
    options=("cuts",),
    make_params=make_params,
    shows_back_faces=lambda params: bool(params.get("cuts")),
    check_mesh=check_mesh,
    summary="3D (solid) texture: the model looks carved from a block of marble",
    cli_options=OPTIONS,
    label="3D texture (carve)",
    keys=("2", "t"),
    course_files={"model": "input.t", "texture": "marble.rgb"},
    option_notes=option_notes,
    truth_shade=truth_shade,
    budget_models=True,
    benchmark=True,
    gl_port=GLPort(GL_VERTEX, GL_FRAGMENT, sampler="volume", attributes=("position", "normal")),
)
