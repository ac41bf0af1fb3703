"""The views a batch row asks for: what its ``views`` cell (or ``--views``) means.

A spec is one of

- ``N`` or ``turn:N``: N evenly spaced turns of the model about its up axis (y, or the
  ``--up`` axis), after its ``rotate`` (the camera stays);
- ``sphere:N`` (or ``fibonacci:N``): N camera directions spread evenly over the whole
  sphere about the scene's centre (a Fibonacci lattice: equal areas per point);
- ``hemisphere:N``: the same over the upper half (every elevation above the up plane);
- ``random:N``: N directions drawn uniformly over the sphere (``:hemisphere``: its upper
  half) from a seeded generator (``:seed=S``, default 0: the same views every run).

``:distance=D`` (or ``A..B``: each view's distance drawn uniformly in that range,
random views only) places the eye at that distance from the centre; without it the
camera frames the model as a single render does. The directions are given as the
render's ``--view AZ,EL`` orbit (azimuth from +z toward +x, elevation toward +y), so
"up" is the model's up axis after ``--up``, and each image's ``--camera`` /
``transforms.json`` pose is the sampled one. Counts are bounded (1..``max_count``);
everything is checked before any job runs (:func:`parse_views`).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from wgpu_tex.errors import BadInputError

KINDS = ("turn", "sphere", "hemisphere", "random")
ALIASES = {"fibonacci": "sphere", "turns": "turn"}
GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))    # radians between successive points
MAX_SEED = 2 ** 63 - 1
SYNTAX = ("N, turn:N, sphere:N, hemisphere:N or random:N, with options :seed=S, "
          ":distance=D or A..B, :hemisphere (random)")


@dataclass(frozen=True)
class ViewSpec:
    """A parsed ``views`` cell: the ``kind`` (:data:`KINDS`), the ``count``, the random
    generator's ``seed``, the eye ``distance`` range (lo, hi; None: framed as a single
    render) and, for random views, whether they keep to the upper ``hemisphere``."""
    kind: str
    count: int
    seed: int = 0
    distance: tuple[float, float] | None = None
    hemisphere: bool = False

    @property
    def orbits(self) -> bool:
        """Whether each view moves the camera (every kind but turns of the model)."""
        return self.kind != "turn"


def _count(text: str, max_count: int, what: str) -> int:
    text = text.strip()
    if not re.fullmatch(r"[0-9]{1,12}", text) or not 1 <= int(text) <= max_count:
        raise BadInputError(f"{what}: the count must be a whole number from 1 to "
                            f"{max_count}, got {text[:40]!r}")
    return int(text)


def _number(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v) or v <= 0 or len(text) > 40:
        raise BadInputError(f"{what}: distance must be a positive number, got {text[:40]!r}")
    return v


def parse_distance(text, what: str = "views") -> tuple[float, float]:
    """``D`` or ``A..B`` (0 < A <= B) as (lo, hi)."""
    text = str(text).strip()
    lo, sep, hi = text.partition("..")
    a = _number(lo.strip(), what)
    b = _number(hi.strip(), what) if sep else a
    if b < a:
        raise BadInputError(f"{what}: distance range {text!r} runs backwards: give A..B "
                            "with A <= B")
    return a, b


def parse_seed(text, what: str = "views") -> int:
    text = str(text).strip()
    if not re.fullmatch(r"[0-9]{1,19}", text) or int(text) > MAX_SEED:
        raise BadInputError(f"{what}: seed must be a whole number from 0 to {MAX_SEED}, "
                            f"got {text[:40]!r}")
    return int(text)


def parse_views(value, max_count: int, what: str = "views", *, seed=None,
                distance=None) -> ViewSpec:
    """``value`` (a number, or a spec string as the module says) as a :class:`ViewSpec`;
    ``seed`` and ``distance`` (a row's ``views_seed`` / ``views_distance`` cells) are the
    options given apart. One-line BadInputError naming ``what`` on anything else."""
    if isinstance(value, bool):
        raise BadInputError(f"{what}: give {SYNTAX}; got {value!r}")
    if isinstance(value, float) and value.is_integer():     # JSON 3.0
        value = int(value)
    text = str(value).strip()
    if len(text) > 200:
        raise BadInputError(f"{what}: {text[:40]!r}... is too long for a views spec")
    head, *opts = [p.strip() for p in text.split(":")]
    if re.fullmatch(r"[0-9]+", head):
        kind, count_text = "turn", head
    else:
        kind = ALIASES.get(head.lower(), head.lower())
        if kind not in KINDS or not opts:
            raise BadInputError(f"{what}: {text[:60]!r} is not a views spec: give {SYNTAX}")
        count_text, opts = opts[0], opts[1:]
    count = _count(count_text, max_count, what)
    options = {}
    for opt in opts:
        key, sep, val = (s.strip() for s in opt.partition("="))
        key = key.lower()
        if key in options or key not in ("seed", "distance", "hemisphere") or (
                key == "hemisphere") == bool(sep):
            raise BadInputError(f"{what}: option {opt[:40]!r} not understood: give {SYNTAX}")
        options[key] = val
    for key, val in (("seed", seed), ("distance", distance)):
        if val is not None and str(val).strip() != "":
            if key in options:
                raise BadInputError(f"{what}: {key} is given twice (in the spec and as the "
                                    f"views_{key} column)")
            options[key] = str(val)
    if kind == "turn" and options:
        raise BadInputError(f"{what}: turns of the model take no options "
                            f"({', '.join(options)}); use sphere:N, hemisphere:N or random:N")
    if kind != "random" and ("seed" in options or "hemisphere" in options):
        raise BadInputError(f"{what}: seed and hemisphere are options of random:N views")
    dist = parse_distance(options["distance"], what) if "distance" in options else None
    if dist is not None and kind != "random" and dist[0] != dist[1]:
        raise BadInputError(f"{what}: a distance range is for random:N views; {kind} views "
                            "take one distance")
    return ViewSpec(kind, count, parse_seed(options["seed"], what) if "seed" in options else 0,
                    dist, "hemisphere" in options)


def fibonacci_directions(n: int, hemisphere: bool = False) -> np.ndarray:
    """(n, 3) unit vectors, y up, spread evenly over the sphere (or the half y > 0): point
    k at height 1 - (2k + 1) / n (half: 1 - (k + 1/2) / n), each turned the golden angle
    from the last: every point stands for an equal area."""
    k = np.arange(n, dtype=np.float64)
    y = 1.0 - (k + 0.5) / n if hemisphere else 1.0 - (2.0 * k + 1.0) / n
    r = np.sqrt(np.clip(1.0 - y * y, 0.0, 1.0))
    phi = k * GOLDEN_ANGLE
    return np.stack([r * np.sin(phi), y, r * np.cos(phi)], axis=1)


def random_directions(n: int, seed: int, hemisphere: bool = False) -> np.ndarray:
    """(n, 3) unit vectors, y up, uniform over the sphere (or the half y >= 0): height
    uniform (Archimedes), azimuth uniform; from ``numpy.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    y = rng.uniform(0.0 if hemisphere else -1.0, 1.0, n)
    phi = rng.uniform(0.0, 2.0 * math.pi, n)
    r = np.sqrt(np.clip(1.0 - y * y, 0.0, 1.0))
    return np.stack([r * np.sin(phi), y, r * np.cos(phi)], axis=1)


def orbit_angles(directions) -> np.ndarray:
    """(n, 2) degrees (azimuth from +z toward +x, elevation toward +y): the ``--view``
    orbit that puts the eye along each unit direction from the centre."""
    d = np.asarray(directions, np.float64)
    az = np.degrees(np.arctan2(d[:, 0], d[:, 2]))
    el = np.degrees(np.arcsin(np.clip(d[:, 1], -1.0, 1.0)))
    return np.stack([az, el], axis=1)


def sample(spec: ViewSpec) -> list[dict]:
    """Each view's camera as render options: ``view`` "AZ,EL" and, with a distance,
    ``distance``; in order (view k of the spec is ``{view}`` = k)."""
    if not spec.orbits:
        raise ValueError("turns move the model, not the camera: see turntable_rotations")
    rng_seed = spec.seed
    if spec.kind == "random":
        dirs = random_directions(spec.count, rng_seed, spec.hemisphere)
    else:
        dirs = fibonacci_directions(spec.count, spec.kind == "hemisphere")
    dists = None
    if spec.distance is not None:
        lo, hi = spec.distance
        if lo == hi:
            dists = np.full(spec.count, lo)
        else:   # its own stream: the directions do not change with the range
            dists = np.random.default_rng([rng_seed, 1]).uniform(lo, hi, spec.count)
    out = []
    for k, (az, el) in enumerate(orbit_angles(dirs)):
        cells = {"view": f"{float(az)!r},{float(el)!r}"}
        if dists is not None:
            cells["distance"] = repr(float(dists[k]))
        out.append(cells)
    return out
