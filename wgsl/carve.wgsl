// carve: solid (3D) texturing. The texture coordinate is the object-space position
// mapped uniformly into the bounding box, tc = (p - bbox_min) / max_extent, computed
// here in the vertex stage (positions arrive relative to the box centre, the offset and
// scale in `object.carve`) and interpolated perspective-correct. Lighting is evaluated in
// texture-coordinate space (the renderer supplies the eye and the light there), so tc is
// also the shaded point and the normal stays in object space: two varyings, not three.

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
    @location(1) normal: vec3f,   // object space
};

@vertex
fn vs_main(@location(0) position: vec3f, @location(1) normal: vec3f) -> VertexOut {
    var out: VertexOut;
    out.clip = frame.view_proj * (object.model * vec4f(position, 1.0));
    out.tc = position * object.unit_box.w + object.unit_box.xyz;
    out.normal = normal;
    return out;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4f {
    let tc = in.tc * texp.scale.xyz + texp.offset.xyz;
    let base = textureSampleBias(volume, volume_sampler, tc, LOD_BIAS).rgb;
    return vec4f(phong(base, in.normal, in.tc), 1.0);
}
