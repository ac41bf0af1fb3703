"""Measure the error model the budget mode uses (``wgpu_tex/data/error_model.json``) and
validate it on scenes it was not fitted on.

Fit: each technique's built-in scene (carve: the knot, mirror: the sphere, torus: the
generated torus, uv: the crate with its own texture), perspective fovy 40, at every setting of its knobs (``GRID``) and at
``SIZES``; per setting the interior RMS and the object RMS (0..255, against the float64
truth of ``wgpu_tex.truth.reference``, 4x4 supersampled) and the GPU time of the render
pass (medians over interleaved rounds, :func:`time_vs_error.time_rounds`). The error
stored is the largest over the fitting rotations ``FIT_ROTATIONS``, so the prediction
holds for views between them. A technique with a view feature (``VIEW_FEATURE``: the
torus, whose error depends strongly on the view) is measured at more views
(``FIT_VIEWS``) and each setting's error at each size is fitted as a line in the feature
(:func:`feature_fit`: least squares, plus the largest leave-one-out residual as a
margin), so the budget predicts per view; the worst error stays in the table too.

Validate (``--validate``): held-back rotations (``HELD_BACK``, and ``HELD_BACK_EXTRA``
for a per-view technique) at 128 px and at an
unfitted size (192 px); for each budget E in ``BUDGETS`` the setting ``budget.choose``
picks and the next cheaper one in the table, both rendered and measured against their
own truth. Writes ``bench/error_model_validation.json`` and prints a markdown table.

    PYTHONPATH=. .venv/bin/python bench/error_model.py            # fit (the torus alone: ~12 min at load 4)
    PYTHONPATH=. .venv/bin/python bench/error_model.py --validate # validate (~1 min)
    PYTHONPATH=. .venv/bin/python bench/error_model.py --simulate # margin rules, no rendering (~5 s)
    PYTHONPATH=. .venv/bin/python bench/error_model.py --validate --verify   # the verified budget
    PYTHONPATH=. .venv/bin/python bench/error_model.py --selective  # add the selective rows (~10 min)
    PYTHONPATH=. .venv/bin/python bench/error_model.py --validate --budgets 0.5,0.75  # add budgets
    PYTHONPATH=. .venv/bin/python bench/error_model.py --validate --meshes  # verified, on meshes

Selective shading (``--selective``, :func:`fit_selective`): each technique's defaults with
``selective`` = k (``SELECTIVE``) as extra rows, their errors measured as the grid's, their
time the default's modelled GPU time plus the wall-clock time the reshade passes added
(timed interleaved with the default; those passes carry no GPU timestamps); the grid's
rows are left as fitted. ``--validate --meshes``: the verified budget on meshes the table
was not fitted on (``MESH_CASES``), every candidate measured on the whole truth.

Validate the verified budget (``--validate --verify``, :mod:`wgpu_tex.budget.verified`): the
held-back views at ``VERIFY_SIZES`` (above 256 px the check samples pixels), each choice
and the front point below it measured on the whole 4x4 truth; also the check's time and
the GPU time predicted for the verified choice against the prediction-only choice's.

Simulate (``--simulate``): each torus fitting view left out in turn, the per-view fits
made again from the others under several margin rules (``MARGIN_RULES``), and the choice
for the left-out view checked against its stored errors: the trade between choices within
E and next cheaper points that miss it, with no rendering.
"""
from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
for p in (str(REPO), str(REPO / "bench")):
    if p not in sys.path:
        sys.path.insert(0, p)

from time_vs_error import object_rms, time_rounds        # noqa: E402
from wgpu_tex import budget, make_object, make_scene      # noqa: E402
from wgpu_tex.truth.metrics import compare                # noqa: E402
from wgpu_tex.truth.reference import render_reference     # noqa: E402

SIZES = (128, 256, 512)
# the torus also at half octaves: its brick's mip level is fractional there (trilinear
# blends two levels), and its error is not linear in log(size) between octaves
TECH_SIZES = {"torus": (128, 181, 256, 362, 512)}
FIT_ROTATIONS = ((30.0, 40.0, 10.0), (-35.0, 70.0, 20.0))
HELD_BACK = ((-20.0, 110.0, 35.0), (75.0, -30.0, 50.0))
# Per-view prediction (wgpu_tex.truth.footprint): the feature and the views it is fitted on
VIEW_FEATURE = {"torus": {"name": "torus_detail", "size": 128, "grid": 48}}
FIT_VIEWS = {"torus": FIT_ROTATIONS + (
    (0.0, 0.0, 0.0), (90.0, 0.0, 0.0), (60.0, 20.0, 0.0), (45.0, 45.0, 45.0),
    (-60.0, 10.0, 80.0), (10.0, 80.0, 0.0), (20.0, -50.0, 30.0), (80.0, 60.0, -20.0),
    (-45.0, -30.0, 10.0), (15.0, 15.0, 100.0), (-35.0, 70.0, 50.0), (-35.0, 70.0, 110.0),
    (-70.0, -50.0, 20.0), (40.0, -80.0, 60.0))}
# (the last two were added after the margin rule of feature_fit was settled: they were
# seen by nothing before the validation that bench/TIME_VS_ERROR.md reports)
HELD_BACK_EXTRA = {"torus": ((55.0, -65.0, 140.0), (-80.0, 25.0, -60.0),
                             (25.0, 160.0, -15.0), (-50.0, -100.0, 70.0))}
BUDGETS = (1.0, 1.5, 2.0, 3.0, 5.0)
MODELS = {"carve": "builtin:knot", "mirror": "builtin:sphere", "torus": None,
          "uv": "builtin:crate"}
# The knobs each technique exposes, and the values measured (the defaults are in each)
GRID = {
    "carve": {"lod_bias": (0.0, -0.5, -0.75, -1.0), "ssaa": (1, 2)},
    "mirror": {"mesh": (3, 4, 5), "surface": ("sphere", "sphere_hit"), "lod_bias": (0.0, -0.25, -0.5),
               "ssaa": (1, 2)},
    "torus": {"segment_error_px": (0.5, 0.25, 0.1), "taps": (0, 1, 2), "lod_bias": (-0.5, -1.0),
              "ssaa": (1, 2)},
    "uv": {"lod_bias": (0.0, -0.5, -1.0, -1.5), "ssaa": (1, 2)},
}
# Selective shading (the ``selective`` knob, Scene.selective): the techniques' defaults with
# the marked pixels shaded again at k x k, for these k; rows added to each table
# (:func:`fit_selective`) beside the grid's, whose fitted entries they leave as they are
SELECTIVE = (2, 4)
DEFAULTS = {"carve": {"lod_bias": -0.75, "ssaa": 1},
            "mirror": {"mesh": 4, "surface": "sphere", "lod_bias": -0.25, "ssaa": 1},
            "torus": {"segment_error_px": 0.25, "taps": 2, "lod_bias": -1.0, "ssaa": 1},
            "uv": {"lod_bias": -1.0, "ssaa": 1}}


def settings_grid(tech: str) -> list[dict]:
    knobs = GRID[tech]
    return [dict(zip(knobs, vals)) for vals in itertools.product(*knobs.values())]


def scene_for(tech: str, settings: dict, size: int, rotate):
    """The built-in scene of ``tech`` at ``settings`` (through budget.apply, as rendering
    with a budget does): (scene at the supersampled size, factor)."""
    obj = make_object(tech, _model(tech), rotate=rotate)
    k = budget.apply(settings, obj)
    scene = make_scene([obj], size=size * k)
    scene.selective = budget.selective_of(settings)
    return scene, k


_MESHES: dict = {}


def _model(tech: str):
    """The built-in model, made once (its upload is then reused across settings)."""
    if MODELS[tech] is None:
        return None
    if tech not in _MESHES:
        from wgpu_tex.api import builtin_mesh
        _MESHES[tech] = builtin_mesh(MODELS[tech].split(":", 1)[1])
    return _MESHES[tech]


class References:
    """Truth images by (technique, size, rotation): the settings do not change them."""

    def __init__(self, samples: int):
        self.samples, self.cache, self.seconds = samples, {}, 0.0

    def get(self, tech: str, size: int, rotate):
        key = (tech, size, tuple(rotate))
        if key not in self.cache:
            t0 = time.perf_counter()
            scene = make_scene([make_object(tech, _model(tech), rotate=rotate)], size=size)
            self.cache[key] = render_reference(scene, None, samples=self.samples)
            self.seconds += time.perf_counter() - t0
        return self.cache[key]


def errors(renderer, refs: References, tech: str, settings: dict, size: int, rotate):
    scene, k = scene_for(tech, settings, size, rotate)
    renderer.render(scene)
    img = budget.downsample(renderer.render(scene), k)
    ref = refs.get(tech, size, rotate)
    return compare(img, ref.rgb, ref.coverage)["rms"], object_rms(img, ref), scene


def view_features(tech: str) -> list[float] | None:
    """The view feature of each of ``tech``'s fitting views (None: no per-view model)."""
    spec = VIEW_FEATURE.get(tech)
    if spec is None:
        return None
    return [budget.view_feature(make_scene([make_object(tech, _model(tech), rotate=rot)],
                                           size=SIZES[0]), spec) for rot in FIT_VIEWS[tech]]


def feature_fit(features, errs_by_size) -> list[list[float]]:
    """Per size [a, b, margin]: the least-squares line err = a + b f over the fitting
    views, and one margin for every size: the largest amount by which a view's error
    exceeds the line fitted without it (leave-one-out, >= 0), over all sizes (a view's
    residual is not stable from one size to the next, so one size's margin does not bound
    another's). The prediction a + b f + margin covers every fitting view as an unseen one."""
    f = np.asarray(features, float)
    x = np.stack([np.ones_like(f), f], 1)
    lines, over = [], [0.0]
    for errs in errs_by_size:
        e = np.asarray(errs, float)
        lines.append(np.linalg.lstsq(x, e, rcond=None)[0])
        over += [e[i] - x[i] @ np.linalg.lstsq(np.delete(x, i, 0), np.delete(e, i),
                                                rcond=None)[0] for i in range(len(f))]
    margin = round(float(max(over)), 4)
    return [[round(float(a), 4), round(float(b), 4), margin] for a, b in lines]


def _loo_over(x, e) -> list[float]:
    """Each view's error minus the line fitted without it (leave-one-out)."""
    return [float(e[i] - x[i] @ np.linalg.lstsq(np.delete(x, i, 0), np.delete(e, i), rcond=None)[0])
            for i in range(len(e))]


def _margin_rule(quantile: float | None, per_size: bool):
    """A per-view fit like :func:`feature_fit` whose margin is the ``quantile`` of the
    leave-one-out excesses (None: the largest, >= 0), per size or over all sizes."""
    def fit_rule(features, errs_by_size):
        f = np.asarray(features, float)
        x = np.stack([np.ones_like(f), f], 1)
        lines = [np.linalg.lstsq(x, np.asarray(e, float), rcond=None)[0] for e in errs_by_size]
        overs = [_loo_over(x, np.asarray(e, float)) for e in errs_by_size]
        pick = (lambda v: max([0.0, *v])) if quantile is None else (
            lambda v: max(0.0, float(np.quantile(v, quantile))))
        margins = [pick(v) for v in overs] if per_size else [pick(sum(overs, []))] * len(lines)
        return [[float(a), float(b), m] for (a, b), m in zip(lines, margins)]
    return fit_rule


# margin rules the simulation compares (the shipped one, feature_fit's, first)
MARGIN_RULES = {"largest excess over all sizes (shipped)": _margin_rule(None, False),
                "largest excess per size": _margin_rule(None, True),
                "95 % quantile of the excesses per size": _margin_rule(0.95, True),
                "90 % quantile per size": _margin_rule(0.90, True),
                "80 % quantile per size": _margin_rule(0.80, True)}


def simulate(table: dict, tech: str = "torus") -> list[dict]:
    """The budget on each fitting view as an unseen one, without rendering: every margin
    rule refitted on the other views, ``budget.choose`` at each measured size and budget,
    and the stored errors of the left-out view at the chosen and the next cheaper setting
    (its measured errors at every setting are in the table). Per rule: how many choices
    held E, and how often the next cheaper point missed it."""
    import copy
    tab = table["tables"][tech]
    feats = np.asarray(tab["feature"]["values"], float)
    by_settings = {json.dumps(r["settings"], sort_keys=True): r for r in tab["rows"]}
    out = []
    for label, rule in MARGIN_RULES.items():
        held = total = missed = nexts = 0
        for i in range(len(feats)):
            keep = np.arange(len(feats)) != i
            t = copy.deepcopy(tab)
            for r in t["rows"]:
                r["rms_fit"] = rule(feats[keep], [np.asarray(v)[keep] for v in r["rms_views"]])
            trial = {**table, "tables": {tech: t}}
            for si, size in enumerate(tab["sizes"]):
                for e in BUDGETS:
                    try:
                        ch = budget.choose(tech, size, e, trial, feature=float(feats[i]))
                    except Exception:     # noqa: BLE001 (no setting predicted within E)
                        continue
                    total += 1
                    held += by_settings[json.dumps(ch.settings, sort_keys=True)]["rms_views"][si][i] <= e
                    if ch.next_cheaper:
                        nexts += 1
                        nxt = by_settings[json.dumps(ch.next_cheaper["settings"], sort_keys=True)]
                        missed += nxt["rms_views"][si][i] > e
        out.append({"rule": label, "choices": total, "within": held, "next_cheaper": nexts,
                    "next_misses": missed})
        print(f"{label}: within E {held}/{total}, next cheaper misses E {missed}/{nexts}", flush=True)
    return out


def fit(renderer, refs: References, techs, rounds: int, frames: int) -> dict:
    tables = {}
    timed_rows, timed_scenes = [], []
    for tech in techs:
        rows = []
        views = FIT_VIEWS.get(tech, FIT_ROTATIONS)
        feats = view_features(tech)
        for settings in settings_grid(tech):
            row = {"settings": settings, "default": settings == DEFAULTS[tech],
                   "rms": [], "object_rms": [], "gpu_ms_measured": []}
            for size in TECH_SIZES.get(tech, SIZES):
                got = []
                for j, rot in enumerate(views):
                    rms, orms, scene = errors(renderer, refs, tech, settings, size, rot)
                    got.append((round(rms, 3), round(orms, 3)))
                    if j == 0:
                        timed_rows.append({"_row": row, "_i": len(row["gpu_ms_measured"])})
                        timed_scenes.append(scene)
                        row["gpu_ms_measured"].append(None)
                row["rms"].append(max(g[0] for g in got))
                row["object_rms"].append(max(g[1] for g in got))
                if feats is not None:
                    row.setdefault("rms_views", []).append([g[0] for g in got])
            if feats is not None:
                row["rms_fit"] = feature_fit(feats, row["rms_views"])
            rows.append(row)
            print(f"{tech} {settings}: rms {row['rms']} fit {row.get('rms_fit')}", flush=True)
        tables[tech] = {"model": MODELS[tech], "knobs": list(GRID[tech]), "rows": rows,
                        "sizes": list(TECH_SIZES.get(tech, SIZES))}
        if feats is not None:
            tables[tech]["feature"] = {**VIEW_FEATURE[tech], "views": views,
                                       "values": [round(v, 5) for v in feats]}
    print(f"timing {len(timed_scenes)} scenes, {rounds} x {frames} frames", flush=True)
    time_rounds(renderer, timed_rows, timed_scenes, rounds, frames)
    for t in timed_rows:
        t["_row"]["gpu_ms_measured"][t["_i"]] = round(
            t["gpu_ms"] if t["gpu_ms"] is not None else t["wall_ms"], 3)
    for tab in tables.values():
        time_model(tab)
    fit_selective(renderer, refs, tables, max(rounds, 3), frames)
    return tables


def fit_selective(renderer, refs: References, tables: dict, rounds: int, frames: int) -> None:
    """Add (or replace) each table's selective-shading rows: the technique's defaults with
    ``selective`` = k for k in ``SELECTIVE``, their errors measured as the grid's (the
    fitting views, per view where the table has a feature). Their time: the reshade
    passes carry no GPU timestamps, so each is timed by the wall clock against the
    default row's scene in the same rounds (interleaved), and :func:`selective_time`
    adds the difference to the default row's modelled GPU time."""
    timed_rows, timed_scenes = [], []
    for tech, tab in tables.items():
        views = FIT_VIEWS.get(tech, FIT_ROTATIONS)
        feats = tab.get("feature", {}).get("values")
        sizes = tab.get("sizes", SIZES)
        tab["rows"] = [r for r in tab["rows"] if not budget.selective_of(r["settings"])]
        base = {size: scene_for(tech, DEFAULTS[tech], size, views[0])[0] for size in sizes}
        for k in SELECTIVE:
            settings = {**DEFAULTS[tech], "selective": k}
            row = {"settings": settings, "default": False, "rms": [], "object_rms": [],
                   "wall_ms_measured": [None] * len(sizes), "wall_ms_base": [None] * len(sizes)}
            for i, size in enumerate(sizes):
                got = []
                for j, rot in enumerate(views):
                    rms, orms, scene = errors(renderer, refs, tech, settings, size, rot)
                    got.append((round(rms, 3), round(orms, 3)))
                    if j == 0:
                        for key, sc in (("wall_ms_measured", scene), ("wall_ms_base", base[size])):
                            timed_rows.append({"_row": row, "_key": key, "_i": i})
                            timed_scenes.append(sc)
                row["rms"].append(max(g[0] for g in got))
                row["object_rms"].append(max(g[1] for g in got))
                if feats is not None:
                    row.setdefault("rms_views", []).append([g[0] for g in got])
            if feats is not None:
                row["rms_fit"] = feature_fit(feats, row["rms_views"])
            tab["rows"].append(row)
            print(f"{tech} {settings}: rms {row['rms']} fit {row.get('rms_fit')}", flush=True)
    print(f"timing {len(timed_scenes)} scenes (selective and its base), {rounds} x {frames} "
          "frames", flush=True)
    time_rounds(renderer, timed_rows, timed_scenes, rounds, frames)
    for t in timed_rows:
        t["_row"][t["_key"]][t["_i"]] = round(t["wall_ms"], 3)
    for tab in tables.values():
        selective_time(tab)


def selective_time(table: dict) -> None:
    """The ``gpu_ms`` of each selective-shading row: the default row's modelled GPU time
    plus the wall-clock time the reshade passes added in the same run (at least 0)."""
    default = next(r for r in table["rows"] if r.get("default"))
    for r in table["rows"]:
        if budget.selective_of(r["settings"]):
            r["gpu_ms"] = [round(g + max(0.0, w - b), 3) for g, w, b in
                           zip(default["gpu_ms"], r["wall_ms_measured"], r["wall_ms_base"])]


def time_model(table: dict) -> None:
    """Each row's ``gpu_ms``: a log-additive model of the measured times, per size
    log t = a + sum over knobs of b[knob = value] (least squares over every row), so one
    noisy timing on a shared machine does not decide a choice; knobs that cost nothing
    (the LOD bias) come out at a factor near 1. ``time_model_rms`` is the model's log
    residual (0.1: about 10 %). The selective-shading rows are not in it
    (:func:`selective_time`)."""
    rows = [r for r in table["rows"] if not budget.selective_of(r["settings"])]
    levels = [(k, v) for k in table["knobs"] for v in sorted({r["settings"][k] for r in rows})[1:]]
    x = np.array([[1.0] + [float(r["settings"][k] == v) for k, v in levels] for r in rows])
    resid = []
    sizes = table.get("sizes", SIZES)
    for i in range(len(sizes)):
        y = np.log([r["gpu_ms_measured"][i] for r in rows])
        coef, *_ = np.linalg.lstsq(x, y, rcond=None)
        fit_y = x @ coef
        resid.append(float(np.sqrt(np.mean((fit_y - y) ** 2))))
        for r, f in zip(rows, fit_y):
            r.setdefault("gpu_ms", [None] * len(sizes))
            r["gpu_ms"][i] = round(float(np.exp(f)), 3)
    table["time_model_rms"] = [round(v, 3) for v in resid]


def _next_row(renderer, refs, tech, size, rot, e, nxt: dict, **extra) -> dict:
    """The next cheaper point's columns: its settings, its measured RMS, whether over E."""
    nrms, _, _ = errors(renderer, refs, tech, nxt["settings"], size, rot)
    return {"next_settings": nxt["settings"], **extra, "next_measured": round(nrms, 3),
            "next_over": nrms > e}


def validate(renderer, refs: References, table: dict, techs, budgets=BUDGETS) -> list[dict]:
    out = []
    for tech in techs:
        held = HELD_BACK + HELD_BACK_EXTRA.get(tech, ())
        spec = table["tables"][tech].get("feature")
        for rot, size in [(r, 128) for r in held] + [(HELD_BACK[0], 192)]:
            scene = make_scene([make_object(tech, _model(tech), rotate=rot)], size=size)
            feature = budget.view_feature(scene, spec) if spec else None
            for e in budgets:
                row = {"technique": tech, "rotate": rot, "size": size, "budget": e}
                if feature is not None:
                    row["feature"] = round(feature, 5)
                try:
                    ch = budget.choose(tech, size, e, table, feature=feature)
                except Exception as exc:      # noqa: BLE001 (recorded: the refusal)
                    row["refused"] = str(exc)
                    out.append(row)
                    print(json.dumps(row), flush=True)
                    continue
                rms, _, _ = errors(renderer, refs, tech, ch.settings, size, rot)
                row.update(settings=ch.settings, predicted=round(ch.error, 3),
                           measured=round(rms, 3), within=rms <= e, predicted_ms=round(ch.gpu_ms, 2))
                if ch.next_cheaper:
                    row.update(_next_row(renderer, refs, tech, size, rot, e, ch.next_cheaper,
                                         next_predicted=round(ch.next_cheaper["error"], 3)))
                out.append(row)
                print(json.dumps(row), flush=True)
    return out


# --validate --verify: the sizes (px) and views; above 256 px the check samples 4000 pixels
VERIFY_SIZES = {"carve": (128, 384), "mirror": (128, 384), "torus": (128, 192, 384)}


def validate_verified(renderer, refs: References, table: dict, techs) -> list[dict]:
    """``verified.render_verified`` on the held-back views: its choice and the front point
    below it, each measured on the whole 4x4 truth; and the prediction-only choice's cost."""
    from wgpu_tex.budget import verified
    out = []
    for tech in techs:
        held = HELD_BACK + HELD_BACK_EXTRA.get(tech, ())
        spec = table["tables"][tech].get("feature")
        for size in VERIFY_SIZES[tech]:
            views = held if size == 128 else HELD_BACK[:1] if tech == "carve" else HELD_BACK
            for rot in views:
                for e in BUDGETS:
                    scene = make_scene([make_object(tech, _model(tech), rotate=rot)], size=size)
                    feature = budget.view_feature(scene, spec) if spec else None
                    row = {"technique": tech, "rotate": rot, "size": size, "budget": e}
                    try:
                        ch = budget.choose(tech, size, e, table, feature=feature)
                        row.update(predicted_settings=ch.settings, predicted_ms=round(ch.gpu_ms, 2))
                    except Exception as exc:      # noqa: BLE001 (recorded: the refusal)
                        row["predicted_refused"] = str(exc)
                        ch = budget.choose(tech, size, 1e9, table, feature=feature)
                        ch = dataclasses.replace(ch, max_error=e)
                    t0 = time.perf_counter()
                    try:
                        img, v = verified.render_verified(renderer, scene, ch)
                    except Exception as exc:      # noqa: BLE001 (recorded: the refusal)
                        row["refused"] = str(exc)
                        out.append(row)
                        print(json.dumps(row), flush=True)
                        continue
                    ref = refs.get(tech, size, rot)
                    rms = compare(img, ref.rgb, ref.coverage)["rms"]
                    m = v.measured
                    row.update(settings=v.settings, seconds=round(time.perf_counter() - t0, 2),
                               truth_s=round(m["truth_s"], 2), renders=m["renders"],
                               exact=m["exact"], refined=m["refined"],
                               estimate=round(m["error"], 3),
                               se=round(m["se"], 3), measured=round(rms, 3), within=rms <= e,
                               verified_ms=round(v.gpu_ms, 2))
                    if v.next_cheaper:
                        row.update(_next_row(renderer, refs, tech, size, rot, e, v.next_cheaper,
                                             next_estimate=round(v.next_cheaper["measured"], 3)))
                    out.append(row)
                    print(json.dumps(row), flush=True)
    return out


# --validate --meshes: the verified budget on meshes the table was not fitted on (the
# techniques whose budget may render another model: Technique.budget_models), at 128 px
MESH_CASES = (("carve", "bunny.t"), ("carve", "teapot.obj"), ("carve", "scan"))
MESH_BUDGETS = (1.0, 1.5, 2.0, 3.0)


def validate_meshes(renderer, cases=MESH_CASES) -> list[dict]:
    """``--max-error E --verify`` on each mesh at a held-back view and 128 px (the check
    is the whole 4x4 truth there, exact): the choice, what was measured for every
    candidate tried (selective shading among them where on the front), and whether the
    front point below the choice is over E."""
    from selective import model_of
    from wgpu_tex.budget import verified
    out = []
    for tech, mesh in cases:
        _, model = model_of(f"{tech}:{mesh}")
        obj = make_object(tech, model, rotate=HELD_BACK[0])
        for e in MESH_BUDGETS:
            scene = make_scene([obj], size=128)
            row = {"technique": tech, "model": mesh, "rotate": HELD_BACK[0], "size": 128,
                   "budget": e}
            t0 = time.perf_counter()
            try:
                ch = budget.plan(tech, model, None, {}, scene, e, verify=True)
                _, v = verified.render_verified(renderer, scene, ch)
            except Exception as exc:      # noqa: BLE001 (recorded: the refusal)
                row["refused"] = str(exc)
                out.append(row)
                print(json.dumps(row), flush=True)
                continue
            m = v.measured
            row.update(settings=v.settings, measured=round(m["error"], 3), exact=m["exact"],
                       within=m["error"] <= e, seconds=round(time.perf_counter() - t0, 2),
                       tried=[{"settings": t["settings"], "rms": round(t["rms"], 3)}
                              for t in m["tried"]])
            if v.next_cheaper:
                row.update(next_settings=v.next_cheaper["settings"],
                           next_measured=round(v.next_cheaper["measured"], 3),
                           next_over=v.next_cheaper["measured"] > e)
            out.append(row)
            print(json.dumps(row), flush=True)
    return out


def markdown_meshes(rows: list[dict]) -> str:
    lines = ["| technique | model | px | E | chosen (verified) | measured | within | next cheaper "
             "on the front: measured | over E | candidates measured |",
             "|---|---|---:|---:|---|---:|---|---:|---|---|"]
    for r in rows:
        head = f"| {r['technique']} | {r['model']} | {r['size']} | {r['budget']:g} |"
        if "refused" in r:
            lines.append(f"{head} refused: {r['refused'].split(': ', 1)[-1]} | | | | | |")
            continue
        nxt = (f"{r['next_measured']:.2f} | {'yes' if r['next_over'] else '**no**'}"
               if "next_measured" in r else "- | -")
        tried = "; ".join(f"{budget._knobs(t['settings'])}: {t['rms']:.2f}" for t in r["tried"])
        lines.append(f"{head} {budget._knobs(r['settings'])} | {r['measured']:.2f} | "
                     f"{'yes' if r['within'] else '**no**'} | {nxt} | {tried} |")
    return "\n".join(lines)


def markdown_verified(rows: list[dict]) -> str:
    lines = ["| technique | rotation | px | E | chosen (verified) | estimate | measured | within | "
             "next cheaper on the front: measured | over E | renders | check s | GPU ms: "
             "verified / predicted choice |",
             "|---|---|---:|---:|---|---:|---:|---|---:|---|---:|---:|---|"]
    for r in rows:
        head = f"| {r['technique']} | {r['rotate']} | {r['size']} | {r['budget']:g} |"
        if "refused" in r:
            lines.append(f"{head} refused: {r['refused'].split(': ', 1)[-1]} | | | | | | | | |")
            continue
        est = f"{r['estimate']:.2f}" + ("" if r["exact"] else f" +- {r['se']:.2f}")
        if r.get("refined"):
            est += " (sample undecided: whole truth)"
        pred = f"{r['predicted_ms']:.1f}" if "predicted_ms" in r else "refused"
        nxt = (f"{r['next_measured']:.2f} | {'yes' if r['next_over'] else '**no**'}"
               if "next_measured" in r else "- | -")
        lines.append(f"{head} {budget._knobs(r['settings'])} | {est} | {r['measured']:.2f} | "
                     f"{'yes' if r['within'] else '**no**'} | {nxt} | {r['renders']} | "
                     f"{r['seconds']:.2f} | {r['verified_ms']:.1f} / {pred} |")
    return "\n".join(lines)


def markdown(rows: list[dict]) -> str:
    lines = ["| technique | rotation | px | E | chosen | predicted | measured | within | "
             "next cheaper | its measured | over E |", "|---|---|---:|---:|---|---:|---:|---|---|---:|---|"]
    for r in rows:
        if "refused" in r:
            lines.append(f"| {r['technique']} | {r['rotate']} | {r['size']} | {r['budget']:g} | "
                         f"refused | | | | | | |")
            continue
        s = budget._knobs(r["settings"])
        n = budget._knobs(r["next_settings"]) if "next_settings" in r else "-"
        view = f"{r['rotate']}" + (f" f={r['feature']:.4f}" if "feature" in r else "")
        lines.append(f"| {r['technique']} | {view} | {r['size']} | {r['budget']:g} | {s} | "
                     f"{r['predicted']:.2f} | {r['measured']:.2f} | {'yes' if r['within'] else '**no**'} | "
                     f"{n} | {r.get('next_measured', float('nan')):.2f} | "
                     f"{('yes' if r['next_over'] else 'no') if 'next_over' in r else '-'} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--validate", action="store_true", help="validate the shipped table instead")
    ap.add_argument("--verify", action="store_true",
                    help="with --validate: validate the verified budget (wgpu_tex.budget.verified) "
                         "instead; writes bench/error_model_verified.json")
    ap.add_argument("--only", default=",".join(GRID))
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--out", default=str(budget.TABLE))
    ap.add_argument("--refit", action="store_true",
                    help="recompute the time model and the per-view fits of the table at "
                         "--out from its measured times and errors (no rendering)")
    ap.add_argument("--simulate", action="store_true",
                    help="compare margin rules on the shipped torus table, each fitting view "
                         "left out in turn (no rendering); writes bench/error_model_simulation.json")
    ap.add_argument("--budgets", default=None,
                    help="with --validate: only these budgets (comma-separated levels), their "
                         "rows added to (or replacing theirs in) bench/error_model_validation.json")
    ap.add_argument("--meshes", action="store_true",
                    help="with --validate: the verified budget on meshes it was not fitted on "
                         "(MESH_CASES); writes bench/error_model_meshes.json")
    ap.add_argument("--selective", action="store_true",
                    help="measure only the selective-shading rows (SELECTIVE) of the --only "
                         "techniques and add them to the table at --out, the other rows kept")
    args = ap.parse_args(argv)
    from wgpu_tex.io.atomic import write_text
    if args.simulate:
        rows = simulate(budget.load_table())
        write_text(REPO / "bench" / "error_model_simulation.json",
                   json.dumps({"table": str(budget.TABLE.name), "budgets": BUDGETS, "rules": rows}, indent=1))
        return 0
    from wgpu_tex.harness.benchmark import meta as bench_meta
    from wgpu_tex.gpu.device import get_gpu
    from wgpu_tex.gpu.renderer import Renderer
    if args.refit:
        data = json.loads(Path(args.out).read_text())
        for tab in data["tables"].values():
            for r in tab["rows"]:
                if not budget.selective_of(r["settings"]):
                    r.setdefault("gpu_ms_measured", r["gpu_ms"])
                if "rms_views" in r:
                    r["rms_fit"] = feature_fit(tab["feature"]["values"], r["rms_views"])
            time_model(tab)
            selective_time(tab)
        write_text(args.out, json.dumps(data, indent=1, default=float))
        print(f"refitted the time model and per-view fits of {args.out}")
        return 0
    gpu = get_gpu()
    renderer = Renderer(gpu, timestamps=True)
    refs = References(args.samples)
    techs = args.only.split(",")
    t0 = time.perf_counter()
    if args.validate and args.meshes:
        rows = validate_meshes(renderer)
        meta = {**bench_meta(gpu), "seconds": round(time.perf_counter() - t0, 1),
                "cases": MESH_CASES, "budgets": MESH_BUDGETS, "rotate": HELD_BACK[0]}
        write_text(REPO / "bench" / "error_model_meshes.json",
                   json.dumps({"meta": meta, "rows": rows}, indent=1, default=float))
        print(markdown_meshes(rows))
        return 0
    if args.validate and args.verify:
        rows = validate_verified(renderer, refs, budget.load_table(), techs)
        meta = {**bench_meta(gpu), "seconds": round(time.perf_counter() - t0, 1),
                "held_back": HELD_BACK, "held_back_extra": HELD_BACK_EXTRA, "budgets": BUDGETS,
                "sizes": VERIFY_SIZES}
        write_text(REPO / "bench" / "error_model_verified.json",
                   json.dumps({"meta": meta, "rows": rows}, indent=1, default=float))
        print(markdown_verified(rows))
        return 0
    if args.validate:
        budgets = BUDGETS if args.budgets is None else tuple(
            float(v) for v in args.budgets.split(","))
        rows = validate(renderer, refs, budget.load_table(), techs, budgets)
        meta = {**bench_meta(gpu), "seconds": round(time.perf_counter() - t0, 1),
                "held_back": HELD_BACK, "held_back_extra": HELD_BACK_EXTRA, "budgets": budgets}
        path = REPO / "bench" / "error_model_validation.json"
        if args.budgets is not None and path.exists():
            old = json.loads(path.read_text())
            keep = [r for r in old["rows"]
                    if not (r["budget"] in budgets and r["technique"] in techs)]
            meta = {**old["meta"], "added": {**old["meta"].get("added", {}),
                                             ",".join(map(str, budgets)): meta}}
            place: dict = {}
            for r in old["rows"] + rows:       # each case where the full run puts it
                place.setdefault((r["technique"], r["size"], tuple(r["rotate"])), len(place))
            rows = sorted(keep + rows, key=lambda r: (
                place[(r["technique"], r["size"], tuple(r["rotate"]))], r["budget"]))
        write_text(path, json.dumps({"meta": meta, "rows": rows}, indent=1, default=float))
        print(markdown(rows))
        return 0
    if args.selective:
        data = json.loads(Path(args.out).read_text())
        fit_selective(renderer, refs, {t: data["tables"][t] for t in techs},
                      max(args.rounds, 3), args.frames)
        data["meta"]["selective"] = {**bench_meta(gpu), "techniques": techs,
                                     "seconds": round(time.perf_counter() - t0, 1),
                                     "reference_seconds": round(refs.seconds, 1),
                                     "levels": list(make_scene([]).selective_levels)}
        write_text(args.out, json.dumps(data, indent=1, default=float))
        print(f"added the selective rows of {', '.join(techs)} to {args.out} "
              f"({time.perf_counter() - t0:.0f} s)")
        return 0
    tables = fit(renderer, refs, techs, args.rounds, args.frames)
    meta = {**bench_meta(gpu), "seconds": round(time.perf_counter() - t0, 1),
            "reference_seconds": round(refs.seconds, 1), "samples": args.samples,
            "fit_rotations": FIT_ROTATIONS, "msaa": 4,
            "error": "max over the fit rotations (FIT_VIEWS where given); per view: rms_fit",
            "scene": {"projection": "perspective", "fovy": 40.0, "zoom": 1.0, "camera": None,
                      "light": "default"}}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if set(techs) != set(GRID) and out.exists():
        # --only: replace those techniques' tables, keep the others (and say so)
        # the top-level meta stays the first fit's; each refitted technique's run is kept
        # under "refitted" (its adapter, date, load, seconds)
        old = json.loads(out.read_text())
        tables = {**old["tables"], **tables}
        meta = {**old["meta"], "refitted": {**old["meta"].get("refitted", {}),
                                            **{t: meta for t in techs}}}
    write_text(out, json.dumps({"meta": meta, "sizes": list(SIZES), "tables": tables}, indent=1,
                               default=float))
    print(f"wrote {out} ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
