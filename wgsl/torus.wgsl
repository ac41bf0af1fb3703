// torus: draws the compute-generated doughnut with a tileable 2D texture, modulated by
// Phong illumination. uv = tiles * (psi, phi) / 2 pi arrives per vertex; the texture's
// x runs around the tube, its y (0 = top row) around the ring. The seam rings are
// duplicated with uv running on to the tile count, so uv (and its screen derivatives,
// hence the mip level) is continuous across the seam; the sampler's repeat wrap does the
// tiling.

// LOD_BIAS: added to the mip level the hardware picks (a trilinear tap blurs about twice
// the pixel footprint; bench/time_vs_error.py measured the bias matching a box-filtered
// pixel best). No effect without mipmaps.
override LOD_BIAS: f32 = 0.0;

@group(1) @binding(0) var<uniform> texp: TexParams;
@group(1) @binding(1) var tile: texture_2d<f32>;
@group(1) @binding(2) var tile_sampler: sampler;

// Lighting is evaluated in object space (the renderer supplies the eye and the light
// there); object.params[0].x is the ring radius R.
//
// vs_main / fs_main (r < R, a ring torus): the normal is not interpolated but taken from
// the shaded point itself, the unit vector from the nearest point of the ring circle
// (radius R about the z axis), as the formula's normal; two varyings instead of three.
// vs_spindle / fs_spindle (r >= R): a point inside the self-intersection lies on tubes
// about more than one ring point, so the generated per-vertex normals are interpolated.

// The sampling coordinate: uv through the texture's remap (clamp-to-border emulation;
// identity otherwise), applied per vertex since it is affine: the same interpolated
// value for two fewer operations per pixel.
fn tex_coord(uv: vec2f) -> vec2f {
    return uv * texp.scale.xy + texp.offset.xy;
}

fn textured(tc: vec2f) -> vec3f {
    return textureSampleBias(tile, tile_sampler, tc, LOD_BIAS).rgb;
}

struct VertexOut {
    @builtin(position) clip: vec4f,
    @location(0) tc: vec2f,       // tex_coord(uv)
    @location(1) pos: vec3f,      // object space
};

@vertex
fn vs_main(@location(0) position: vec3f, @location(2) uv: vec2f) -> VertexOut {
    var out: VertexOut;
    out.clip = frame.view_proj * (object.model * vec4f(position, 1.0));
    out.tc = tex_coord(uv);
    out.pos = position;
    return out;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4f {
    let q = in.pos.xy;
    let ring = object.params[0].x * q * inverseSqrt(max(dot(q, q), 1e-30));
    let normal = vec3f(q - ring, in.pos.z);
    return vec4f(phong(textured(in.tc), normal, in.pos), 1.0);
}

struct SpindleOut {
    @builtin(position) clip: vec4f,
    @location(0) tc: vec2f,       // tex_coord(uv)
    @location(1) pos: vec3f,      // object space
    @location(2) normal: vec3f,   // object space
};

@vertex
fn vs_spindle(@location(0) position: vec3f, @location(1) normal: vec3f,
              @location(2) uv: vec2f) -> SpindleOut {
    var out: SpindleOut;
    out.clip = frame.view_proj * (object.model * vec4f(position, 1.0));
    out.tc = tex_coord(uv);
    out.pos = position;
    out.normal = normal;
    return out;
}

@fragment
fn fs_spindle(in: SpindleOut) -> @location(0) vec4f {
    return vec4f(phong(textured(in.tc), in.normal, in.pos), 1.0);
}
