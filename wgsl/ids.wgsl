// ids: which object each pixel shows, drawn for every object whatever its technique (the
// engine's own shader, not a technique's; common.wgsl is prepended). The renderer draws
// object i with first instance i + 1, so the instance index is the id; the target is
// cleared to 0 (background). Flat: an id is never interpolated.

struct IdOut {
    @builtin(position) clip: vec4f,
    @location(0) @interpolate(flat) id: u32,
};

@vertex
fn vs_main(@location(0) position: vec3f, @builtin(instance_index) instance: u32) -> IdOut {
    var out: IdOut;
    out.clip = frame.view_proj * (object.model * vec4f(position, 1.0));
    out.id = instance;
    return out;
}

@fragment
fn fs_main(in: IdOut) -> @location(0) vec4u {
    return vec4u(in.id, 0u, 0u, 0u);
}
