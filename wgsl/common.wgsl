// Shared declarations, prepended to every render shader.
// Group 0: the frame (camera, light). Group 1: the technique's texture.
// Group 2: the object (model rotation, carve transform, technique parameters).

struct Frame {
    view_proj: mat4x4f,
    eye: vec4f,        // xyz: eye position (world); w: 1 perspective, 0 orthographic
    view_dir: vec4f,   // xyz: unit camera forward (world)
    light_dir: vec4f,  // xyz: unit vector toward the light; w: 1 lighting on, 0 off
    phong: vec4f,      // ambient, diffuse, specular, shininess
};

struct Object {
    model: mat4x4f,       // rotation about the object's centre, then placement
    normal_mat: mat4x4f,  // rotation applied to normals
    carve: vec4f,         // xyz: carve offset, w: carve scale (tc = p * w + xyz)
    params: vec4f,        // technique-specific
    // The camera and the light in the object's lighting space: the space of the uploaded
    // positions, or of carve's texture coordinates (an object-space point scaled
    // uniformly and moved). Dot products of unit vectors are the same there as in the
    // world, so Phong is evaluated per fragment without world-space varyings.
    lit_eye: vec4f,       // xyz: the eye; w: 1 perspective, 0 orthographic
    lit_view: vec4f,      // xyz: unit camera forward
    lit_light: vec4f,     // xyz: unit vector toward the light
};

struct TexParams {
    scale: vec4f,   // coordinate remap for emulated clamp-to-border (1 otherwise)
    offset: vec4f,
};

// 0 compiles the lighting out (scenes with the light off); the frame's flag still applies.
override LIGHTING: u32 = 1u;

@group(0) @binding(0) var<uniform> frame: Frame;
@group(2) @binding(0) var<uniform> object: Object;

// Unit vector, or `fallback` when v is (nearly) zero: no NaN from degenerate normals.
fn safe_normalize(v: vec3f, fallback: vec3f) -> vec3f {
    let l2 = dot(v, v);
    return select(fallback, v * inverseSqrt(max(l2, 1e-30)), l2 > 1e-30);
}

// Unit vector from the world-space point toward the eye (world space).
fn to_eye_world(world_pos: vec3f) -> vec3f {
    if (frame.eye.w > 0.5) {
        return safe_normalize(frame.eye.xyz - world_pos, -frame.view_dir.xyz);
    }
    return -frame.view_dir.xyz;
}

// SHININESS: the specular exponent when it is a whole number 1..255 (the renderer sets
// it from the light): x^SHININESS by repeated squaring, which the shader compiler folds
// to the few multiplications the exponent's bits need (on llvmpipe pow() is exp2(log2)
// in software, a tenth of the lit frame). 0: pow(x, frame.phong.w) for any exponent.
override SHININESS: u32 = 0u;

fn specular_power(x: f32) -> f32 {
    if (SHININESS == 0u) {
        return pow(x, frame.phong.w);
    }
    var b = x;
    var r = select(1.0, b, (SHININESS & 1u) != 0u);
    for (var bit = 1u; bit < 8u; bit++) {
        b = b * b;
        r = r * select(1.0, b, ((SHININESS >> bit) & 1u) != 0u);
    }
    return r;
}

// Phong illumination (ambient + diffuse + specular, directional light, no attenuation)
// modulating `base`, with `normal` and the surface point `pos` in the object's lighting
// space (see Object). Lit from both sides: the normal is turned toward the viewer. The
// specular cosine r.v with r = reflect(-l, n) is written 2 (n.l)(n.v) - l.v.
fn phong(base: vec3f, normal: vec3f, pos: vec3f) -> vec3f {
    if (LIGHTING == 0u || frame.light_dir.w < 0.5) {
        return base;
    }
    var v = -object.lit_view.xyz;
    if (object.lit_eye.w > 0.5) {
        v = safe_normalize(object.lit_eye.xyz - pos, v);
    }
    let n_unit = safe_normalize(normal, v);
    let ndv = dot(n_unit, v);
    let n = select(n_unit, -n_unit, ndv < 0.0);
    let l = object.lit_light.xyz;
    let ndl = dot(n, l);
    let rdv = 2.0 * ndl * abs(ndv) - dot(l, v);
    let specular = select(0.0, specular_power(max(rdv, 0.0)), ndl > 0.0);
    return base * (frame.phong.x + frame.phong.y * max(ndl, 0.0)) + vec3f(frame.phong.z * specular);
}
