// Selective shading (wgpu_tex/graph/reshade.py): mark the under-sampled pixels, put the
// marks in the fine pass's stencil, and average the marked pixels' re-shaded sub-pixel
// samples into the colour. (common.wgsl is not prepended.) Each pipeline has
// its own layout ("auto").

struct Mark {
    size: vec4f,     // xy: the image's size in pixels
    levels: vec4f,   // x: MSAA samples' spread, y: departure from the neighbours' mean
                     // (both in 0..1 colour units); z: the number of samples (MSAA);
                     // w: k, the fine targets' size over the image's
};

@group(0) @binding(0) var<uniform> mk: Mark;
@group(0) @binding(1) var frame_ms: texture_multisampled_2d<f32>;
@group(0) @binding(2) var frame_1: texture_2d<f32>;
@group(0) @binding(3) var marks: texture_storage_2d<rgba8unorm, write>;

fn biggest(v: vec3f) -> f32 {
    return max(v.x, max(v.y, v.z));
}

fn resolved_ms(p: vec2i) -> vec3f {
    var sum = vec3f(0.0);
    let n = i32(mk.levels.z);
    for (var i = 0; i < n; i++) {
        sum += textureLoad(frame_ms, p, i).rgb;
    }
    return sum / f32(n);
}

fn neighbours(p: vec2i, dims: vec2i) -> array<vec2i, 4> {
    return array<vec2i, 4>(max(p - vec2i(1, 0), vec2i(0)), min(p + vec2i(1, 0), dims - 1),
                           max(p - vec2i(0, 1), vec2i(0)), min(p + vec2i(0, 1), dims - 1));
}

// One thread per image pixel: the mark, from the MSAA samples when the frame has them.
fn mark(p: vec2i, dims: vec2i, spread: f32, departure: f32) {
    let on = spread > mk.levels.x || departure > mk.levels.y;
    textureStore(marks, p, vec4f(select(0.0, 1.0, on), spread, departure, 1.0));
}

@compute @workgroup_size(8, 8)
fn mark_ms(@builtin(global_invocation_id) id: vec3u) {
    let dims = vec2i(textureDimensions(frame_ms));
    let p = vec2i(id.xy);
    if (p.x >= dims.x || p.y >= dims.y) {
        return;
    }
    let s0 = textureLoad(frame_ms, p, 0).rgb;
    var spread = 0.0;
    let n = i32(mk.levels.z);
    for (var i = 1; i < n; i++) {
        spread = max(spread, biggest(abs(textureLoad(frame_ms, p, i).rgb - s0)));
    }
    let c = resolved_ms(p);
    let q = neighbours(p, dims);
    let mean = (resolved_ms(q[0]) + resolved_ms(q[1]) + resolved_ms(q[2]) + resolved_ms(q[3])) * 0.25;
    mark(p, dims, spread, biggest(abs(c - mean)));
}

@compute @workgroup_size(8, 8)
fn mark_1(@builtin(global_invocation_id) id: vec3u) {
    let dims = vec2i(textureDimensions(frame_1));
    let p = vec2i(id.xy);
    if (p.x >= dims.x || p.y >= dims.y) {
        return;
    }
    let c = textureLoad(frame_1, p, 0).rgb;
    let q = neighbours(p, dims);
    let mean = (textureLoad(frame_1, q[0], 0).rgb + textureLoad(frame_1, q[1], 0).rgb +
                textureLoad(frame_1, q[2], 0).rgb + textureLoad(frame_1, q[3], 0).rgb) * 0.25;
    mark(p, dims, 0.0, biggest(abs(c - mean)));
}

// A triangle covering the viewport (on llvmpipe one big triangle whose unmarked
// fragments are discarded costs less than a small quad per marked pixel: a software
// rasterizer pays per triangle).
@vertex
fn vs_full(@builtin(vertex_index) i: u32) -> @builtin(position) vec4f {
    let uv = vec2f(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4f(uv * 2.0 - 1.0, 0.0, 1.0);
}

@group(0) @binding(4) var mark_in: texture_2d<f32>;

// The fine pass's first draw: the stencil reference in the k x k fine pixels of every
// marked pixel.
@fragment
fn fs_stencil(@builtin(position) pos: vec4f) -> @location(0) vec4f {
    if (textureLoad(mark_in, vec2i(pos.xy) / i32(mk.levels.w), 0).r < 0.5) {
        discard;
    }
    return vec4f(0.0);
}

@group(0) @binding(5) var block: texture_2d<f32>;

// The mean of a marked pixel's k x k fine samples; the other pixels are left as they are.
@fragment
fn fs_composite(@builtin(position) pos: vec4f) -> @location(0) vec4f {
    if (textureLoad(mark_in, vec2i(pos.xy), 0).r < 0.5) {
        discard;
    }
    let k = i32(mk.levels.w);
    let base = vec2i(pos.xy) * k;
    var sum = vec4f(0.0);
    for (var y = 0; y < k; y++) {
        for (var x = 0; x < k; x++) {
            sum += textureLoad(block, base + vec2i(x, y), 0);
        }
    }
    return sum / f32(k * k);
}
