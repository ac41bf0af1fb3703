"""mirror: a mirror object lit by a spherical environment map sampled as a 2D texture.

Owns the technique description. The float64 CPU reference of its lookup (the same rules
as ``wgsl/mirror.wgsl``), which tests and benchmarks use as ground truth, lives in
:mod:`wgpu_tex.truth.sampling` (``sphere_map_tc``, ``sample_bilinear``, re-exported here):

- ``normal`` lookup: ``tc = ((1 + nx) / 2, (1 + ny) / 2)``, exact for a parallel view;
- ``reflect`` lookup (default): ``r = u - 2 n (n.u)``, ``m = 2 sqrt(rx^2 + ry^2 + (rz+1)^2)``,
  ``tc = r.xy / m + 1/2``, exact under perspective too; identical to ``normal`` for u = -z.

World space is camera-aligned (camera on +z looking toward -z, y up) and fixed to the
environment. ``tc`` has t = 1 at the top of the map, so the texel is read at
``(tc.x, 1 - tc.y)``. Normals facing away and reflections straight back map to the rim
toward n.xy, and tc is kept ``1.5`` texels inside the disk so no bilinear tap reads a
texel outside it (the shader also caps the mip level near the rim for the same reason).

Override parameters (bench/TIME_VS_ERROR.md has the measurements behind the defaults):
``evaluate`` "fragment" (default) or "vertex" (tc per vertex, interpolated: 0.77x the
time on lavapipe, and much less accurate); ``lod_bias`` (default -0.25 on the built-in sphere: a
trilinear tap blurs about twice the pixel footprint; with the sphere framed by its bounding
sphere at 128 px, -0.25 matches a box-filtered pixel best; -0.75 on other meshes,
:func:`mesh_bias`); ``surface`` "mesh" (default for a mesh: the interpolated
vertex normals), "sphere" (default for the built-in sphere, ``Mesh.analytic``: the normal
of the unit sphere about the model's origin through the fragment's point, as cheap as the
interpolated one) or "sphere_hit" (the sphere's normal where the eye ray meets it: exact,
1.05-1.08x the frame time); the outline stays the triangles'. ``subpixels`` k (1 default;
2, 3): the reflection looked up at k x k points of each pixel (the normal and point
extrapolated along their screen derivatives), each over its share of the footprint, and
averaged: for curved meshes, whose reflection turns within a pixel (on lavapipe 2x2
supersampling measured about as fast and more accurate: bench/TIME_VS_ERROR.md).
"""
from __future__ import annotations

import numpy as np

from wgpu_tex.techniques import LOD_BIASES, GLPort, Option, Technique, TextureSlot
from wgpu_tex.truth.sampling import sample_bilinear, sphere_map_tc  # noqa: F401 (re-exported)


def hills():
    """The default environment: the ray-traced synthetic hills probe, 256 px."""
    from wgpu_tex.scene.procedural import hills_probe
    from wgpu_tex.scene.textures import Texture2D
    return Texture2D(hills_probe(256), wrap="clamp", label="hills probe (procedural)")


def sphere_params(params: dict, box) -> tuple:
    """Object.params[0]: the unit sphere about the model's origin in unit-box space (the
    bounding box mapped to [0, 1] by its largest extent): centre xyz, radius w."""
    if box is None or params.get("surface", "mesh") == "mesh":
        return (0.0, 0.0, 0.0, 0.0)   # unused (and any extent's box stays finite)
    lo, hi = (np.asarray(b, np.float64) for b in box)
    ext = float(np.max(hi - lo))
    return (*(-lo / ext), 1.0 / ext)


MESH_LOD_BIAS = -0.75   # the default bias on a mesh (surface "mesh"; bench/TIME_VS_ERROR.md)
SUBPIXEL_MESH_LOD_BIAS = -1.25   # the same with subpixels >= 2 (knot, teapot at 128 px)


def mesh_bias(params: dict) -> dict:
    """LOD_BIAS for a mesh shaded with its interpolated normals when no bias is given: the
    2x2 quad's finite differences span the normal's kinks between triangles and overstate
    the footprint, so a finer level matches the truth better (knot, bunny, teapot: 10-25 %
    lower RMS at -0.75 than at -0.25; a smooth sphere.t equal). With ``subpixels`` k >= 2
    each lookup's footprint is already 1/k of the pixel's, and -1.25 measured best
    (knot 3.67 at -0.75, 3.16 at -1.25; teapot 3.86, 3.54; 128 px, k = 2)."""
    if params.get("surface", "mesh") == "mesh" and "lod_bias" not in params:
        sub = params.get("subpixels", 1) not in (None, 1)
        return {"LOD_BIAS": SUBPIXEL_MESH_LOD_BIAS if sub else MESH_LOD_BIAS}
    return {}


def truth_shade(hits, shape, cam, light, texture, params, obj=None):
    """The sphere map at the normal (``lookup="normal"``) or the reflected eye ray."""
    from wgpu_tex.truth.sampling import sample_texture
    if cam.projection == "perspective":
        u = hits.p - cam.eye
        u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    else:
        u = np.broadcast_to(-cam.view()[2, :3], hits.p.shape)
    st = sphere_map_tc(hits.n, u, params.get("lookup", "reflect"), texels=min(texture.size[:2]))
    uv = np.stack([st[..., 0], 1.0 - st[..., 1]], -1)    # image row 0 = top = t 1
    return np.clip(sample_texture(texture, uv), 0, 1)


OPTIONS = (
    Option("lookup", "texture lookup, 'normal' (the course's, exact for a parallel view) "
           "or 'reflect' (reflected eye ray, exact under perspective; default)",
           choices=("normal", "reflect")),
    Option("subpixels", "reflection lookups at K x K points of each pixel, for curved "
           "meshes whose reflection turns within a pixel (1, 2 or 3; default 1; on "
           "lavapipe 2x2 supersampling is about as fast)", type=int, choices=(1, 2, 3),
           metavar="K"),
)


# The moderngl peer's port of this shader's default path (wgpu_tex.harness.gl_peer): the
# GLSL 3.30 bodies after the peer's shared header
GL_VERTEX = """
in vec3 in_position; in vec3 in_normal;
out vec3 v_normal; out vec3 v_world;
void main() {
    vec4 world = object.model * vec4(in_position, 1.0);
    gl_Position = frame.view_proj * world;
    v_normal = (object.normal_mat * vec4(in_normal, 0.0)).xyz;
    v_world = world.xyz;
}"""

GL_FRAGMENT = """
uniform sampler2D envmap;
in vec3 v_normal; in vec3 v_world;
out vec4 color;
vec2 safe_dir2(vec2 v) {
    float l2 = dot(v, v);
    return l2 > 1e-30 ? v * inversesqrt(max(l2, 1e-30)) : vec2(1.0, 0.0);
}
vec2 sphere_map_tc(vec3 n, vec3 u) {
    vec2 rim = 0.5 + 0.5 * safe_dir2(n.xy);
#if LOOKUP == 0
    return n.z < 0.0 ? rim : 0.5 + 0.5 * n.xy;
#else
    float d = min(dot(n, u), 0.0);
    vec3 r = u - 2.0 * d * n;
    float m = 2.0 * sqrt(r.x * r.x + r.y * r.y + (r.z + 1.0) * (r.z + 1.0));
    return m < 1e-4 ? rim : r.xy / max(m, 1e-6) + 0.5;
#endif
}
#ifndef SPHERE
#define SPHERE 0
#endif
vec3 sphere_normal(vec3 p, vec3 u, vec3 n) {
    float s = object.unit_box.w;
    vec3 c = (object.model * vec4((object.params[0].xyz - object.unit_box.xyz) / s, 1.0)).xyz;
    vec3 q = p - c;
#if SPHERE == 1
    return q;
#else
    float rho = object.params[0].w / s * length(object.model[0].xyz);
    float b = dot(q, u);
    float k = dot(q, q) - rho * rho;
    float disc = b * b - k;
    float t = k / max(sqrt(max(disc, 0.0)) - b, 1e-30);
    return (disc >= 0.0 && b < 0.0) ? q + t * u : n;
#endif
}
void main() {
    vec3 u = -toward_eye(frame.eye, v_world, -frame.view_dir.xyz);
    vec3 n = safe_normalize(v_normal, -u);
#if SPHERE != 0
    n = safe_normalize(sphere_normal(v_world, u, n), n);
#endif
    vec2 tc = sphere_map_tc(n, u);
    vec2 dims = vec2(textureSize(envmap, 0));
    vec2 size = max(dims * texp.scale.xy, vec2(1.0));
    float texels = min(size.x, size.y);
    float rmax = max(0.5 - 1.5 / texels, 0.0);
    vec2 off = tc - 0.5;
    float rad = length(off);
    tc = rad > rmax ? 0.5 + off * (rmax / max(rad, 1e-30)) : tc;
    vec2 coord = vec2(tc.x, 1.0 - tc.y) * texp.scale.xy + texp.offset.xy;
    vec2 gx = dFdx(coord) * dims;
    vec2 gy = dFdy(coord) * dims;
    float rho2 = max(dot(gx, gx), dot(gy, gy));
    float to_rim = (0.5 - min(rad, rmax)) * texels;
    float lod = 0.5 * log2(clamp(rho2 * exp2(2.0 * LOD_BIAS), 1.0, max(to_rim * to_rim / 20.25, 1.0)));
    color = vec4(textureLod(envmap, coord, lod).rgb, 1.0);
}"""


TECHNIQUE = Technique(
    name="mirror",
    shader="mirror.wgsl",
    attributes=("position", "normal"),
    texture=TextureSlot("2d", "hills", hills, flag="--envmap",
                        help="sphere-map image (default: the generated hills probe)"),
    lit=False,
    default_model="sphere",
    overrides=(("lookup", "LOOKUP", {"normal": 0, "reflect": 1}, "reflect"),
               ("evaluate", "PER_VERTEX", {"fragment": 0, "vertex": 1}, "fragment"),
               ("lod_bias", "LOD_BIAS", LOD_BIASES, -0.25),
               ("surface", "SPHERE", {"mesh": 0, "sphere": 1, "sphere_hit": 2}, "mesh"),
               ("subpixels", "SUBPIXELS", {1: 1, 2: 2, 3: 3}, 1)),
    shader_params=sphere_params,
    constants=mesh_bias,
    box_params=True,
    summary="sphere-map environment reflection, no cube map",
    cli_options=OPTIONS,
    label="environment mapping (mirror)",
    keys=("1", "e"),
    demo_rotation=(0.0, 0.0, 0.0),
    course_files={"model": "input.t", "texture": "envmap.ppm"},
    truth_shade=truth_shade,
    budget_options=("lookup",),
    benchmark=True,
    gl_port=GLPort(GL_VERTEX, GL_FRAGMENT, sampler="envmap", attributes=("position", "normal")),
)
