"""The viewer's state and its rules, without a window or a GPU: the key map (key -> state
change), the trackball (pointer drag -> rotation), zoom and animation steps, and how the
state is written into a :class:`Scene`. ``window.py`` feeds it events and draws the result.

Conventions: the camera looks down -z with y up (camera.py), so view and world axes
coincide; pointer coordinates are window pixels with y down. The model's rotation is a
world-space 3x3 matrix; :func:`euler_xyz_degrees` turns it into the ``(rx, ry, rz)`` a
SceneObject carries (applied about x, then y, then z).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np



def technique_keys() -> dict:
    """{key: technique}: the keys each registered technique declares (Technique.keys)."""
    from wgpu_tex import techniques
    out: dict = {}
    for tech in techniques.registry().values():
        for key in tech.keys:
            out.setdefault(key, tech.name)
    return out


WRAP_CYCLE = ("clamp", "repeat", "mirror", "border")
SPEED_STEP = 1.3        # f / s: animate about 30% faster / slower
ZOOM_STEP = 1.25        # + / -
WHEEL_STEP = 1.1        # per wheel notch (100 units of rendercanvas' dy)
ZOOM_RANGE = (0.05, 50.0)
DEFAULT_SPEED = 45.0    # degrees per second about the y axis
CUT_STEP = 0.05         # [ / ]: the cut plane moves by this fraction of the model's extent
CUT_TURN = 10.0         # arrow keys: the cut plane turns by this many degrees
# arrow key -> (view axis the cut plane's normal turns about, sign)
CUT_TURN_KEYS = {"ArrowLeft": ((0, 1, 0), -1), "ArrowRight": ((0, 1, 0), 1),
                 "ArrowUp": ((1, 0, 0), -1), "ArrowDown": ((1, 0, 0), 1)}

# (keys, what they do), in the order the help lists them.
KEY_HELP = (
    ("drag", "trackball rotation"),
    ("wheel, + / -", "zoom in / out"),
    ("space", "run / stop the animation (stationary at start)"),
    ("f / s", "animate faster / slower (x1.3 a step)"),
    ("w", "cycle the wrap mode: clamp, repeat, mirror, border"),
    ("n", "filter: linear / nearest"),
    ("l", "mirror lookup: reflect / normal"),
    ("i", "lighting on / off"),
    ("p", "projection: perspective / ortho"),
    ("r", "reset rotation and zoom"),
    ("c", "carve: cut on / off (the --cut planes, else one through the centre facing you)"),
    ("[ / ]", "carve: move the cut plane back / forward along its normal (5% of the model)"),
    ("arrows", "carve: turn the cut plane (10 degrees about the view's axes)"),
    ("v", "carve: the next cut plane (with several --cut)"),
    ("F12", "save a screenshot (to $WGPU_TEX_SCREENSHOT_DIR or the current folder)"),
    ("? / h", "print this key map"),
    ("Esc / q", "quit"),
)


def _default_technique() -> str:
    from wgpu_tex import techniques
    return techniques.default_name()


def technique_key_help() -> tuple:
    """(keys, label) of each registered technique that has keys, by its first key."""
    from wgpu_tex import techniques
    rows = [(t.keys, t.label or t.name) for t in techniques.registry().values() if t.keys]
    return tuple((" / ".join(keys), label) for keys, label in sorted(rows))


def key_help() -> str:
    rows = technique_key_help() + KEY_HELP
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {what}" for k, what in rows)


# -- rotation maths ------------------------------------------------------------------
def axis_angle_matrix(axis, degrees: float) -> np.ndarray:
    """3x3 rotation by ``degrees`` about ``axis`` (right-handed; Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64)
    n = np.linalg.norm(a)
    if n == 0.0 or degrees == 0.0:
        return np.eye(3)
    x, y, z = a / n
    t = np.radians(degrees)
    c, s = np.cos(t), np.sin(t)
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def euler_xyz_degrees(R: np.ndarray) -> tuple[float, float, float]:
    """Angles (rx, ry, rz) in degrees with ``camera.rotation_matrix(rx, ry, rz) == R``
    (R = Rz @ Ry @ Rx). At gimbal lock (ry = +-90) rz is taken as 0."""
    R = np.asarray(R, dtype=np.float64)
    sy = float(np.clip(-R[2, 0], -1.0, 1.0))
    ry = np.arcsin(sy)
    if np.hypot(R[0, 0], R[1, 0]) > 1e-9:
        rx = np.arctan2(R[2, 1], R[2, 2])
        rz = np.arctan2(R[1, 0], R[0, 0])
    else:  # cos(ry) = 0: only rx -+ rz is determined
        rz = 0.0
        rx = np.arctan2(R[0, 1] * sy, R[1, 1])
    return tuple(float(v) for v in np.degrees([rx, ry, rz]))


def orthonormalize(R: np.ndarray) -> np.ndarray:
    """The rotation nearest to R (keeps many small steps from drifting)."""
    u, _, vt = np.linalg.svd(R)
    M = u @ vt
    if np.linalg.det(M) < 0:
        u[:, -1] *= -1
        M = u @ vt
    return M


def arcball_point(x: float, y: float, width: float, height: float) -> np.ndarray:
    """Unit vector on the trackball for pointer (x, y) (pixels, y down). The ball fills the
    smaller window side; outside it the point continues on a hyperbolic sheet (Bell's
    trackball) so a drag never jumps."""
    s = max(min(width, height), 1.0) / 2.0
    px = (x - width / 2.0) / s
    py = (height / 2.0 - y) / s
    r2 = px * px + py * py
    pz = np.sqrt(1.0 - r2) if r2 <= 0.5 else 0.5 / np.sqrt(r2)
    v = np.array([px, py, pz])
    return v / np.linalg.norm(v)


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector a to unit vector b."""
    axis = np.cross(a, b)
    s = np.linalg.norm(axis)
    c = float(np.dot(a, b))
    if s < 1e-12:
        return np.eye(3)
    return axis_angle_matrix(axis, np.degrees(np.arctan2(s, c)))


@dataclass
class Trackball:
    """A drag in progress: the rotation at its start and the ball point it started on."""

    start_rotation: np.ndarray
    start_point: np.ndarray
    size: tuple

    def rotation_at(self, x: float, y: float) -> np.ndarray:
        p = arcball_point(x, y, *self.size)
        return orthonormalize(rotation_between(self.start_point, p) @ self.start_rotation)


# -- the state ------------------------------------------------------------------------
@dataclass
class ViewerState:
    """Everything the keys and the mouse change. ``wrap``/``filter`` are per technique
    (each technique keeps its own texture)."""

    technique: str = field(default_factory=_default_technique)   # the registry's default
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    zoom: float = 1.0
    speed: float = DEFAULT_SPEED
    running: bool = False
    wrap: dict = field(default_factory=dict)
    filter: dict = field(default_factory=dict)
    lookup: str = "reflect"
    light: bool = True
    projection: str = "perspective"
    drag: Trackball | None = None
    initial_rotation: np.ndarray | None = None
    initial_zoom: float | None = None
    # carve's cut planes, (nx, ny, nz, d) with unit n in the model's frame; the keys move
    # cuts[cut_index]; cut_box: the model's (lo, hi), set by apply()
    cuts: list = field(default_factory=list)
    cut_on: bool = False
    cut_index: int = 0
    cut_box: tuple | None = None

    def __post_init__(self):
        self.rotation = np.asarray(self.rotation, dtype=np.float64)
        if self.initial_rotation is None:
            self.initial_rotation = self.rotation.copy()
        if self.initial_zoom is None:
            self.initial_zoom = self.zoom

    # keys
    def handle_key(self, key: str, modifiers=()) -> str | None:
        """Apply ``key`` (a rendercanvas key name). Returns what happened: a state change
        ('technique', 'zoom', 'speed', 'running', 'wrap', 'filter', 'lookup', 'light',
        'projection', 'reset', 'cut'), a request for the window ('help', 'screenshot', 'quit'), or
        None for a key that does nothing."""
        if key in ("Escape",):
            return "quit"
        if key == "F12":
            return "screenshot"
        if key in (" ", "Space", "Spacebar"):
            self.running = not self.running
            return "running"
        if key in CUT_TURN_KEYS:
            return self.turn_cut(*CUT_TURN_KEYS[key])
        if len(key) != 1:
            return None
        k = key.lower()
        shift = "Shift" in modifiers
        keys = technique_keys()
        if k in keys and not (shift and k.isdigit()):
            self.technique = keys[k]
            return "technique"
        if k in ("+", "="):  # glfw reports '+' as Shift with '='
            return self.zoom_by(ZOOM_STEP)
        if k in ("-", "_"):
            return self.zoom_by(1.0 / ZOOM_STEP)
        if k in ("?", "h") or (k == "/" and shift):
            return "help"
        if k == "q":
            return "quit"
        if k == "f":
            self.speed *= SPEED_STEP
            return "speed"
        if k == "s":
            self.speed /= SPEED_STEP
            return "speed"
        if k == "w":
            cur = self.wrap.get(self.technique, "clamp")
            i = WRAP_CYCLE.index(cur) if cur in WRAP_CYCLE else -1
            self.wrap[self.technique] = WRAP_CYCLE[(i + 1) % len(WRAP_CYCLE)]
            return "wrap"
        if k == "n":
            cur = self.filter.get(self.technique, "linear")
            self.filter[self.technique] = "nearest" if cur == "linear" else "linear"
            return "filter"
        if k == "l":
            self.lookup = "normal" if self.lookup == "reflect" else "reflect"
            return "lookup"
        if k == "i":
            self.light = not self.light
            return "light"
        if k == "p":
            self.projection = "ortho" if self.projection == "perspective" else "perspective"
            return "projection"
        if k == "r":
            self.rotation = self.initial_rotation.copy()
            self.zoom = self.initial_zoom
            return "reset"
        if k == "c":
            return self.toggle_cut()
        if k in ("[", "]"):
            return self.move_cut(1.0 if k == "]" else -1.0)
        if k == "v" and self.cut_on:
            self.cut_index = (self.cut_index + 1) % len(self.cuts)
            return "cut"
        return None

    # cuts
    def _box(self):
        if self.cut_box is None:
            return np.full(3, -1.0), np.full(3, 1.0)
        return (np.asarray(b, dtype=np.float64) for b in self.cut_box)

    def toggle_cut(self) -> str:
        self.cut_on = not self.cut_on
        if self.cut_on and not self.cuts:
            lo, hi = self._box()
            self.cuts = [(0.0, 0.0, 1.0, float((lo[2] + hi[2]) / 2))]
        self.cut_index = min(self.cut_index, max(len(self.cuts) - 1, 0))
        return "cut"

    def move_cut(self, sign: float) -> str | None:
        if not self.cut_on:
            return None
        lo, hi = self._box()
        nx, ny, nz, d = self.cuts[self.cut_index]
        self.cuts[self.cut_index] = (nx, ny, nz, d + sign * CUT_STEP * float(np.max(hi - lo)))
        return "cut"

    def turn_cut(self, axis, sign: float) -> str | None:
        """Turn the current plane's normal about a view axis (the model's rotation taken
        into account), pivoting on the plane's point nearest the box centre."""
        if not self.cut_on:
            return None
        lo, hi = self._box()
        centre = (lo + hi) / 2
        plane = self.cuts[self.cut_index]
        n, d = np.asarray(plane[:3], dtype=np.float64), float(plane[3])
        pivot = centre - (n @ centre - d) * n
        R = self.rotation
        turned = R.T @ axis_angle_matrix(axis, sign * CUT_TURN) @ R @ n
        turned /= np.linalg.norm(turned)
        self.cuts[self.cut_index] = (*(float(v) for v in turned), float(turned @ pivot))
        return "cut"

    def zoom_by(self, factor: float) -> str:
        self.zoom = float(np.clip(self.zoom * factor, *ZOOM_RANGE))
        return "zoom"

    def wheel(self, dy: float) -> str:
        """rendercanvas wheel ``dy`` (100 per notch, positive = scrolled down = zoom out)."""
        return self.zoom_by(WHEEL_STEP ** (-dy / 100.0))

    # pointer
    def begin_drag(self, x: float, y: float, size) -> None:
        self.drag = Trackball(self.rotation.copy(), arcball_point(x, y, *size), tuple(size))

    def drag_to(self, x: float, y: float) -> bool:
        if self.drag is None:
            return False
        self.rotation = self.drag.rotation_at(x, y)
        return True

    def end_drag(self, x: float | None = None, y: float | None = None) -> None:
        if self.drag is not None and x is not None:
            self.drag_to(x, y)
        self.drag = None

    # time
    def advance(self, dt: float) -> bool:
        """Spin about the world y axis for ``dt`` seconds when running; True if it moved."""
        if not self.running or dt <= 0:
            return False
        self.rotation = orthonormalize(axis_angle_matrix((0, 1, 0), self.speed * dt) @ self.rotation)
        return True

    def describe(self, what: str) -> str:
        """One line for a change, e.g. 'zoom 1.25'."""
        t = self.technique
        values = {"technique": t, "zoom": f"{self.zoom:.3g}", "speed": f"{self.speed:.3g} deg/s",
                  "running": "running" if self.running else "stopped",
                  "wrap": f"{t}: {self.wrap.get(t, '?')}", "filter": f"{t}: {self.filter.get(t, '?')}",
                  "lookup": self.lookup, "light": "on" if self.light else "off",
                  "projection": self.projection, "reset": "rotation and zoom",
                  "cut": self._describe_cut()}
        return f"{what}: {values[what]}" if what in values else what

    def _describe_cut(self) -> str:
        if not self.cut_on:
            return "off"
        nx, ny, nz, d = self.cuts[self.cut_index]
        return (f"plane {self.cut_index + 1} of {len(self.cuts)}: n ({nx:.3g}, {ny:.3g}, "
                f"{nz:.3g}), d {d:.4g}")

    # into a scene
    def apply(self, scene, obj, parts=None) -> None:
        """Write the state into ``scene`` (drawing only ``obj``, or the ``parts`` of one
        model: ``obj`` and the objects drawn with it) and into each object drawn."""
        scene.objects = list(parts) if parts else [obj]
        scene.zoom = self.zoom
        scene.projection = self.projection
        scene.light.enabled = self.light
        for part in scene.objects:
            self._apply_object(part)

    def _apply_object(self, obj) -> None:
        pre = getattr(obj, "pre_rotation", None)    # the up turn (--up) comes first
        if pre is None:
            obj.rotation = euler_xyz_degrees(self.rotation)
        else:
            from wgpu_tex.scene.camera import rotation_matrix
            obj.rotation = euler_xyz_degrees(self.rotation @ rotation_matrix(*pre))
        from wgpu_tex import techniques
        tech = techniques.get(obj.technique)
        if tech.accepts("lookup"):
            obj.params["lookup"] = self.lookup
        if tech.accepts("cuts"):
            if self.cut_box is None and obj.mesh is not None:
                from wgpu_tex.scene.geometry import bounding_box
                self.cut_box = bounding_box(obj.mesh)
            obj.params.pop("cuts", None)
            if self.cut_on and self.cuts:
                obj.params["cuts"] = tuple(tuple(float(v) for v in c) for c in self.cuts)
        tex = obj.texture
        if tex is not None:
            want_wrap = self.wrap.setdefault(obj.technique, tex.wrap)
            want_filter = self.filter.setdefault(obj.technique, tex.filter)
            if tex.wrap != want_wrap:
                tex.set_wrap(want_wrap)
            if tex.filter != want_filter:
                tex.set_filter(want_filter)
