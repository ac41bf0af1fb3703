"""A view feature for the error budget: how much lit texture detail a torus view puts
under its pixels, computed on the CPU from the scene before anything is rendered
(:mod:`wgpu_tex.budget` makes the torus's error prediction per view with it).

Owns :func:`torus_detail`. The scene's first object (a torus) is ray cast at a coarse
grid of pixel centres with the ground truth's camera and shape
(:mod:`wgpu_tex.truth.reference`). At each hit the pixel's footprint follows from ray
differentials (the neighbouring pixel's ray, met on the hit's tangent plane) and goes to
texture space through the parametrisation's exact derivatives (dP/dpsi of length r,
dP/dphi of length R + r cos psi, orthogonal). The texture is sampled at ``k`` x ``k``
points of that (linearised) footprint at level 0, and the feature is

    sqrt( mean over hits of  light^2 * var / max(|n . v|, COS_FLOOR) )

with ``var`` the variance of those samples (summed over RGB, 0..1 units), ``light`` the
Phong ambient + diffuse factor of the scene's light (it scales the texture's contrast on
screen) and ``|n . v|`` the foreshortening (grazing pixels have long footprints, which a
few filter taps reproduce worst). It is taken at an effective size of ``size`` pixels
(the aspect kept), whatever the render's size: a descriptor of the view, against which
``bench/error_model.py`` fits each setting's error at each measured size. The weights
were chosen by leave-one-out fits over 26 views (bench/TIME_VS_ERROR.md).
"""
from __future__ import annotations

import math

import numpy as np

from wgpu_tex.techniques import default_texture
from wgpu_tex.techniques import torus as torus_technique
from wgpu_tex.truth import reference
from wgpu_tex.truth.sampling import sample_texture

COS_FLOOR = 0.2


def _tangent_step(cam, ndc, step, rot, t, d, n):
    """Object-space move of the hit when the pixel moves by ``step`` (NDC): the
    neighbouring ray met on the tangent plane (normal ``n``) of the hit at distance ``t``."""
    o, _ = cam.ray(*ndc)
    o2, d2 = cam.ray(ndc[0] + step[0], ndc[1] + step[1])
    w = (o2 - o) @ rot + t[:, None] * (d2 @ rot - d)
    return w - (np.sum(w * n, -1) / np.sum(d * n, -1))[:, None] * d


def torus_detail(scene, size: int = 128, grid: int = 48, k: int = 4) -> float:
    """The lit texture detail under the pixels of ``scene``'s torus (see the module);
    0.0 when the torus covers none of the grid's pixel centres."""
    obj = scene.objects[0]
    R, r = torus_technique.radii(obj.params)
    U, V = torus_technique.tiles(obj.params)
    tex = obj.texture or default_texture(torus_technique.TECHNIQUE.texture.default)
    shape = reference.Torus(R, r)
    cam = reference.camera_for(scene, shape, obj.technique, obj.offset)
    w, h = scene.size
    s = size / math.sqrt(w * h)
    px = (2.0 / (w * s), 2.0 / (h * s))          # one pixel at the effective size, in NDC
    x = (np.arange(grid) + 0.5) / grid * 2.0 - 1.0
    X, Y = np.meshgrid(x, -x)
    hits = reference.trace(shape, cam, X, Y, obj.rotation, obj.offset)
    hit = hits.hit
    if not hit.any():
        return 0.0
    rot = reference.rotation_matrix(*obj.rotation)
    p, n, t = hits.p_obj[hit], hits.n_obj[hit], hits.t[hit]
    d = hits.direction[hit] @ rot
    psi, phi = shape.angles(p)
    rho = R + r * np.cos(psi)
    dpsi = np.stack([-np.sin(psi) * np.cos(phi), -np.sin(psi) * np.sin(phi), np.cos(psi)], -1)
    dphi = np.stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)], -1)
    uv = np.stack([U * psi, V * phi], -1) / (2 * math.pi)
    ndc = (X[hit], Y[hit])
    jac = []
    for step in ((px[0], 0.0), (0.0, px[1])):
        dp = _tangent_step(cam, ndc, step, rot, t, d, n)
        jac.append(np.stack([U * np.sum(dp * dpsi, -1) / r,
                             V * np.sum(dp * dphi, -1) / rho], -1) / (2 * math.pi))
    offs = (np.arange(k) + 0.5) / k - 0.5
    samples = np.stack([sample_texture(tex, uv + a * jac[0] + b * jac[1])
                        for a in offs for b in offs])
    var = samples.var(axis=0).sum(-1)
    nw, view = hits.n[hit], -hits.direction[hit]
    cos = np.abs(np.sum(nw * view, -1))
    nw = np.where((np.sum(nw * view, -1) < 0)[:, None], -nw, nw)     # two-sided, as phong()
    light = scene.light
    lit = (light.rgb("ambient").mean() + light.rgb("diffuse").mean()
           * np.maximum(nw @ light.unit_direction(), 0.0)) if light.enabled else np.ones_like(cos)
    return float(np.sqrt(np.mean(lit ** 2 * var / np.maximum(cos, COS_FLOOR))))
