// torus_gen: writes the torus grid straight into the vertex and index buffers.
// (Compute shader; common.wgsl is not prepended.)
//
// Layout, as geometry.torus_grid: vertex v(i, j) = j * (n_psi + 1) + i for i in 0..n_psi
// (tube angle psi = 2 pi i / n_psi) and j in 0..n_phi (ring angle phi = 2 pi j / n_phi).
// The seam rings i = n_psi and j = n_phi repeat angle 0 (trig of i % n_psi), so they are
// bit-identical copies of the first rings, while uv = tiles * (i / n_psi, j / n_phi) runs on
// to exactly the tile count: the texture coordinate is continuous across the seam.
// Cell (i, j) -> triangles (a, d, c), (a, c, b), a = v(i,j), b = v(i+1,j), c = v(i+1,j+1),
// d = v(i,j+1). Arrays are flat f32 (a vec3 array would be 16-byte aligned).
//
// One thread per vertex and per cell; the workgroups may form a 2D grid (the renderer
// spreads them when one dimension's limit of 65535 is not enough): the id is flattened.

struct Params {
    radii: vec2f,        // R, r
    tiles: vec2f,        // U (around the tube), V (around the ring)
    n_psi: u32,
    n_phi: u32,
    vertex_count: u32,
    cell_count: u32,
};

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read_write> positions: array<f32>;
@group(0) @binding(2) var<storage, read_write> normals: array<f32>;
@group(0) @binding(3) var<storage, read_write> uvs: array<f32>;
@group(0) @binding(4) var<storage, read_write> indices: array<u32>;

const HALF_PI: f32 = 1.5707963267948966;

// (cos x, sin x) for x in [0, pi/4]: Taylor polynomials whose truncation error (< 2e-9)
// is below float32 rounding there. WGSL's built-in sin/cos only promise 2^-11 absolute.
fn cos_sin_octant(x: f32) -> vec2f {
    let x2 = x * x;
    let s = x * (1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0
            + x2 * (1.0 / 362880.0)))));
    let c = 1.0 + x2 * (-0.5 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40320.0
            + x2 * (-1.0 / 3628800.0)))));
    return vec2f(c, s);
}

// (cos, sin) of 2 pi k / n for 0 <= k < n < 2^24, the angle reduced exactly in integers:
// 2 pi k / n = q pi/2 + (pi/2) m / n with quadrant q and 0 <= m < n; past the octant,
// (pi/2) (n - m) / n is used with cos and sin swapped. Angle 0 gives exactly (1, 0).
fn unit_circle(k: u32, n: u32) -> vec2f {
    let q = (4u * k) / n;
    let m = 4u * k - q * n;
    var cs: vec2f;
    if (2u * m <= n) {
        cs = cos_sin_octant(HALF_PI * (f32(m) / f32(n)));
    } else {
        cs = cos_sin_octant(HALF_PI * (f32(n - m) / f32(n))).yx;
    }
    switch q {
        case 0u: { return cs; }
        case 1u: { return vec2f(-cs.y, cs.x); }
        case 2u: { return -cs; }
        default: { return vec2f(cs.y, -cs.x); }
    }
}

fn write_vertex(t: u32) {
    let row = params.n_psi + 1u;
    let i = t % row;
    let j = t / row;
    let tube = unit_circle(i % params.n_psi, params.n_psi);   // (cos psi, sin psi)
    let ring = unit_circle(j % params.n_phi, params.n_phi);   // (cos phi, sin phi)
    let R = params.radii.x;
    let r = params.radii.y;
    let rho = R + r * tube.x;
    positions[3u * t] = rho * ring.x;
    positions[3u * t + 1u] = rho * ring.y;
    positions[3u * t + 2u] = r * tube.y;
    // the analytic unit normal: finite even where dP/dphi vanishes (spindle torus, r >= R)
    normals[3u * t] = tube.x * ring.x;
    normals[3u * t + 1u] = tube.x * ring.y;
    normals[3u * t + 2u] = tube.y;
    uvs[2u * t] = params.tiles.x * (f32(i) / f32(params.n_psi));
    uvs[2u * t + 1u] = params.tiles.y * (f32(j) / f32(params.n_phi));
}

fn write_cell(t: u32) {
    let i = t % params.n_psi;
    let j = t / params.n_psi;
    let a = j * (params.n_psi + 1u) + i;
    let b = a + 1u;
    let d = a + params.n_psi + 1u;
    let c = d + 1u;
    let o = 6u * t;
    indices[o] = a;
    indices[o + 1u] = d;
    indices[o + 2u] = c;
    indices[o + 3u] = a;
    indices[o + 4u] = c;
    indices[o + 5u] = b;
}

@compute @workgroup_size(64)
fn cs_main(@builtin(global_invocation_id) gid: vec3u,
           @builtin(num_workgroups) groups: vec3u) {
    let t = gid.x + gid.y * (groups.x * 64u);
    if (t < params.vertex_count) {
        write_vertex(t);
    }
    if (t < params.cell_count) {
        write_cell(t);
    }
}
