"""The Phong model of ``wgsl/common.wgsl`` in float64: what the lit techniques' ground
truth modulates its texture samples with."""
from __future__ import annotations

import numpy as np


def phong(base, n, p, cam, light) -> np.ndarray:
    """``phong()`` of common.wgsl: two-sided Phong of a directional light modulating base."""
    if not light.enabled:
        return base
    if cam.projection == "perspective":
        v = cam.eye - p
        v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)
    else:
        v = np.broadcast_to(cam.view()[2, :3], p.shape)   # -view_dir (view_dir = -V[2])
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
    n = np.where(np.einsum("...i,...i", n, v)[..., None] < 0, -n, n)
    lvec = light.unit_direction()
    ndl = n @ lvec
    r = -lvec + 2.0 * ndl[..., None] * n                       # reflect(-l, n)
    spec = np.where(ndl > 0, np.maximum(np.einsum("...i,...i", r, v), 0.0) ** light.shininess, 0.0)
    return (base * (light.rgb("ambient") + light.rgb("diffuse") * np.maximum(ndl, 0.0)[..., None])
            + light.rgb("specular") * spec[..., None])
