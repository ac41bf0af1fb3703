"""The ground truth at a random sample of pixels, and an image's error estimated from it
(the error budget's check, ``verify=`` in :func:`wgpu_tex.budget.verify`).

Owns :func:`pixel_truth` and :class:`TruthSample`. A full 4x4 reference costs about 0.7 s
at 128 px and grows with the pixel count; the RMS over the interior (what
:func:`wgpu_tex.truth.metrics.compare` bounds) can instead be estimated from a few
hundred interior pixels, at a cost that does not grow with the image.

The sample is exact where it is taken: each drawn pixel's colour is
:func:`~wgpu_tex.truth.reference.render_reference`'s (the same sub-sample rays, shaded the
same way, summed in the same order), and it counts as interior exactly when
``compare`` would count it (every sub-sample of every pixel within ``band`` of it hits;
off-image neighbours count as covered). Pixels are drawn with replacement, with given
probabilities (uniform by default; :mod:`wgpu_tex.budget.verified` weights them towards where
the error is likely to be); those whose centre ray misses are dropped before the
(9 x 16 ray) interior test, since they cannot be interior. The mean squared error over
the interior is the ratio estimator sum(d / p) / sum(1 / p) over the interior draws
(unbiased up to O(1/n) whatever the weights), its standard error by linearisation,
carried to the RMS by the delta method.

Measured on the torus (llvmpipe's host, 2 cores): the whole 4x4 reference takes 0.37 s at
128 px and 1.3 s at 256 (so images up to 256 x 256 get the whole one, exact), a 4000-pixel
sample about 1.5 s at 384-512 px (the whole one: 3-5 s). At 384 px, 12 seeds, three
settings (full RMS 1.11 / 1.96 / 1.20): uniform draws scatter by 0.08 / 0.12 / 0.08
levels, draws weighted by :func:`wgpu_tex.budget.verified.proxy_weights` by 0.035 / 0.076 /
0.023, and the standard errors they report are 0.035 / 0.055 / 0.016.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wgpu_tex.truth import reference

FULL_BELOW = 256 * 256      # images of at most this many pixels get the whole reference


@dataclass(frozen=True)
class TruthSample:
    """The truth at interior pixels ``xs``, ``ys``: ``rgb`` (N, 3) in [0, 1]. ``exact``:
    they are the whole interior. Otherwise they are the interior ones of ``drawn`` draws
    (with replacement) and ``inv_p`` (N,) is 1 / the probability each was drawn with."""

    xs: np.ndarray
    ys: np.ndarray
    rgb: np.ndarray
    exact: bool
    drawn: int
    inv_p: np.ndarray | None = None

    def error(self, image: np.ndarray) -> tuple[float, float]:
        """(RMS, its standard error) in 0..255 levels of the uint8 ``image`` (H, W, 3|4)
        over the interior, estimated from this sample (the ratio estimator of the mean
        squared error, its standard error by linearisation and the delta method)."""
        if len(self.xs) == 0:
            return 0.0, 0.0
        got = np.asarray(image)[self.ys, self.xs, :3].astype(np.float64)
        sq = np.mean((got - self.rgb * 255.0) ** 2, axis=1)      # per pixel, over RGB
        if self.exact:
            return math.sqrt(float(sq.mean())), 0.0
        w, n = self.inv_p, self.drawn
        mse = float(np.sum(w * sq) / np.sum(w))
        z2 = float(np.sum((w * (sq - mse)) ** 2))          # the draws outside add zeros
        var = n * z2 / ((n - 1) * float(np.sum(w)) ** 2) if n > 1 else 0.0
        rms = math.sqrt(mse)
        return rms, (math.sqrt(var) / (2.0 * rms) if rms > 0 else 0.0)


def _covered(scene, obj, shape, cam, xs, ys, k: int) -> np.ndarray:
    """Whether every one of the k x k sub-samples of pixels (xs, ys) hits the shape."""
    w, h = scene.size
    full = np.ones(len(xs), bool)
    for b in range(k):
        for a in range(k):
            ndc = reference.subpixel_ndc(w, h, a, b, k, xs, ys)
            full &= reference.trace(shape, cam, *ndc, obj.rotation, obj.offset).hit
    return full


def _interior(scene, obj, shape, cam, xs, ys, k: int, band: int) -> np.ndarray:
    """``metrics.erode(coverage >= 1, band)`` at pixels (xs, ys), from the neighbourhood's
    sub-samples (each distinct neighbour traced once)."""
    w, h = scene.size
    offs = np.arange(-band, band + 1)
    nx = (xs[:, None, None] + offs[None, None, :]).repeat(len(offs), 1)
    ny = (ys[:, None, None] + offs[None, :, None]).repeat(len(offs), 2)
    inside = (nx >= 0) & (nx < w) & (ny >= 0) & (ny < h)
    flat = np.where(inside, ny * w + nx, -1).reshape(len(xs), -1)
    uniq, inv = np.unique(flat[flat >= 0], return_inverse=True)
    ok = _covered(scene, obj, shape, cam, uniq % w, uniq // w, k)
    full = np.ones(flat.shape, bool)
    full[flat >= 0] = ok[inv]
    return full.all(axis=1)


def _whole(scene, samples, band, shape, texture) -> TruthSample:
    """Every interior pixel of the full reference."""
    from wgpu_tex.truth.metrics import erode
    ref = reference.render_reference(scene, shape, samples=samples, texture=texture)
    ys, xs = np.nonzero(erode(ref.coverage >= 1.0, band))
    return TruthSample(xs, ys, ref.rgb[ys, xs], True, len(xs))


def pixel_truth(scene, pixels: int = 4000, samples: int = 4, band: int = 1, seed: int = 0,
                shape=None, texture=None, full_below: int | None = None,
                weights: np.ndarray | None = None) -> TruthSample:
    """The truth (``samples`` x ``samples`` rays per pixel) at about ``pixels`` interior
    pixels of ``scene`` drawn at random (``seed``), with probability proportional to
    ``weights`` (H, W; None: uniform); see the module for how the sample is drawn and
    the error estimated. An image of at most ``full_below`` pixels gets the whole
    reference instead (every interior pixel: the exact RMS), which is cheaper there than
    the sample's interior tests."""
    w, h = scene.size
    if w * h <= (FULL_BELOW if full_below is None else full_below):
        return _whole(scene, samples, band, shape, texture)
    obj, shape, tex, cam = reference.resolve(scene, shape, texture)
    k = int(samples)
    p = np.full(w * h, 1.0 / (w * h)) if weights is None else np.asarray(weights, np.float64).ravel()
    p = p / p.sum()
    rng = np.random.default_rng(seed)
    tested = np.zeros(w * h, bool)           # pixels whose interior test has run
    inside = np.zeros(w * h, bool)           # ... and its answer
    draws: list[np.ndarray] = []
    found = drawn = 0
    batch = 2 * int(pixels)
    while found < pixels and drawn < 50 * pixels:
        idx = rng.choice(w * h, size=batch, p=p)
        new = np.unique(idx[~tested[idx]])
        xs, ys = new % w, new // w
        centre = reference.trace(shape, cam, *reference.subpixel_ndc(w, h, 0, 0, 1, xs, ys),
                                 obj.rotation, obj.offset).hit
        inside[new[centre]] = _interior(scene, obj, shape, cam, xs[centre], ys[centre], k, band)
        tested[new] = True
        hit = inside[idx]
        draws.append(idx[hit])
        found += int(hit.sum())
        drawn += batch
        # the interior's share of the draws so far sizes the next batch
        batch = max(256, int((pixels - found) * drawn / max(found, 1) * 1.1))
    idx = np.concatenate(draws)
    uniq, inv = np.unique(idx, return_inverse=True)
    xs, ys = uniq % w, uniq // w
    acc = np.zeros((len(uniq), 3))
    for b in range(k):
        for a in range(k):
            ndc = reference.subpixel_ndc(w, h, a, b, k, xs, ys)
            acc += reference.shade_samples(scene, obj, shape, tex, cam, ndc)[0]
    return TruthSample(xs[inv], ys[inv], (acc / (k * k))[inv], False, drawn, 1.0 / p[idx])
