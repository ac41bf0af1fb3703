// mip: one level of a box-filtered mip chain, one thread per texel of the new level.
// (Compute shader; common.wgsl is not prepended.) The block between the `dimension`
// markers declares the source level `src`, the float chain's next level `chain`, the new
// level `level` and their access for 3D textures; wgpu_tex/gpu/texgen.py puts the 2D
// block in its place for 2D textures.
//
// The same arithmetic as wgpu_tex.scene.textures.mip_chain, in its order: each level is
// made from the float level before it (`src`: level 0 itself, or the float chain), axis by
// axis -- the slowest (z, or y in 2D) first, then y, then x -- each new texel j of an axis
// of n old texels (m = max(1, n / 2) new ones) the area-weighted sum of the old texels
// t under it, weight (overlap of [j n, (j+1) n) and [t m, (t+1) m)) / n: exactly 1/2 for
// an even axis, so a power-of-two chain equals the CPU's bit for bit. The float result
// goes on to the next level (`chain`); the level stores round(v) (ties to even, as
// numpy) as unorm.

struct MipParams {
    src_size: vec4u,   // x, y, z (1 in 2D); w: 1 when src is the unorm level 0
    dst_size: vec4u,
};

@group(0) @binding(0) var<uniform> mp: MipParams;

// -- dimension --
@group(0) @binding(1) var src: texture_3d<f32>;
@group(0) @binding(2) var chain: texture_storage_3d<rgba32float, write>;
@group(0) @binding(3) var level: texture_storage_3d<rgba8unorm, write>;
fn src_load(p: vec3u) -> vec4f { return textureLoad(src, p, 0); }
fn dst_store(p: vec3u, v: vec4f, stored: vec4f) {
    textureStore(chain, p, v);
    textureStore(level, p, stored);
}
// -- end dimension --

// the old texels t under new texel j: [floor(j n / m), ceil((j + 1) n / m)); an even
// axis without integer division (llvmpipe divides one lane at a time)
fn span(j: u32, n: u32, m: u32) -> vec2u {
    if (n == 2u * m) {
        return vec2u(2u * j, 2u * j + 2u);
    }
    return vec2u((j * n) / m, ((j + 1u) * n + m - 1u) / m);
}

fn weight(j: u32, t: u32, n: u32, m: u32) -> f32 {
    let overlap = min((j + 1u) * n, (t + 1u) * m) - max(j * n, t * m);
    return f32(overlap) / f32(n);
}

@compute @workgroup_size(4, 4, 4)
fn cs_mip(@builtin(global_invocation_id) id: vec3u) {
    let n = mp.src_size.xyz;
    let m = mp.dst_size.xyz;
    if (any(id >= m)) {
        return;
    }
    let sx = span(id.x, n.x, m.x);
    let sy = span(id.y, n.y, m.y);
    let sz = span(id.z, n.z, m.z);
    var acc = vec4f(0.0);
    for (var tx = sx.x; tx < sx.y; tx++) {
        var ay = vec4f(0.0);
        for (var ty = sy.x; ty < sy.y; ty++) {
            var az = vec4f(0.0);
            for (var tz = sz.x; tz < sz.y; tz++) {
                var s = src_load(vec3u(tx, ty, tz));
                if (mp.src_size.w == 1u) {
                    s = round(s * 255.0);
                }
                az += weight(id.z, tz, n.z, m.z) * s;
            }
            ay += weight(id.y, ty, n.y, m.y) * az;
        }
        acc += weight(id.x, tx, n.x, m.x) * ay;
    }
    dst_store(id, acc, round(acc) / 255.0);
}
