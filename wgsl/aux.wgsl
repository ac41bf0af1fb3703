// aux: the frame's geometric outputs, drawn for every object whatever its technique
// (the engine's own shader, not a technique's; common.wgsl is prepended). Per pixel:
// xyz the unit normal in the camera-aligned world (the camera's frame: x right, y up,
// z toward the viewer), w the z of the surface point there; the renderer turns w into
// the linear eye-space depth (the eye's distance along the view axis minus z) and marks
// pixels no object covers (cleared to 0: their normal is the zero vector).

struct AuxOut {
    @builtin(position) clip: vec4f,
    @location(0) normal: vec3f,
    @location(1) world_z: f32,
};

@vertex
fn vs_main(@location(0) position: vec3f, @location(1) normal: vec3f) -> AuxOut {
    var out: AuxOut;
    let world = object.model * vec4f(position, 1.0);
    out.clip = frame.view_proj * world;
    out.normal = (object.normal_mat * vec4f(normal, 0.0)).xyz;
    out.world_z = world.z;
    return out;
}

@fragment
fn fs_main(in: AuxOut) -> @location(0) vec4f {
    return vec4f(safe_normalize(in.normal, vec3f(0.0, 0.0, 1.0)), in.world_z);
}
