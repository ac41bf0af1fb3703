"""The error budget checked against the ground truth (``verify=True`` with ``max_error=``
in :func:`wgpu_tex.render`, ``--max-error E --verify`` on the command line).

Owns :func:`render_verified`. The table of :mod:`wgpu_tex.budget` predicts each setting's
error for a view with a margin wide enough for every fitting view, so its choice is
often more accurate (and costlier) than the budget needs. Here the prediction only
orders the candidates: the settings on the predicted front (cheapest first, each more
accurate than every cheaper one, by the fitted line without the margin), starting at the
first one predicted within E. Each candidate is rendered and its interior RMS measured
against the float64 truth of this very scene (:func:`wgpu_tex.truth.sampled.pixel_truth`:
the whole reference up to 256 x 256 px, a random sample of interior pixels above). A
candidate passes when its measured RMS plus ``z`` standard errors is within E (the
whole reference: no standard error). A sampled estimate within ``z`` standard errors of
E decides nothing, so the first such one replaces the sample with the whole reference
(exact; 1.3-2.5x the sample's cost, measured at 384 px) and the walk starts again on it.
From the start the walk goes down the front while the cheaper setting passes, or up
until one passes; the image returned is the chosen setting's own render. When no
setting on the front passes, the budget is refused with the best error measured.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from wgpu_tex import budget
from wgpu_tex.errors import BadInputError

Z = 2.0     # standard errors added to a sampled estimate before it is compared with E


def front(preds: list[dict]) -> list[dict]:
    """The predictions (cheapest first) that are more accurate, by their central
    prediction, than every cheaper one."""
    out, best = [], float("inf")
    for p in preds:
        if p["central"] < best:
            out.append(p)
            best = p["central"]
    return out


def render_budget(renderer, scene, choice: budget.Choice, verify: bool, on_measured=None
                  ) -> tuple[np.ndarray, budget.Choice]:
    """The budget's image of ``scene`` and the choice it was rendered at: ``choice`` as
    predicted, or with ``verify`` the one :func:`render_verified` measures
    (``on_measured``: called with each candidate's measurement, for progress)."""
    if verify:
        return render_verified(renderer, scene, choice, on_measured=on_measured)
    return budget.render(renderer, scene, choice), choice


def proxy_weights(candidate: np.ndarray, best: np.ndarray) -> np.ndarray:
    """Sampling weights (H, W) for the truth: half uniform, half proportional to the squared
    difference between a candidate's render and the most accurate setting's, which is
    large where the candidate's error is (importance sampling: the estimate stays
    unbiased whatever the weights, its variance falls the better they follow the error)."""
    q = np.mean((candidate[..., :3].astype(np.float64) - best[..., :3]) ** 2, axis=-1)
    uniform = np.full(q.shape, 1.0 / q.size)
    total = q.sum()
    return uniform if total <= 0 else 0.5 * uniform + 0.5 * q / total


class _Undecided(Exception):
    """A sampled estimate too close to E to decide at ``z`` standard errors."""


def _walk(preds: list[dict], i: int, image, truth, e: float, z: float, on_measured=None
          ) -> tuple[int, dict[int, dict]]:
    """The walk along the front from ``i``: the index of the cheapest point measured within
    ``e`` (``len(preds)`` when none is) and what was measured on the way, by index.
    Raises _Undecided where a sampled estimate is within ``z`` standard errors of ``e``.
    ``on_measured(entry)``: called after each measurement (progress; ``entry`` has the
    settings, rms, se and ok)."""
    tried: dict[int, dict] = {}

    def passes(j: int) -> bool:
        if j not in tried:
            rms, se = truth.error(image(j))
            if not truth.exact and abs(rms - e) <= z * se:
                raise _Undecided
            tried[j] = {"settings": dict(preds[j]["settings"]), "rms": rms, "se": se,
                        "ok": rms + z * se <= e}
            if on_measured is not None:
                on_measured(dict(tried[j], exact=truth.exact))
        return tried[j]["ok"]

    if passes(i):
        while i > 0 and passes(i - 1):
            i -= 1
    else:
        while i + 1 < len(preds) and not passes(i + 1):
            i += 1
        i += 1
    return i, tried


def render_verified(renderer, scene, choice: budget.Choice, *, pixels: int = 4000,
                    z: float = Z, seed: int = 0, table: dict | None = None,
                    on_measured=None) -> tuple[np.ndarray, budget.Choice]:
    """Render ``scene`` (the budget's one object) at the cheapest setting of the predicted
    front whose error, measured against the truth, is within ``choice.max_error``; returns
    the image and ``choice`` updated to that setting with what was measured (``measured``:
    the tried settings, their RMS and standard errors). ``on_measured``: called with
    each candidate's measurement as it is made (progress)."""
    from wgpu_tex.truth.sampled import FULL_BELOW, pixel_truth
    e = choice.max_error
    feature = choice.feature["value"] if choice.feature else None
    preds = front(budget.predictions(choice.technique, choice.size, table or choice.table,
                                     feature))
    i = next((j for j, p in enumerate(preds) if p["central"] <= e), len(preds) - 1)
    images: dict[int, np.ndarray] = {}

    def image(j: int) -> np.ndarray:
        if j not in images:
            images[j] = budget.render(renderer, scene, preds[j]["settings"])
        return images[j]

    t0 = time.perf_counter()
    w, h = scene.size
    weights = None
    if w * h > FULL_BELOW:
        weights = proxy_weights(image(i), image(len(preds) - 1))
    t1 = time.perf_counter()
    truth = pixel_truth(scene, pixels=pixels, seed=seed, weights=weights)
    refined = False
    while True:
        try:
            i, tried = _walk(preds, i, image, truth, e, z, on_measured)
            break
        except _Undecided:
            truth, refined = pixel_truth(scene, full_below=w * h), True
    truth_s = time.perf_counter() - t1
    if i >= len(preds):
        best = min(tried.values(), key=lambda t: t["rms"])
        raise BadInputError(
            f"max error {e:g} cannot be met for {choice.technique} at {w}x{h} px: the "
            f"best error measured on this scene is {best['rms']:.2f} levels RMS "
            f"({budget._knobs(best['settings'])})")
    pick = preds[i]
    tried[i]["chosen"] = True
    # the front point below the chosen one was tried and failed (or there is none)
    below = tried.get(i - 1)
    nxt = below and {"settings": below["settings"], "error": preds[i - 1]["error"],
                     "gpu_ms": preds[i - 1]["gpu_ms"], "measured": below["rms"]}
    measured = {"error": tried[i]["rms"], "se": tried[i]["se"], "exact": truth.exact,
                "refined": refined, "pixels": len(truth.xs), "truth_s": truth_s,
                "check_s": time.perf_counter() - t0,
                "renders": len(images), "tried": [tried[j] for j in sorted(tried)]}
    shown = tuple({**c, "chosen": c["settings"] == pick["settings"]} for c in choice.candidates)
    return images[i], dataclasses.replace(
        choice, settings=dict(pick["settings"]), error=pick["error"],
        object_error=pick["object_error"], gpu_ms=pick["gpu_ms"],
        next_cheaper=nxt, measured=measured, candidates=shown)
