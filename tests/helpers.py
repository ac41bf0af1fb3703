"""Small test helpers: simple meshes and a numpy trilinear sampler with WebGPU's texel
conventions (texel centres at (i + 0.5) / n)."""
import numpy as np

from wgpu_tex.scene.mesh import Mesh


def cube_mesh(h=1.0, center=(0.0, 0.0, 0.0)) -> Mesh:
    c = np.array(center, dtype=np.float64)
    v = np.array([[x, y, z] for z in (-h, h) for y in (-h, h) for x in (-h, h)], float) + c
    # vertex index = x + 2y + 4z (bits); faces wound counter-clockwise seen from outside
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    tris = []
    for a, b, cc, d in quads:
        tris += [(a, b, cc), (a, cc, d)]
    return Mesh(v, np.array(tris), name="cube")


def sample_clamp_linear(vol: np.ndarray, tc: np.ndarray) -> np.ndarray:
    """Trilinear sample of a (Z, Y, X, C) volume at tc (..., 3) = (u, v, w), clamp-to-edge."""
    vol = vol.astype(np.float64)
    Z, Y, X = vol.shape[:3]
    n = np.array([X, Y, Z], float)
    t = tc * n - 0.5
    i0 = np.floor(t).astype(int)
    f = t - i0
    out = 0.0
    for dz in (0, 1):
        for dy in (0, 1):
            for dx in (0, 1):
                ix = np.clip(i0[..., 0] + dx, 0, X - 1)
                iy = np.clip(i0[..., 1] + dy, 0, Y - 1)
                iz = np.clip(i0[..., 2] + dz, 0, Z - 1)
                w = ((f[..., 0] if dx else 1 - f[..., 0]) * (f[..., 1] if dy else 1 - f[..., 1])
                     * (f[..., 2] if dz else 1 - f[..., 2]))
                out = out + w[..., None] * vol[iz, iy, ix]
    return out
