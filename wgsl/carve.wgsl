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

// TAPS: 0 (the default) = one hardware tap (textureSampleBias: an isotropic footprint,
// blurred along the short axis where the surface is oblique). n >= 1: a software
// anisotropic filter in 3D, n trilinear taps spread along the major axis of the pixel's
// footprint in texel space (the longer of the screen derivatives of tc), each from the
// level of the footprint's width max(minor, major / n) plus LOD_BIAS, the minor axis
// being the parallelogram's area over the major axis.
override TAPS: u32 = 0u;

@group(1) @binding(0) var<uniform> texp: TexParams;
@group(1) @binding(1) var volume: texture_3d<f32>;
@group(1) @binding(2) var volume_sampler: sampler;

fn solid_at(tc: vec3f) -> vec3f {
    if (TAPS == 0u) {
        return textureSampleBias(volume, volume_sampler, tc, LOD_BIAS).rgb;
    }
    let gx = dpdx(tc);
    let gy = dpdy(tc);
    let dims = vec3f(textureDimensions(volume, 0));
    let tx = gx * dims;
    let ty = gy * dims;
    let major = select(gy, gx, dot(tx, tx) >= dot(ty, ty));
    let n = f32(TAPS);
    let lod = footprint_lod(tx, ty, n) + LOD_BIAS;
    var acc = vec3f(0.0);
    for (var i = 0u; i < TAPS; i++) {
        let off = (f32(i) + 0.5) / n - 0.5;
        acc += textureSampleLevel(volume, volume_sampler, tc + major * off, lod).rgb;
    }
    return acc / n;
}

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
    return vec4f(phong(solid_at(tc), in.normal, in.tc), 1.0);
}

// -- cut planes (fs_cut; see wgpu_tex/techniques/carve.py for the method and why) --------
// CUTS planes in texture-coordinate space, object.params[i]: xyz the unit normal, w the
// offset; the removed side is dot(n, tc) > w. Front faces there are discarded; a back face
// seen through the opening is shaded as the cap: walking from it toward the eye, the first
// plane crossed is where the view ray enters the kept part, and the cap point is there:
// the volume sampled at that point (the same tc as the uncut model's), lit with the plane's
// normal. The fragment keeps the back face's own depth: a kept front face behind an opening
// that lies outside the solid (a concave model) must still win the depth test.
override CUTS: u32 = 0u;

struct CutSurface {
    pos: vec3f,      // texture-coordinate space: the fragment's point, or the cap's
    normal: vec3f,   // object space
};

// The surface a fragment of the cut model shows (the caller has discarded the removed
// side): a front face itself; a back face seen through the opening, the cap.
fn cut_surface(in: VertexOut, front: bool) -> CutSurface {
    var out = CutSurface(in.tc, in.normal);
    if (!front) {
        // to_eye: toward the eye, scaled so that s = 1 is the eye (perspective); at
        // infinity (ortho, w = 0) every s > 0 lies in front of it.
        let eye = object.lit_eye;
        let to_eye = eye.xyz - in.tc * eye.w;
        var s_cap = select(3.0e38, 1.0, eye.w != 0.0);
        var cap = CUTS;
        for (var i = 0u; i < CUTS; i++) {
            let plane = object.params[i];
            let rate = dot(plane.xyz, to_eye);
            if (rate > 0.0) {
                let s = (plane.w - dot(plane.xyz, in.tc)) / rate;
                if (s < s_cap) {
                    s_cap = s;
                    cap = i;
                }
            }
        }
        if (cap < CUTS) {
            out.pos = in.tc + s_cap * to_eye;
            out.normal = object.params[cap].xyz;
        }
    }
    return out;
}

fn removed(tc: vec3f) -> bool {
    for (var i = 0u; i < CUTS; i++) {
        let plane = object.params[i];
        if (dot(plane.xyz, tc) > plane.w) {
            return true;
        }
    }
    return false;
}

@fragment
fn fs_cut(in: VertexOut, @builtin(front_facing) front: bool) -> @location(0) vec4f {
    if (removed(in.tc)) {
        discard;
    }
    let surf = cut_surface(in, front);
    let tc = surf.pos * texp.scale.xyz + texp.offset.xyz;
    return vec4f(phong(solid_at(tc), surf.normal, surf.pos), 1.0);
}

// The aux outputs of the cut model (the engine's aux.wgsl layout: the camera-aligned unit
// normal, and the z of the shown point there): the cap's plane normal and the cap point
// where the cap is drawn. Uses no group 1 binding (drawn with the aux pipeline layout).
@fragment
fn fs_cut_aux(in: VertexOut, @builtin(front_facing) front: bool) -> @location(0) vec4f {
    if (removed(in.tc)) {
        discard;
    }
    let surf = cut_surface(in, front);
    let p = (surf.pos - object.unit_box.xyz) / object.unit_box.w;   // the model's frame
    let world = object.model * vec4f(p, 1.0);
    let n = (object.normal_mat * vec4f(surf.normal, 0.0)).xyz;
    return vec4f(safe_normalize(n, vec3f(0.0, 0.0, 1.0)), world.z);
}

// The object-id output of the cut model: the object's id (OBJECT_ID, which the renderer
// sets per object) wherever the cut model shows, nothing where the cut removed it. Uses
// no group 1 binding (drawn with the aux pipeline layout).
override OBJECT_ID: u32 = 0u;

@fragment
fn fs_cut_ids(in: VertexOut) -> @location(0) vec4u {
    if (removed(in.tc)) {
        discard;
    }
    return vec4u(OBJECT_ID, 0u, 0u, 0u);
}
