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
    if (l2 > 1e-30) {
        return v * inverseSqrt(l2);
    }
    return fallback;
}

// Unit vector from the surface point toward the eye.
fn to_eye(world_pos: vec3f) -> vec3f {
    if (frame.eye.w > 0.5) {
        return safe_normalize(frame.eye.xyz - world_pos, -frame.view_dir.xyz);
    }
    return -frame.view_dir.xyz;
}

// Phong illumination (ambient + diffuse + specular, directional light, no attenuation)
// modulating `base`. Lit from both sides: the normal is turned toward the viewer.
fn phong(base: vec3f, normal: vec3f, world_pos: vec3f) -> vec3f {
    if (LIGHTING == 0u || frame.light_dir.w < 0.5) {
        return base;
    }
    let v = to_eye(world_pos);
    var n = safe_normalize(normal, v);
    if (dot(n, v) < 0.0) {
        n = -n;
    }
    let l = frame.light_dir.xyz;
    let ndl = dot(n, l);
    let diffuse = max(ndl, 0.0);
    var specular = 0.0;
    if (ndl > 0.0) {
        let r = reflect(-l, n);
        specular = pow(max(dot(r, v), 0.0), frame.phong.w);
    }
    return base * (frame.phong.x + frame.phong.y * diffuse) + vec3f(frame.phong.z * specular);
}
