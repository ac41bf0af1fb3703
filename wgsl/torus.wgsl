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

// The technique's defaults (techniques/torus.py) are TAPS 2, ON_SURFACE 1, LOD_BIAS -1.
// TAPS: 0 = one hardware tap (textureSampleBias; with ON_SURFACE, textureSampleGrad at
// the interpolated tc's footprint, the bias as a scale of it). n >= 1: a software
// anisotropic filter, n trilinear taps spread along the major axis of the pixel's footprint in texel space
// (from the screen derivatives of tc), each from the level of the footprint's width
// max(minor, major / n), plus LOD_BIAS.
override TAPS: u32 = 0u;

// ON_SURFACE (ring torus): 1 moves the shaded point from the flat triangle onto the true
// surface along the view ray (one Newton step on the distance function, error of the
// order of the chord sagitta squared) and samples the texture at that point's exact
// (psi, phi); the footprint still comes from the interpolated tc (smooth derivatives).
override ON_SURFACE: u32 = 0u;

@group(1) @binding(0) var<uniform> texp: TexParams;
@group(1) @binding(1) var tile: texture_2d<f32>;
@group(1) @binding(2) var tile_sampler: sampler;

// Lighting is evaluated in object space (the renderer supplies the eye and the light
// there); object.params[0] is (R, r, U, V): the radii and the tile counts;
// object.params[1].xy the most ON_SURFACE may move uv from the interpolated value, one
// grid cell (U / N, V / M): further only for fragments off their triangle (extrapolated
// varyings), which are held there.
//
// vs_main / fs_main (r < R, a ring torus): the normal is not interpolated but taken from
// the shaded point itself, the unit vector from the nearest point of the ring circle
// (radius R about the z axis), as the formula's normal (one varying fewer than the normal;
// ON_SURFACE's grid uv is recovered from tc, no varying either).
// vs_spindle / fs_spindle (r >= R): a point inside the self-intersection lies on tubes
// about more than one ring point, so the generated per-vertex normals are interpolated.

// The sampling coordinate: uv through the texture's remap (clamp-to-border emulation;
// identity otherwise), applied per vertex since it is affine: the same interpolated
// value for two fewer operations per pixel.
fn tex_coord(uv: vec2f) -> vec2f {
    return uv * texp.scale.xy + texp.offset.xy;
}

fn textured(tc: vec2f) -> vec3f {
    return textured_at(tc, tc);
}

// The texture at `tc`, filtered over the pixel footprint of `ftc` (the same coordinate
// or a smoother one: its screen derivatives set the footprint).
fn textured_at(tc: vec2f, ftc: vec2f) -> vec3f {
    let gx = dpdx(ftc);
    let gy = dpdy(ftc);
    if (TAPS == 0u) {
        if (ON_SURFACE == 0u) {
            return textureSampleBias(tile, tile_sampler, tc, LOD_BIAS).rgb;
        }
        // the footprint of the smooth coordinate, not of the exact one: where a pixel
        // quad straddles a silhouette the exact tc jumps between pixels, and a hardware
        // (anisotropic) filter given that jump as the footprint walks the whole texture
        let s = exp2(LOD_BIAS);
        return textureSampleGrad(tile, tile_sampler, tc, gx * s, gy * s).rgb;
    }
    let dims = vec2f(textureDimensions(tile, 0));
    let tx = gx * dims;
    let ty = gy * dims;
    let major = select(gy, gx, dot(tx, tx) >= dot(ty, ty));
    let n = f32(TAPS);
    let lod = footprint_lod(vec3f(tx, 0.0), vec3f(ty, 0.0), n) + LOD_BIAS;
    var acc = vec3f(0.0);
    for (var i = 0u; i < TAPS; i++) {
        let off = (f32(i) + 0.5) / n - 0.5;
        acc += textureSampleLevel(tile, tile_sampler, tc + major * off, lod).rgb;
    }
    return acc / n;
}

// Two varyings: the grid's uv (for ON_SURFACE) is tc through the inverse of the affine
// remap, per fragment, rather than a third varying (fewer interpolated floats per pixel
// and fewer vertex outputs; identical values when the remap is the identity).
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

const TAU: f32 = 6.283185307179586;

// The point where the view ray through `pos` (inside the tube, on a chord) meets the
// surface: pos + t d with t = -f / (n . d), f the signed distance, n its gradient.
fn onto_surface(pos: vec3f) -> vec3f {
    let d = -toward_eye(object.lit_eye, pos, object.lit_light.xyz);
    let rho = length(pos.xy);
    let w = vec2f(rho - object.params[0].x, pos.z);
    let lw = max(length(w), 1e-30);
    let f = lw - object.params[0].y;
    let n = vec3f(pos.xy * (w.x / (lw * max(rho, 1e-30))), w.y / lw);
    let nd = dot(n, d);
    let t = select(0.0, -f / nd, nd < -0.05);
    return pos + t * d;
}

// tc at the exact angles of `p`, continued from the interpolated `tc` (no seam jump),
// at most a grid cell from it.
fn exact_tc(p: vec3f, tc: vec2f, uv: vec2f) -> vec2f {
    let ang = vec2f(atan2(p.z, length(p.xy) - object.params[0].x), atan2(p.y, p.x));
    let tiles = object.params[0].zw;
    var delta = tiles * ang / TAU - uv;
    delta = delta - tiles * round(delta / tiles);
    let cell = object.params[1].xy;
    return tc + clamp(delta, -cell, cell) * texp.scale.xy;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4f {
    var pos = in.pos;
    var tc = in.tc;
    if (ON_SURFACE == 1u) {
        pos = onto_surface(in.pos);
        tc = exact_tc(pos, in.tc, (in.tc - texp.offset.xy) / texp.scale.xy);
    }
    let q = pos.xy;
    let ring = object.params[0].x * q * inverseSqrt(max(dot(q, q), 1e-30));
    let normal = vec3f(q - ring, pos.z);
    return vec4f(phong(textured_at(tc, in.tc), normal, pos), 1.0);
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
