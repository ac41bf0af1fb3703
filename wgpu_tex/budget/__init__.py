"""The error budget: the cheapest settings a measured time-vs-error table predicts will keep
a render within E levels RMS (``max_error=`` in :func:`wgpu_tex.render`, ``--max-error`` on
the command line).

Owns the table's format and reading, the prediction, the choice and the explanation. The
table is data: ``wgpu_tex/data/error_model.json``, written by ``bench/error_model.py``
(every setting of each technique's knobs rendered on that technique's built-in scene at
several sizes, interior RMS against the float64 ground truth in ``wgpu_tex.truth``, GPU
time of the render pass). Nothing here is fitted by hand.

Knobs (those the techniques expose; MSAA stays the caller's: it changes the outline, not
the interior the RMS is taken over): ``lod_bias`` (all), ``ssaa`` (k x k supersampling:
render at k times the size, box-downsample), ``mesh`` and ``surface`` (mirror: the built-in
sphere's icosphere subdivisions; its normal through the fragment's point or at the eye
ray's hit), ``segment_error_px`` and ``taps`` (torus), ``selective`` (all: selective
shading, ``Scene.selective``: the pixels the frame under-sampled shaded again at k x k,
:mod:`wgpu_tex.graph.reshade`; a row without it has it off). With a budget the quality is
the budget's: a scene's own ``selective`` is replaced by the chosen row's.

Per view (a table with a ``feature``: the torus, whose error depends strongly on the
view): :func:`view_feature` computes the scene's feature on the CPU before rendering
(:func:`wgpu_tex.truth.footprint.torus_detail`, the lit texture detail under the pixels),
and each setting's error at each measured size is the benchmark's fitted line in it plus
its leave-one-out margin (``rms_fit``: a + b f + margin). Without a feature value (or a
table without one) the error is the worst over the fitting views (``rms``).

Prediction at a size between two measured ones: the error linear in log(size), the time
linear in log-log; outside the measured range the error of the nearest size and the time
scaled by the pixel count. A setting qualifies when its predicted error is within E; the
cheapest qualifying one (by predicted time) wins; none qualifying is a
:class:`BadInputError` naming the best achievable error.
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from wgpu_tex.errors import BadInputError

TABLE = Path(__file__).resolve().parents[1] / "data" / "error_model.json"
# Object parameters a row's settings may hold (the others are render options: ssaa, mesh,
# selective)
PARAM_KNOBS = ("lod_bias", "taps", "segment_error_px", "surface")
CANDIDATES_SHOWN = 12    # --explain's candidate table: at most this many front points


@dataclass(frozen=True)
class Choice:
    """The settings chosen for one render, with what the table predicts for them."""

    technique: str
    size: tuple
    max_error: float
    settings: dict          # knob -> value
    error: float            # predicted interior RMS, 0..255 levels
    object_error: float     # predicted RMS over every pixel the object touches
    gpu_ms: float           # predicted GPU time of the render pass(es), table's adapter
    default: dict           # the same prediction for the technique's defaults
    next_cheaper: dict | None   # the most accurate faster setting (it misses E)
    adapter: str
    notes: tuple = ()
    feature: dict | None = None     # the view feature used: name, value, fitted range
    measured: dict | None = None    # verify=: the error measured on the truth (wgpu_tex.budget.verified)
    table: dict | None = field(default=None, repr=False, compare=False)   # None: the shipped one
    # the candidates considered (the predicted front, and every selective-shading row):
    # settings, error, gpu_ms, within (E), chosen
    candidates: tuple = field(default=(), repr=False, compare=False)

    def explain(self) -> str:
        knobs = ", ".join(f"{k}={v}" for k, v in self.settings.items())
        lines = [f"error budget: {self.technique} at {self.size[0]}x{self.size[1]} px, "
                 f"max error {self.max_error:g} levels RMS (interior, against the float64 truth)",
                 f"  chosen: {knobs}",
                 f"  predicted error{' (with the fit margin)' if self.measured else ''}: "
                 f"{self.error:.2f} RMS (object incl. outline "
                 f"{'at the worst fitting view ' if self.feature else ''}{self.object_error:.2f})",
                 f"  predicted cost: {self.gpu_ms:.1f} ms GPU (render pass on {self.adapter})",
                 f"  defaults would be: {self.default['error']:.2f} RMS, {self.default['gpu_ms']:.1f} ms"]
        if self.feature:
            f = self.feature
            lines.insert(2, f"  view feature: {f['name']} = {f['value']:.4f} (fitted on "
                            f"{f['views']} views, {f['lo']:.4f} .. {f['hi']:.4f}): errors "
                            "predicted for this view")
        nc = self.next_cheaper
        if nc and "measured" in nc:
            lines.append(f"  next cheaper on the front: {_knobs(nc['settings'])}: measured "
                         f"{nc['measured']:.2f} RMS (over budget), {nc['gpu_ms']:.1f} ms")
        elif nc:
            lines.append(f"  next cheaper: {_knobs(nc['settings'])}: {nc['error']:.2f} RMS "
                         f"(over budget), {nc['gpu_ms']:.1f} ms")
        if self.candidates:
            lines += _candidate_lines(self.candidates)
        if self.measured:
            lines += _measured_lines(self.measured)
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _measured_lines(m: dict) -> list[str]:
    """--explain's lines for a verified choice: the error measured for it and for every
    setting tried on the way."""
    how = ("the whole interior" if m["exact"] else
           f"{m['pixels']} interior pixels drawn at random, standard error shown")
    if m.get("refined"):
        how += ", after a sampled estimate came within its standard errors of E"
    lines = [f"  measured against the float64 truth ({m['truth_s']:.2f} s CPU; {how}):"]
    for t in m["tried"]:
        se = "" if m["exact"] else f" +- {t['se']:.2f}"
        verdict = "within E" if t["ok"] else "over E"
        lines.append(f"    {_knobs(t['settings'])}: {t['rms']:.2f}{se} RMS, {verdict}"
                     f"{' (chosen)' if t.get('chosen') else ''}")
    return lines


def _candidate_lines(candidates) -> list[str]:
    """--explain's candidate table: each setting considered, cheapest first, with its
    predicted error and cost and whether it meets E."""
    lines = ["  candidates (the predicted front and the selective-shading settings, cheapest "
             "first):"]
    for c in candidates:
        verdict = "within E" if c["within"] else "over E"
        lines.append(f"    {_knobs(c['settings'])}: {c['error']:.2f} RMS, {c['gpu_ms']:.1f} ms, "
                     f"{verdict}{' (chosen)' if c.get('chosen') else ''}")
    return lines


def candidates(preds: list[dict], pick: dict, e: float) -> tuple:
    """The candidates --explain lists: the predictions (cheapest first) on the front by
    predicted error (each more accurate than every cheaper one; at most
    ``CANDIDATES_SHOWN``), the chosen one and every row with selective shading on."""
    shown, best = [], float("inf")
    for p in preds:
        front = p["error"] < best and len(shown) < CANDIDATES_SHOWN
        if front or p is pick or selective_of(p["settings"]):
            shown.append({"settings": dict(p["settings"]), "error": p["error"],
                          "gpu_ms": p["gpu_ms"], "within": p["error"] <= e,
                          "chosen": p is pick})
        best = min(best, p["error"])
    return tuple(shown)


def _knobs(settings: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in settings.items())


@lru_cache(maxsize=4)
def load_table(path: str | None = None) -> dict:
    """The shipped table (or the one at ``path``); BadInputError naming the file when it is
    missing or malformed."""
    p = Path(path) if path else TABLE
    try:
        data = json.loads(p.read_text())
        data["tables"], data["sizes"]   # noqa: B018 (the keys must be there)
    except FileNotFoundError:
        raise BadInputError("no error model: run bench/error_model.py to measure one", p) from None
    except (ValueError, KeyError, TypeError) as exc:
        raise BadInputError(f"error model is malformed ({exc})", p) from None
    return data


def _interp_error(sizes, errs, s: float) -> float:
    x = np.log(np.asarray(sizes, float))
    return float(np.interp(math.log(s), x, np.asarray(errs, float)))


def _interp_time(sizes, times, s: float) -> float:
    x = np.log(np.asarray(sizes, float))
    y = np.log(np.asarray(times, float))
    ls = math.log(s)
    if ls < x[0]:
        return float(math.exp(y[0] + 2 * (ls - x[0])))
    if ls > x[-1]:
        return float(math.exp(y[-1] + 2 * (ls - x[-1])))
    return float(math.exp(np.interp(ls, x, y)))


def view_feature(scene, spec: dict) -> float:
    """The view feature the table entry ``spec`` names (its ``name``, ``size``, ``grid``),
    computed from ``scene`` (its first object) on the CPU."""
    from wgpu_tex.truth import footprint
    features = {"torus_detail": footprint.torus_detail}
    if spec.get("name") not in features:
        raise BadInputError(f"the error model names an unknown view feature {spec.get('name')!r}")
    return features[spec["name"]](scene, size=int(spec["size"]), grid=int(spec["grid"]))


def _row_errors(row: dict, feature: float | None, margin: bool = True) -> list[float]:
    """A row's error at each measured size: per view where it has a fit (its line, plus
    the leave-one-out margin unless ``margin`` is False), else the worst."""
    if feature is None or "rms_fit" not in row:
        return row["rms"]
    return [max(0.0, a + b * feature + (m if margin else 0.0)) for a, b, m in row["rms_fit"]]


def predictions(technique: str, size, table: dict | None = None,
                feature: float | None = None) -> list[dict]:
    """Every setting of ``technique``'s table with its predicted error, object error and
    GPU time at ``size`` (an int or (W, H); the effective size is sqrt(W H)), cheapest
    first; with ``feature`` (the view's :func:`view_feature`) the errors of that view."""
    data = table or load_table()
    if technique not in data["tables"]:
        raise BadInputError(f"the error model has no table for {technique!r} "
                            f"(it has {', '.join(data['tables'])})")
    w, h = (size, size) if isinstance(size, (int, np.integer)) else size
    s = math.sqrt(float(w) * float(h))
    sizes = data["tables"][technique].get("sizes", data["sizes"])
    out = []
    for row in data["tables"][technique]["rows"]:
        out.append({"settings": row["settings"], "default": row.get("default", False),
                    "error": _interp_error(sizes, _row_errors(row, feature), s),
                    "central": _interp_error(sizes, _row_errors(row, feature, False), s),
                    "object_error": _interp_error(sizes, row["object_rms"], s),
                    "gpu_ms": _interp_time(sizes, row["gpu_ms"], s)})
    return sorted(out, key=lambda r: r["gpu_ms"])


def choose(technique: str, size, max_error: float, table: dict | None = None,
           notes: tuple = (), feature: float | None = None) -> Choice:
    """The cheapest setting predicted within ``max_error`` levels RMS (for the view whose
    feature is ``feature``, where the table predicts per view); BadInputError with the
    best achievable error when none is."""
    try:
        e = float(max_error)
    except (TypeError, ValueError):
        raise BadInputError(f"max error must be a number of levels (0..255), got {max_error!r}") from None
    if not (math.isfinite(e) and e > 0):
        raise BadInputError(f"max error must be finite and > 0 levels, got {max_error!r}")
    data = table or load_table()
    preds = predictions(technique, size, data, feature)
    w, h = (size, size) if isinstance(size, (int, np.integer)) else size
    ok = [p for p in preds if p["error"] <= e]
    if not ok:
        best = min(preds, key=lambda p: p["error"])
        raise BadInputError(
            f"max error {e:g} cannot be met for {technique} at {w}x{h} px: the best the error "
            f"model predicts is {best['error']:.2f} levels RMS ({_knobs(best['settings'])}, "
            f"{best['gpu_ms']:.0f} ms GPU)")
    pick = ok[0]
    # the next cheaper point of the front: the most accurate of the faster settings
    cheaper = [p for p in preds if p["gpu_ms"] < pick["gpu_ms"]]
    nxt = min(cheaper, key=lambda p: p["error"]) if cheaper else None
    default = next((p for p in preds if p["default"]), pick)
    spec = data["tables"][technique].get("feature")
    used = None
    if feature is not None and spec:
        used = {"name": spec["name"], "value": float(feature), "views": len(spec["values"]),
                "lo": min(spec["values"]), "hi": max(spec["values"])}
        if not used["lo"] <= feature <= used["hi"]:
            notes = (*notes, f"view feature {feature:.4f} outside the fitted "
                     f"{used['lo']:.4f} .. {used['hi']:.4f}: the prediction is extrapolated")
    return Choice(technique, (int(w), int(h)), e, dict(pick["settings"]), pick["error"],
                  pick["object_error"], pick["gpu_ms"], default, nxt,
                  data.get("meta", {}).get("adapter", "?"), tuple(notes), used,
                  candidates=candidates(preds, pick, e))


def split_settings(settings: dict) -> tuple[dict, int, int | None]:
    """A row's settings as (object parameters, supersampling factor, mesh subdivisions or
    None)."""
    params = {k: v for k, v in settings.items() if k in PARAM_KNOBS}
    return params, int(settings.get("ssaa", 1)), settings.get("mesh")


def selective_of(settings: dict) -> int:
    """A row's selective shading: the k of ``Scene.selective`` (0: off, and a row without
    the knob)."""
    return int(settings.get("selective", 0) or 0)


# What verify= lets a budget render beyond the fitted scenes: the truth of that scene is
# measured, so the table only has to order the candidates (the knobs must still apply:
# a technique whose knobs replace its model, as the mirror's built-in sphere, keeps its
# model fixed). Each technique declares it: Technique.budget_models, .budget_options.
def verified_models() -> tuple:
    from wgpu_tex import techniques
    return tuple(t.name for t in techniques.registry().values() if t.budget_models)


def verified_options(technique: str) -> tuple:
    from wgpu_tex import techniques
    return tuple(techniques.get(technique).budget_options)


def fitted_scene(technique: str, model, texture, options: dict, scene_kw: dict,
                 table: dict | None = None, verify: bool = False) -> list[str]:
    """Refuse (BadInputError) what the table was not measured on (another model, texture or
    shape parameters; with ``verify``, only what the knobs cannot be applied to); return
    notes for scene settings that differ from the fitted ones (the prediction then
    extrapolates, or with ``verify`` only orders the candidates)."""
    data = table or load_table()
    if technique not in data["tables"]:
        raise BadInputError(f"the error model has no table for {technique!r}")
    fitted = data["tables"][technique]
    builtin = fitted.get("model")
    notes = []
    measured = "the error is measured on this scene (verify), the table only orders the candidates"
    if model is not None and not (isinstance(model, str) and model == builtin):
        if not (verify and technique in verified_models()):
            hint = " or add --verify (verify=True)" if technique in verified_models() else ""
            raise BadInputError(f"max error: the error model was measured on {technique}'s built-in "
                                f"scene ({builtin or 'the generated torus'}), not on model {model!r}; "
                                f"render without the budget, measure it (bench/error_model.py){hint}")
        notes.append(f"fitted on {builtin}, rendering another model: {measured}")
    if texture is not None:
        if not verify:
            raise BadInputError(f"max error: the error model was measured with {technique}'s built-in "
                                "texture; no prediction for another one (add --verify, verify=True, "
                                "to measure it on this scene)")
        notes.append(f"fitted with the built-in texture, rendering another: {measured}")
    for k in ("radii", "tiles", "segments", "cuts", "lookup", "evaluate", "surface"):
        if options.get(k) is not None:
            if verify and k in verified_options(technique):
                notes.append(f"fitted at the default {k}, rendering {k}={options[k]!r}: {measured}")
                continue
            raise BadInputError(f"max error: the error model was measured at {technique}'s default "
                                f"{k}; no prediction with {k}={options[k]!r}")
    scene = data.get("meta", {}).get("scene", {})
    for k, v in scene.items():
        if k in scene_kw and scene_kw[k] != v:
            given = "a custom camera" if k == "camera" else f"{k}={scene_kw[k]}"
            notes.append(f"fitted at {k}={v}, rendering with {given}: the prediction is "
                         "extrapolated")
    return notes


def downsample(img: np.ndarray, k: int) -> np.ndarray:
    """A k x k box downsample of a uint8 (H, W, C) image (float mean, rounded once)."""
    if k == 1:
        return img
    h, w = img.shape[0] // k, img.shape[1] // k
    c = img.shape[2]
    small = img[: h * k, : w * k].astype(np.float64).reshape(h, k, w, k, c).mean(axis=(1, 3))
    return np.round(small).astype(np.uint8)


@lru_cache(maxsize=8)
def sphere_model(subdivisions: int):
    """The mirror's built-in sphere at ``subdivisions`` (an icosphere marked as the
    analytic unit sphere it approximates; one shared Mesh per level, so its upload is
    reused)."""
    from wgpu_tex.scene.mesh import Mesh
    from wgpu_tex.scene.procedural import icosphere
    return Mesh(*icosphere(int(subdivisions)), name="sphere", analytic="sphere")


def apply(choice_settings: dict, obj) -> int:
    """Put a row's settings on the scene object ``obj`` (its parameters, and the built-in
    sphere's tessellation); returns the supersampling factor the render must use."""
    from wgpu_tex import techniques
    params, k, mesh = split_settings(choice_settings)
    obj.params.update(params)
    techniques.get(obj.technique).constants_for(obj.params)   # validated
    if mesh is not None:
        obj.mesh = sphere_model(mesh)
    return k


def plan(technique: str, model, texture, options: dict, scene, max_error: float,
         verify: bool = False):
    """The :class:`Choice` for rendering ``scene`` (its one object made from ``model``,
    ``texture`` and ``options``) within ``max_error``: :func:`fitted_scene` says what is
    refused and what is only noted (``verify``: the choice will be measured on the scene,
    :mod:`wgpu_tex.budget.verified`)."""
    from wgpu_tex.scene import Light
    if len(scene.objects) != 1:
        raise BadInputError(f"max error: the error budget renders one object; this scene has "
                            f"{len(scene.objects)} (a model drawn in parts, one per material)")
    kw = {"projection": scene.projection, "fovy": scene.fovy, "zoom": scene.zoom,
          "camera": scene.camera, "light": "default" if scene.light == Light() else "custom"}
    data, notes = load_table(), []
    if technique not in data["tables"]:
        data = with_supersampling_table(data, technique, verify)
        notes.append(f"no measured table for {technique}: supersampling 1x1, 2x2, 3x3 tried "
                     "in order of cost, each measured on the truth of this scene")
    notes += fitted_scene(technique, model, texture, options, kw, data, verify=verify)
    if getattr(scene, "selective", 0):
        notes.append("the budget chooses the quality (selective shading is one of its "
                     "knobs): the scene's own quality is replaced by the chosen setting's")
    if scene.msaa != 4:
        notes.append(f"fitted at MSAA 4, rendering at MSAA {scene.msaa}: the interior errors "
                     "are the same, the times are MSAA 4's")
    spec = data["tables"][technique].get("feature")
    feature = view_feature(scene, spec) if spec else None
    choice = choose(technique, scene.size, max_error, data, notes=tuple(notes), feature=feature)
    return choice if data is load_table() else dataclasses.replace(choice, table=data)


SUPERSAMPLING = (1, 2, 3)


def with_supersampling_table(data: dict, technique: str, verify: bool) -> dict:
    """``data`` with a table for a technique that has none measured: its defaults at k x k
    supersampling, ordered by cost (k^2) with no predicted error -- only ``verify``, which
    measures each candidate on the truth of the scene, can choose among them."""
    from wgpu_tex import techniques
    tech = techniques.get(technique)
    if not verify:
        raise BadInputError(f"max error: the error model has no table for {technique!r}; add "
                            "--verify (verify=True) to measure the settings on the truth of "
                            "this scene")
    if tech.truth_shade is None:
        raise BadInputError(f"max error: {technique} has no ground truth (truth_shade) to "
                            "measure its error against")
    n = len(data["sizes"])
    # the errors only order the candidates (each k more accurate than the one before)
    rows = [{"settings": {"ssaa": k}, "default": k == 1, "rms": [1e-3 / k] * n,
             "object_rms": [0.0] * n, "gpu_ms": [float(k * k)] * n} for k in SUPERSAMPLING]
    return {**data, "tables": {**data["tables"], technique: {"rows": rows, "model": None}}}


def render(renderer, scene, choice: Choice | dict) -> np.ndarray:
    """Render ``scene`` (one object: the budget's) at ``choice``'s settings (or a row's
    settings dict): the object's parameters and model set, supersampled and
    box-downsampled, or selectively shaded, when they say so; returns the uint8 colour
    image at the scene's size."""
    settings = choice.settings if isinstance(choice, Choice) else choice
    k = apply(settings, scene.objects[0])
    w, h = scene.size
    quality = getattr(scene, "selective", 0)
    scene.size = (w * k, h * k)
    scene.selective = selective_of(settings)
    try:
        return downsample(renderer.render(scene), k)
    finally:
        scene.size = (w, h)
        scene.selective = quality
