// mirror: a mirror object lit by a spherical environment map (a photo of a mirror ball),
// sampled as a plain 2D texture, no cube map. Pure reflection: no Phong.
//
// World space is camera-aligned (camera at +z looking toward -z, y up) and fixed to the
// environment; the model rotates (object.normal_mat). Per fragment the interpolated
// normal is normalised and turned into a sphere-map coordinate tc in [0,1]^2 (t = 1 at
// the top of the map), sampled at (tc.x, 1 - tc.y) since image row 0 is the top.
//   LOOKUP 0, "normal":  tc = ((1 + nx) / 2, (1 + ny) / 2)  (exact for a parallel view)
//   LOOKUP 1, "reflect": r = u - 2 n (n.u) with u the unit eye ray,
//                        m = 2 sqrt(rx^2 + ry^2 + (rz + 1)^2), tc = r.xy / m + 1/2
//                        (GL_SPHERE_MAP; exact under perspective, equal to "normal"
//                        when u = (0, 0, -1))
// Rim: normals facing away from the viewer and reflections straight back (m -> 0) map to
// the rim of the disk in the direction of n.xy; tc is pulled inside the disk far enough
// that no filter tap (bilinear, and the mip level it samples) reads a texel whose centre
// lies outside the disk. No NaN: every normalisation and division is guarded.
//   PER_VERTEX 1: tc is computed per vertex and interpolated (cheaper, less exact: the
//                 lookup is not linear across a triangle); 0 (default): per fragment.
//   SPHERE: the model is a sphere (the built-in one: a polyhedron inscribed in it), centre
//           and radius in unit-box space in object.params[0]; the fragment reflects about
//           the sphere's exact normal instead of the interpolated one, so the interior no
//           longer depends on the tessellation. 1 (default for the built-in sphere): the
//           normal through the fragment's point, (p - c) / |p - c| (as cheap as the
//           interpolated normal); 2: at the point where the eye ray meets the sphere (the
//           near root of |p + t u - c|^2 = rho^2; exact, about 1.2-1.5x the frame time on
//           llvmpipe). 0 (default for other meshes): the interpolated vertex normal.
//   LOD_BIAS: added to the mip level the footprint asks for (a trilinear tap blurs about
//             twice the footprint; the bias that best matches a box-filtered pixel was
//             measured in bench/time_vs_error.py).

override LOOKUP: u32 = 1u;
override PER_VERTEX: u32 = 0u;
override LOD_BIAS: f32 = 0.0;
override SPHERE: u32 = 0u;

@group(1) @binding(0) var<uniform> texp: TexParams;
@group(1) @binding(1) var envmap: texture_2d<f32>;
@group(1) @binding(2) var envmap_sampler: sampler;

// Two varyings: an unused third one (the per-vertex tc) cost ~5 % of the frame on
// llvmpipe, so with PER_VERTEX 1 the lookup's tc travels in `normal.xy` instead.
struct VertexOut {
    @builtin(position) clip: vec4f,
    @location(0) normal: vec3f,     // world space; PER_VERTEX 1: (tc, 0)
    @location(1) world_pos: vec3f,  // PER_VERTEX 1: unused
};

@vertex
fn vs_main(@location(0) position: vec3f, @location(1) normal: vec3f) -> VertexOut {
    var out: VertexOut;
    let world = object.model * vec4f(position, 1.0);
    out.clip = frame.view_proj * world;
    out.normal = (object.normal_mat * vec4f(normal, 0.0)).xyz;
    out.world_pos = world.xyz;
    if (PER_VERTEX == 1u) {
        let u = eye_ray(world.xyz);
        out.normal = vec3f(sphere_map_tc(safe_normalize(out.normal, -u), u), 0.0);
    }
    return out;
}

// Unit 2D vector, or (1, 0) when v is (nearly) zero.
fn safe_dir2(v: vec2f) -> vec2f {
    let l2 = dot(v, v);
    return select(vec2f(1.0, 0.0), v * inverseSqrt(max(l2, 1e-30)), l2 > 1e-30);
}

// Unit eye ray (from the eye toward the surface point).
fn eye_ray(world_pos: vec3f) -> vec3f {
    return -toward_eye(frame.eye, world_pos, -frame.view_dir.xyz);
}

// Sphere-map coordinate (t up) of the unit normal n seen along the unit ray u.
fn sphere_map_tc(n: vec3f, u: vec3f) -> vec2f {
    if (LOOKUP == 0u) {
        // facing away (nz < 0, interpolation at silhouettes): the rim point toward n.xy
        let rim = 0.5 + 0.5 * safe_dir2(n.xy);
        return select(0.5 + 0.5 * n.xy, rim, n.z < 0.0);
    }
    // a normal facing away reflects like one on the silhouette: r = u
    let d = min(dot(n, u), 0.0);
    let r = u - 2.0 * d * n;
    let m = 2.0 * sqrt(r.x * r.x + r.y * r.y + (r.z + 1.0) * (r.z + 1.0));
    // m -> 0: r points straight back at (0, 0, -1), the whole rim; take the side n faces
    let rim = 0.5 + 0.5 * safe_dir2(n.xy);
    return select(r.xy / max(m, 1e-6) + 0.5, rim, m < 1e-4);
}

// The normal of the sphere (centre and radius in unit-box space, object.params[0]) for
// the world point p on an inscribed triangle seen along the unit eye ray u: SPHERE 1 the
// direction from the centre through p; SPHERE 2 at the ray's first hit of the sphere (the
// interpolated normal n where the ray misses it: only at the rim, by rounding).
fn sphere_normal(p: vec3f, u: vec3f, n: vec3f) -> vec3f {
    let s = object.unit_box.w;
    let c = (object.model * vec4f((object.params[0].xyz - object.unit_box.xyz) / s, 1.0)).xyz;
    let q = p - c;
    if (SPHERE == 1u) {
        return q;
    }
    let rho = object.params[0].w / s * length(object.model[0].xyz);
    let b = dot(q, u);
    let k = dot(q, q) - rho * rho;      // <= 0 on an inscribed polyhedron
    let disc = b * b - k;
    // near root t = -b - sqrt(disc), written without cancellation for b < 0
    let t = k / max(sqrt(max(disc, 0.0)) - b, 1e-30);
    return select(n, q + t * u, disc >= 0.0 && b < 0.0);
}

// The environment reflected at a fragment whose interpolated world normal and point are
// `normal` and `world_pos` (PER_VERTEX 1: `normal.xy` is the tc), filtered over a
// footprint of `share` times the pixel's squared footprint (1: the whole pixel).
fn reflection(normal: vec3f, world_pos: vec3f, share: f32) -> vec3f {
    var tc = normal.xy;
    if (PER_VERTEX == 0u) {
        let u = eye_ray(world_pos);
        var n = safe_normalize(normal, -u);
        if (SPHERE != 0u) {
            n = safe_normalize(sphere_normal(world_pos, u, n), n);
        }
        tc = sphere_map_tc(n, u);
    }

    // texel size of the map (unpadded: border mode pads one texel per side)
    let dims = vec2f(textureDimensions(envmap, 0));
    let size = max(dims * texp.scale.xy, vec2f(1.0));
    let texels = min(size.x, size.y);
    // keep the bilinear taps at level 0 inside the disk: radius <= 1/2 - 1.5 texels
    let rmax = max(0.5 - 1.5 / texels, 0.0);
    let off = tc - 0.5;
    let rad = length(off);
    tc = select(tc, 0.5 + off * (rmax / max(rad, 1e-30)), rad > rmax);

    let coord = vec2f(tc.x, 1.0 - tc.y) * texp.scale.xy + texp.offset.xy;
    // level of detail as the hardware would choose it, capped so that the mip level's
    // footprint (about 2.13 * 2^ceil(lod) texels) still ends inside the disk
    let gx = dpdx(coord) * dims;
    let gy = dpdy(coord) * dims;
    // clamp(log2(rho) + LOD_BIAS, 0, max(log2(to_rim / 4.5), 0)), with rho^2 the larger
    // squared footprint axis, taken as one log2 of the clamped square (log2 is monotonic;
    // in software a log2 and a square root fewer per pixel)
    let rho2 = max(dot(gx, gx), dot(gy, gy)) * share;
    let to_rim = (0.5 - min(rad, rmax)) * texels;
    let lod = 0.5 * log2(clamp(rho2 * exp2(2.0 * LOD_BIAS), 1.0, max(to_rim * to_rim / 20.25, 1.0)));
    return textureSampleLevel(envmap, envmap_sampler, coord, lod).rgb;
}

// SUBPIXELS k > 1 (per-fragment lookups only): the reflection at k x k points of the
// pixel, each from the normal and point extrapolated there along their screen
// derivatives, each filtered over its 1/k^2 of the footprint, averaged: shading at k^2
// samples where a curved mirror turns the reflection within a pixel (what MSAA does not
// do) without rasterising k^2 times the pixels (on llvmpipe no faster than supersampling:
// bench/TIME_VS_ERROR.md).
override SUBPIXELS: u32 = 1u;

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4f {
    if (SUBPIXELS <= 1u || PER_VERTEX == 1u) {
        return vec4f(reflection(in.normal, in.world_pos, 1.0), 1.0);
    }
    let dnx = dpdx(in.normal);
    let dny = dpdy(in.normal);
    let dpx = dpdx(in.world_pos);
    let dpy = dpdy(in.world_pos);
    let k = f32(SUBPIXELS);
    var acc = vec3f(0.0);
    for (var j = 0u; j < SUBPIXELS; j++) {
        for (var i = 0u; i < SUBPIXELS; i++) {
            let o = (vec2f(f32(i), f32(j)) + 0.5) / k - 0.5;
            acc += reflection(in.normal + o.x * dnx + o.y * dny,
                              in.world_pos + o.x * dpx + o.y * dpy, 1.0 / (k * k));
        }
    }
    return vec4f(acc / (k * k), 1.0);
}
