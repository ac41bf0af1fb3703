// Shared declarations, prepended to every render shader.
// Group 0: the frame (camera, light). Group 1: the technique's texture.
// Group 2: the object (model rotation, unit-box transform, technique parameters, and the
// eye and the light in its lighting space). wgpu_tex/uniforms.py packs groups 0 and 2.

struct Frame {
    view_proj: mat4x4f,
    eye: vec4f,        // the eye, homogeneous (world): (eye, 1) perspective, (-view_dir, 0) ortho
    view_dir: vec4f,   // xyz: unit camera forward (world)
    ambient: vec4f,    // rgb: ambient colour (Light.ambient)
    diffuse: vec4f,    // rgb: diffuse colour of the light
    specular: vec4f,   // rgb: specular colour; w: shininess
};

struct Object {
    model: mat4x4f,       // rotation about the object's centre, then placement
    normal_mat: mat4x4f,  // rotation applied to normals
    unit_box: vec4f,      // the bounding box mapped uniformly into [0, 1]^3: p * w + xyz
    params: array<vec4f, 4>,  // technique-specific (up to 16 floats; unused ones are 0)
    // The camera and the light in the object's lighting space: the space of the uploaded
    // positions, or of the unit box (an object-space point scaled
    // uniformly and moved). Dot products of unit vectors are the same there as in the
    // world, so Phong is evaluated per fragment without world-space varyings.
    lit_eye: vec4f,       // the eye, homogeneous: (eye, 1) perspective; (unit vector
                          // toward the camera, 0) orthographic, an eye at infinity
    lit_light: vec4f,     // xyz: unit vector toward the light
};

struct TexParams {
    scale: vec4f,   // coordinate remap for emulated clamp-to-border (1 otherwise)
    offset: vec4f,
};

// 0 compiles the lighting out: the renderer sets it from the scene's light.
override LIGHTING: u32 = 1u;

@group(0) @binding(0) var<uniform> frame: Frame;
@group(2) @binding(0) var<uniform> object: Object;

// Unit vector, or `fallback` when v is (nearly) zero: no NaN from degenerate normals.
fn safe_normalize(v: vec3f, fallback: vec3f) -> vec3f {
    let l2 = dot(v, v);
    return select(fallback, v * inverseSqrt(max(l2, 1e-30)), l2 > 1e-30);
}

// Unit vector from `pos` toward the homogeneous eye point `eye`: (eye - pos) for an eye
// at a point, the eye's direction for one at infinity (orthographic). One formula, no
// branch: llvmpipe pays for a uniform branch as if it were divergent (~5 % of a lit frame).
fn toward_eye(eye: vec4f, pos: vec3f, fallback: vec3f) -> vec3f {
    return safe_normalize(eye.xyz - pos * eye.w, fallback);
}

// SHININESS: the specular exponent when it is a whole number 1..255 (the renderer sets
// it from the light): x^SHININESS by repeated squaring, which the shader compiler folds
// to the few multiplications the exponent's bits need (on llvmpipe pow() is exp2(log2)
// in software, a tenth of the lit frame). 0: pow(x, frame.specular.w) for any exponent.
override SHININESS: u32 = 0u;

fn specular_power(x: f32) -> f32 {
    if (SHININESS == 0u) {
        return pow(x, frame.specular.w);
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
    if (LIGHTING == 0u) {   // an override constant: the branch is compiled away
        return base;
    }
    let v = toward_eye(object.lit_eye, pos, object.lit_light.xyz);
    let n_unit = safe_normalize(normal, v);
    let ndv = dot(n_unit, v);
    let n = select(n_unit, -n_unit, ndv < 0.0);
    let l = object.lit_light.xyz;
    let ndl = dot(n, l);
    let rdv = 2.0 * ndl * abs(ndv) - dot(l, v);
    let specular = select(0.0, specular_power(max(rdv, 0.0)), ndl > 0.0);
    return base * (frame.ambient.rgb + frame.diffuse.rgb * max(ndl, 0.0)) + frame.specular.rgb * specular;
}

// The mip level for n taps spread along the major axis of a pixel's footprint whose two
// axes, in texels, are tx and ty (a 2D texture's with z = 0): log2 of the footprint's
// width max(minor, major / n), the minor axis being the parallelogram's area over the
// major one. The software anisotropic filters of carve and the torus take their level
// here (plus their LOD_BIAS) and their tap direction from the longer axis.
fn footprint_lod(tx: vec3f, ty: vec3f, n: f32) -> f32 {
    let lmaj2 = max(max(dot(tx, tx), dot(ty, ty)), 1e-20);
    let c = cross(tx, ty);
    let width2 = max(dot(c, c) / lmaj2, lmaj2 / (n * n));
    return 0.5 * log2(max(width2, 1e-20));
}
