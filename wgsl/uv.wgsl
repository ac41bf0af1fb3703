// uv: the model's own texture. The base colour is the texture at the model's texture
// coordinates, times the material's factor and the vertex colour, lit by Phong in object
// space (techniques/uv.py converts the file's material; v runs up the image in the mesh's
// uvs, so tc = T (u, 1 - v, 1) with T the material's texture transform, identity unless
// the file has KHR_texture_transform). object.params: [0] the base-colour factor (RGBA);
// [1].x the alpha cutoff (fragments below it are discarded; -1: opaque); [2], [3] the
// first two rows of T.

override LOD_BIAS: f32 = 0.0;

@group(1) @binding(0) var<uniform> texp: TexParams;
@group(1) @binding(1) var base_map: texture_2d<f32>;
@group(1) @binding(2) var base_sampler: sampler;

struct VertexOut {
    @builtin(position) clip: vec4f,
    @location(0) tc: vec2f,       // texture coordinate (image convention, remapped)
    @location(1) pos: vec3f,      // object space
    @location(2) normal: vec3f,
    @location(3) color: vec4f,    // vertex colour
};

@vertex
fn vs_main(@location(0) position: vec3f, @location(1) normal: vec3f,
           @location(2) uv: vec2f, @location(3) color: vec4f) -> VertexOut {
    var out: VertexOut;
    out.clip = frame.view_proj * (object.model * vec4f(position, 1.0));
    let img = vec3f(uv.x, 1.0 - uv.y, 1.0);
    let tc = vec2f(dot(object.params[2].xyz, img), dot(object.params[3].xyz, img));
    out.tc = tc * texp.scale.xy + texp.offset.xy;
    out.pos = position;
    out.normal = normal;
    out.color = color;
    return out;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4f {
    let base = textureSampleBias(base_map, base_sampler, in.tc, LOD_BIAS) * object.params[0] * in.color;
    if (base.a < object.params[1].x) {
        discard;
    }
    return vec4f(phong(base.rgb, in.normal, in.pos), 1.0);
}
