// carve: solid (3D) texturing. The texture coordinate is the object-space position
// mapped uniformly into the bounding box, tc = (p - bbox_min) / max_extent, computed
// here in the vertex stage (positions arrive relative to the box centre, the offset and
// scale in `object.carve`) and interpolated perspective-correct.

// LOD_BIAS: added to the mip level the hardware picks (a trilinear tap blurs about twice
// the pixel footprint; bench/time_vs_error.py measured the bias matching a box-filtered
// pixel best). No effect without mipmaps.
override LOD_BIAS: f32 = 0.0;

@group(1) @binding(0) var<uniform> texp: TexParams;
@group(1) @binding(1) var volume: texture_3d<f32>;
@group(1) @binding(2) var volume_sampler: sampler;

struct VertexOut {
    @builtin(position) clip: vec4f,
    @location(0) tc: vec3f,
    @location(1) normal: vec3f,
    @location(2) world_pos: vec3f,
};

@vertex
fn vs_main(@location(0) position: vec3f, @location(1) normal: vec3f) -> VertexOut {
    var out: VertexOut;
    let world = object.model * vec4f(position, 1.0);
    out.clip = frame.view_proj * world;
    out.tc = position * object.carve.w + object.carve.xyz;
    out.normal = (object.normal_mat * vec4f(normal, 0.0)).xyz;
    out.world_pos = world.xyz;
    return out;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4f {
    let tc = in.tc * texp.scale.xyz + texp.offset.xyz;
    let base = textureSampleBias(volume, volume_sampler, tc, LOD_BIAS).rgb;
    return vec4f(phong(base, in.normal, in.world_pos), 1.0);
}
