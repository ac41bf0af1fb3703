"""Which way is up: the fixed turn that puts a model's up axis on the world's +y, and
``up="auto"``'s rule for choosing that axis.

The renderer's world is y-up with the camera on +z (glTF's convention and the course's).
A model whose up axis is another one (most scanners: +z) is turned, before its own
``rotate``, by :func:`up_front_matrix`: a proper rotation (a right-handed frame stays
right-handed) taking the model's ``up`` axis to +y and its ``front`` axis to +z, toward
the camera. Without ``front`` each ``up`` has a fixed default front:

====  ======================  =========================================
up    front (faces camera)    the turn (as ``rotate`` angles, degrees)
====  ======================  =========================================
+y    +z                      none: the default, images unchanged
-y    +z                      0,0,180 (upside down, same front)
+x    +z                      0,0,90
-x    +z                      0,0,-90
+z    -y                      -90,0,0 (Blender's and most scanners'
                              convention: front view looks along +y)
-z    +y                      90,0,0
====  ======================  =========================================

``front`` (any axis perpendicular to ``up``) overrides the default: the model's
``front`` axis then faces the camera, ``up x front`` points right (+x).
"""
from __future__ import annotations

import os

import numpy as np

from wgpu_tex.errors import BadInputError

AXES = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0),
        "+z": (0, 0, 1), "-z": (0, 0, -1)}
#: the choices of ``--up`` (``x`` is ``+x``), ``auto`` included
UP_CHOICES = ("x", "y", "z", "-x", "-y", "-z", "+x", "+y", "+z", "auto")
FRONT_CHOICES = ("x", "y", "z", "-x", "-y", "-z", "+x", "+y", "+z")
DEFAULT_FRONT = {"+y": "+z", "-y": "+z", "+x": "+z", "-x": "+z", "+z": "-y", "-z": "+y"}
#: mesh formats whose specification fixes the up axis
FORMAT_UP = {".gltf": ("+y", "glTF is y-up by its specification"),
             ".glb": ("+y", "glTF is y-up by its specification")}


def axis_name(value, what: str = "up") -> str:
    """``value`` ("x", "+x", "-x", ... any case) as "+x" / "-x" ...; BadInputError else."""
    text = str(value).strip().lower() if isinstance(value, str) else None
    if text and text[0] not in "+-":
        text = "+" + text
    if text not in AXES:
        raise BadInputError(f"{what} must be one of x, y, z, -x, -y, -z"
                            f"{', auto' if what == 'up' else ''}, got {value!r}")
    return text


def up_front_matrix(up="+y", front=None) -> np.ndarray | None:
    """The 3x3 rotation (exact: entries 0, +-1) taking the model's ``up`` axis to +y and
    its ``front`` axis (default :data:`DEFAULT_FRONT`) to +z; None when it is the
    identity (up +y, front +z: nothing turned, images unchanged)."""
    u = axis_name(up)
    f = axis_name(front, "front") if front is not None else DEFAULT_FRONT[u]
    uv, fv = np.array(AXES[u], float), np.array(AXES[f], float)
    if abs(uv @ fv) > 0:
        raise BadInputError(f"front {f} must be perpendicular to up {u} (the front faces the "
                            "camera, the up points to the top of the image)")
    M = np.stack([np.cross(uv, fv), uv, fv], axis=1)   # columns: the model axes of x, y, z
    P = M.T
    return None if np.array_equal(P, np.eye(3)) else P


def compose(rotate, pre) -> tuple[float, float, float]:
    """Euler angles (as ``rotate``) of ``rotate`` applied after the turn ``pre`` (Euler
    angles or None): what a :class:`SceneObject`'s ``rotation`` holds."""
    if pre is None:
        return tuple(float(a) for a in rotate)
    from wgpu_tex.apps.viewer_state import euler_xyz_degrees
    from wgpu_tex.scene.camera import rotation_matrix
    return euler_xyz_degrees(rotation_matrix(*rotate) @ rotation_matrix(*pre))


# -- up="auto" -----------------------------------------------------------------------------
BAND = 0.01          # the support band: this fraction of the box's largest side
CLEAR = 1.5          # the best side's score must be this many times the next (else +y)
MIN_SCORE = 0.04     # and at least this (a base of 4 % of its box face; else +y)


def _hull_area(pts: np.ndarray) -> float:
    """The area of the 2D convex hull of ``pts`` (N, 2) (monotone chain)."""
    pts = np.unique(np.round(pts, 12), axis=0)
    if len(pts) < 3:
        return 0.0
    pts = [tuple(q) for q in pts[np.lexsort((pts[:, 1], pts[:, 0]))].tolist()]

    def turn(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def half(points):
        h = []
        for q in points:
            while len(h) >= 2 and turn(h[-2], h[-1], q) <= 0:
                h.pop()
            h.append(q)
        return h
    hull = np.array(half(pts)[:-1] + half(pts[::-1])[:-1])
    x, y = hull[:, 0], hull[:, 1]
    return float(abs(x @ np.roll(y, -1) - y @ np.roll(x, -1)) / 2)


def base_scores(positions, triangles) -> dict:
    """Per side of the bounding box (``"-z"``: the bottom if +z were up): its base score
    ``sqrt(support x flat)`` as a fraction of that side's box face, where ``support`` is
    the area of the convex hull of the vertices within :data:`BAND` of that side
    (projected onto it: what the model would stand on) and ``flat`` the area of the
    triangles within the band, projected onto it (a filled base, not a rim)."""
    p = np.asarray(positions, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    p = p[np.unique(t)] if len(t) else p
    lo, hi = p.min(axis=0), p.max(axis=0)
    ext = hi - lo
    band = BAND * float(ext.max())
    P = np.asarray(positions, dtype=np.float64)
    tri = P[t]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]) / 2   # area x normal
    out = {}
    for k, name in enumerate("xyz"):
        others = [j for j in range(3) if j != k]
        face = float(ext[others[0]] * ext[others[1]]) or 1.0
        for sign in (1, -1):
            side = (hi[k] - p[:, k]) if sign > 0 else (p[:, k] - lo[k])
            near = p[side <= band]
            support = _hull_area(near[:, others])
            tside = (hi[k] - tri[..., k]) if sign > 0 else (tri[..., k] - lo[k])
            inside = np.all(tside <= band, axis=1)
            flat = float(np.abs(cross[inside, k]).sum())
            out[("+" if sign > 0 else "-") + name] = float(np.sqrt(support * flat)) / face
    return out


def _opposite(axis: str) -> str:
    return ("-" if axis[0] == "+" else "+") + axis[1]


def choose_up(mesh, source=None) -> tuple[str, str]:
    """``up="auto"``: (axis, why). The rule, in order:

    1. the file format's convention where it has one (:data:`FORMAT_UP`: glTF/GLB are
       y-up by specification; OBJ, PLY, STL, OFF have none);
    2. otherwise the shape: a scanned or modelled object usually rests on its base, so
       the side of the bounding box with the largest *base score*
       (:func:`base_scores`: the footprint the model would stand on, weighted by how
       much of it is filled surface rather than a rim or tips) is taken as the bottom,
       and up is its opposite;
    3. no side clearly ahead (the best under :data:`CLEAR` times the next, e.g. a
       sphere, a cube, a knot) or no base at all (the best under :data:`MIN_SCORE`, e.g.
       a fish): +y, the default.

    Measured (tests/test_up_and_framing.py): right on a horse-like body along x with
    legs down -z (flat or rounded hooves: +z), a bust standing on a pedestal (+z), a
    flat-footed vase along z (+z, also with a mouth wider than its foot, and -z upside
    down), the Stanford bunny as scanned (+y) and turned z-up (+z), the teapot (+y); the
    built-in knot, sphere, crate and tetrahedron keep +y (no clear base).

    Where it can fail: a model with no base (a plane in flight, a statue on a pointed
    foot, a hanging lamp), one whose flattest side is not its bottom (a book lying on its
    back, a vase with a wide flat mouth rim thicker than its foot, a head cut flat at the
    back), a scan with its bottom open and the top cut flat, and any model whose up is
    not a box axis (then pick the nearest with ``up`` and finish with ``rotate``)."""
    suffix = os.path.splitext(os.fspath(source))[1].lower() \
        if isinstance(source, (str, os.PathLike)) and not str(source).startswith("builtin:") \
        else ""
    if suffix in FORMAT_UP:
        return FORMAT_UP[suffix]
    if mesh is None:
        return "+y", "generated geometry is y-up"
    scores = base_scores(mesh.positions, mesh.triangles)
    ranked = sorted(scores, key=scores.get, reverse=True)
    best, second = ranked[0], ranked[1]
    b, s = scores[best], scores[second]
    if b < MIN_SCORE:
        return "+y", (f"no base (the best side {best} scores {b:.3f}, under {MIN_SCORE}); "
                      "kept the default")
    if s > 0 and b < CLEAR * s:
        return "+y", (f"no clear base (the best side {best} scores {b:.3f}, the next {second} "
                      f"{s:.3f}: under {CLEAR}x); kept the default")
    why = (f"the model rests on its {best} side (base score {b:.3f}, next {second} "
           f"{s:.3f})")
    return _opposite(best), why
