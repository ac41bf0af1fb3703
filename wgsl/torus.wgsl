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

struct VertexOut {
    @builtin(position) clip: vec4f,
    @location(0) uv: vec2f,
    @location(1) normal: vec3f,
    @location(2) world_pos: vec3f,
};

@vertex
fn vs_main(@location(0) position: vec3f, @location(1) normal: vec3f,
           @location(2) uv: vec2f) -> VertexOut {
    var out: VertexOut;
    let world = object.model * vec4f(position, 1.0);
    out.clip = frame.view_proj * world;
    out.uv = uv;
    out.normal = (object.normal_mat * vec4f(normal, 0.0)).xyz;
    out.world_pos = world.xyz;
    return out;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4f {
    let tc = in.uv * texp.scale.xy + texp.offset.xy;
    let base = textureSampleBias(tile, tile_sampler, tc, LOD_BIAS).rgb;
    return vec4f(phong(base, in.normal, in.world_pos), 1.0);
}
