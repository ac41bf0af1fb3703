// solids: procedural volumes written by a compute shader into level 0 of a 3D
// rgba8unorm texture, one thread per voxel. (Compute shader; common.wgsl is not
// prepended.) The formulas are wgpu_tex/scene/procedural.py's, term for term: value noise
// on periodic lattices with quintic interpolation, the lattices' random values made from
// the seed on the CPU (numpy's generator, in the CPU generator's order) and uploaded as
// one flat array; layer k of `params.layers` is (offset into it, nx, ny, nz). The CPU
// indexes a lattice [z][y][x] and interpolates along z, then y, then x; so does this.
//
// Voxel (i, j, k) has the coordinate ((i, j, k) + 0.5) / max(X, Y, Z): non-cubic volumes
// are crops of the same pattern. The colour is round(clamp(rgb, 0, 1) * 255) / 255, so the
// unorm store keeps the rounded level.

struct Params {
    size: vec4u,                  // X, Y, Z, and the largest of them
    layers: array<vec4u, 12>,     // offset, nx, ny, nz of each lattice
};

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> lattice: array<f32>;
@group(0) @binding(2) var volume: texture_storage_3d<rgba8unorm, write>;

const TAU: f32 = 6.283185307179586;

fn fade(f: f32) -> f32 {
    return f * f * f * (f * (f * 6.0 - 15.0) + 10.0);
}

// Value noise of lattice `k` at the unit coordinate c (x, y, z) in [0, 1): lattice units
// c * n, so the cell index is in [0, n) and wraps only at its upper neighbour (no integer
// division: llvmpipe runs those one lane at a time).
fn noise(k: u32, c: vec3f) -> f32 {
    let layer = params.layers[k];
    let n = layer.yzw;
    let p = c * vec3f(n);
    let fl = floor(p);
    let f = p - fl;
    let w = vec3f(fade(f.x), fade(f.y), fade(f.z));
    let i0 = min(vec3u(fl), n - 1u);
    let up = i0 + 1u;
    let i1 = select(up, vec3u(0u), up == n);
    // rows of x (y, z fixed): offsets of the four (y, z) corners
    let ny = layer.z;
    let nx = layer.y;
    let r00 = layer.x + (i0.z * ny + i0.y) * nx;
    let r10 = layer.x + (i0.z * ny + i1.y) * nx;
    let r01 = layer.x + (i1.z * ny + i0.y) * nx;
    let r11 = layer.x + (i1.z * ny + i1.y) * nx;
    // along z first, then y, then x (the CPU's order)
    let z00 = lattice[r00 + i0.x] + (lattice[r01 + i0.x] - lattice[r00 + i0.x]) * w.z;
    let z10 = lattice[r10 + i0.x] + (lattice[r11 + i0.x] - lattice[r10 + i0.x]) * w.z;
    let z01 = lattice[r00 + i1.x] + (lattice[r01 + i1.x] - lattice[r00 + i1.x]) * w.z;
    let z11 = lattice[r10 + i1.x] + (lattice[r11 + i1.x] - lattice[r10 + i1.x]) * w.z;
    let y0 = z00 + (z10 - z00) * w.y;
    let y1 = z01 + (z11 - z01) * w.y;
    return y0 + (y1 - y0) * w.x;
}

// sum over `octaves` layers from `first` of |noise| / 2^o
fn turbulence(first: u32, octaves: u32, c: vec3f) -> f32 {
    var total = 0.0;
    var amp = 1.0;
    for (var o = 0u; o < octaves; o++) {
        total += abs(noise(first + o, c)) * amp;
        amp *= 0.5;
    }
    return total;
}

// piecewise-linear ramp through four stops (np.interp), clamped at the ends
fn ramp4(v: f32, stops: vec4f, c0: vec3f, c1: vec3f, c2: vec3f, c3: vec3f) -> vec3f {
    if (v <= stops.y) {
        return mix(c0, c1, clamp((v - stops.x) / (stops.y - stops.x), 0.0, 1.0));
    }
    if (v <= stops.z) {
        return mix(c1, c2, (v - stops.y) / (stops.z - stops.y));
    }
    return mix(c2, c3, clamp((v - stops.z) / (stops.w - stops.z), 0.0, 1.0));
}

fn voxel_coord(id: vec3u) -> vec3f {
    return (vec3f(id) + 0.5) / f32(params.size.w);
}

fn store(id: vec3u, rgb: vec3f) {
    let level = round(clamp(rgb, vec3f(0.0), vec3f(1.0)) * 255.0);
    textureStore(volume, id, vec4f(level / 255.0, 1.0));
}

fn outside(id: vec3u) -> bool {
    return any(id >= params.size.xyz);
}

// marble: layers 0-4 the vein turbulence (periods 2..32), 5-8 the secondary veins'
// (3..24), 9 the tint (3)
@compute @workgroup_size(4, 4, 4)
fn cs_marble(@builtin(global_invocation_id) id: vec3u) {
    if (outside(id)) {
        return;
    }
    let c = voxel_coord(id);
    let turb = turbulence(0u, 5u, c);
    let turb2 = turbulence(5u, 4u, c);
    let tint = noise(9u, c);
    let phase = TAU * 3.0 * (c.x + 0.5 * c.y + 0.3 * c.z);
    let s = sin(phase + 5.0 * turb);
    let a = 1.0 - abs(s);
    let a2 = a * a;
    let vein = a2 * a2;
    let s2 = sin(1.7 * phase + 6.0 * turb2 + 1.7);
    let b = 1.0 - abs(s2);
    let b2 = b * b;
    let b4 = b2 * b2;
    let vein2 = b4 * b4 * b2 * 0.5;
    let halo = a * sqrt(a) * 0.3;
    let v = clamp(max(max(vein, vein2), halo) + 0.06 * tint, 0.0, 1.0);
    var rgb = ramp4(v, vec4f(0.0, 0.3, 0.65, 1.0), vec3f(0.95, 0.93, 0.88),
                    vec3f(0.85, 0.85, 0.83), vec3f(0.58, 0.62, 0.67), vec3f(0.33, 0.38, 0.46));
    rgb += 0.03 * tint * vec3f(1.0, 0.6, -0.2);
    store(id, rgb);
}

// wood: growth rings around the vertical axis through the block's centre, layers 0-3 the
// ring turbulence (periods (4, 1, 4) .. (32, 8, 32) in x, y, z: stretched along the
// grain), 4 the slow wobble of the rings (3), 5 the fine streaks (32, 4, 32)
@compute @workgroup_size(4, 4, 4)
fn cs_wood(@builtin(global_invocation_id) id: vec3u) {
    if (outside(id)) {
        return;
    }
    let c = voxel_coord(id);
    let turb = turbulence(0u, 4u, c);
    let wobble = noise(4u, c);
    let streak = noise(5u, c);
    let dx = c.x - 0.5;
    let dz = c.z - 0.5;
    let rr = sqrt(dx * dx + dz * dz) * 10.0 + 0.35 * turb + 0.15 * wobble;
    let h = 0.5 - 0.5 * cos(TAU * rr);
    let ring = h * h * h;
    let v = clamp(ring + 0.08 * streak, 0.0, 1.0);
    let rgb = ramp4(v, vec4f(0.0, 0.6, 0.6, 1.0), vec3f(0.78, 0.55, 0.32),
                    vec3f(0.66, 0.43, 0.23), vec3f(0.66, 0.43, 0.23), vec3f(0.40, 0.23, 0.11));
    store(id, rgb);
}
