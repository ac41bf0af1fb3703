"""Scenes as plain data: objects (technique, mesh or generator parameters, texture,
rotation, placement) plus camera, lighting and output settings."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wgpu_tex.errors import BadInputError
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.scene.textures import Texture


@dataclass
class Light:
    """A directional light (no attenuation) and the Phong terms it lights with.

    ``direction`` points toward the light in the camera's frame (x right, y up, z toward
    the viewer; the default is above the scene, as the course has it). ``ambient``,
    ``diffuse`` and ``specular`` are a grey level or an (R, G, B) colour, each >= 0;
    ``shininess`` is the specular exponent, >= 0. Checked when made: a zero or non-finite
    direction, negative or non-finite terms are refused, naming the field."""

    direction: tuple[float, float, float] = (0.3, 1.0, 0.6)
    ambient: float | tuple[float, float, float] = 0.25
    diffuse: float | tuple[float, float, float] = 0.65
    specular: float | tuple[float, float, float] = 0.35
    shininess: float = 32.0
    enabled: bool = True

    def __post_init__(self):
        self.unit_direction()
        for name in ("ambient", "diffuse", "specular"):
            self.rgb(name)
        s = self.shininess
        if isinstance(s, bool) or not isinstance(s, (int, float, np.floating, np.integer)) \
                or not (np.isfinite(s) and s >= 0):
            raise BadInputError(f"light shininess must be a finite number >= 0, got {s!r}")

    def unit_direction(self) -> np.ndarray:
        try:
            d = np.asarray(self.direction, dtype=np.float64).reshape(3)
        except (TypeError, ValueError):
            raise BadInputError(f"light direction must be three numbers, got "
                                f"{self.direction!r}") from None
        n = float(np.sqrt(np.sum(d * d))) if np.all(np.isfinite(d)) else np.nan
        if not np.isfinite(n) or n == 0 or np.max(np.abs(d)) > 1e150:
            raise BadInputError(f"light direction must be a finite non-zero vector, got "
                                f"{self.direction!r}")
        return d / n

    def rgb(self, name: str) -> np.ndarray:
        """The ``ambient``, ``diffuse`` or ``specular`` term as an RGB triple (float64)."""
        value = getattr(self, name)
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            arr = np.array([np.nan])
        if arr.ndim == 0:
            arr = np.repeat(arr, 3)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise BadInputError(f"light {name} must be a grey level or R,G,B, each finite and "
                                f">= 0, got {value!r}")
        return arr


def _finite(value, name: str, count: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(count)
    except (TypeError, ValueError):
        raise BadInputError(f"camera {name} takes {count} numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)) or np.max(np.abs(arr)) > 1e150:
        raise BadInputError(f"camera {name} must be finite, got {value!r}")
    return arr


@dataclass
class CameraSpec:
    """Where the camera is, when not the course's (on +z, looking at the scene's centre).

    ``view``: (azimuth, elevation) in degrees about the centre: azimuth turns the camera
    from +z toward +x, elevation lifts it toward +y. ``look_at``: (eye, target, up) in
    world coordinates, for full control. ``distance``: eye to centre (with ``view``);
    None fits the scene, as does the default. ``radius``: the radius to frame, instead of
    the objects' bounding spheres (``fit``). Whatever the view, the world is shown in the
    camera's frame: the light direction is given in it, and a mirror's environment stays
    fixed to the camera (the course's convention)."""

    view: tuple[float, float] | None = None
    look_at: tuple[tuple[float, float, float], tuple[float, float, float],
                   tuple[float, float, float]] | None = None
    distance: float | None = None
    radius: float | None = None

    def __post_init__(self):
        if self.view is not None and self.look_at is not None:
            raise BadInputError("camera: give view (azimuth, elevation) or look_at, not both")
        if self.look_at is not None and self.distance is not None:
            raise BadInputError("camera: look_at fixes the distance; leave distance unset")
        if self.view is not None:
            self.view = tuple(_finite(self.view, "view (azimuth, elevation)", 2))
        if self.look_at is not None:
            try:
                eye, target, up = self.look_at
            except (TypeError, ValueError):
                raise BadInputError(f"camera look_at takes (eye, target, up), got "
                                    f"{self.look_at!r}") from None
            eye, target, up = (_finite(v, f"look_at {n}", 3)
                               for v, n in ((eye, "eye"), (target, "target"), (up, "up")))
            if not np.linalg.norm(eye - target) > 0:
                raise BadInputError("camera look_at: the eye and the target coincide")
            if not np.linalg.norm(up) > 0:
                raise BadInputError("camera look_at: the up vector is zero")
            self.look_at = (tuple(eye), tuple(target), tuple(up))
        for name in ("distance", "radius"):
            v = getattr(self, name)
            if v is not None:
                v = float(_finite(v, name, 1)[0])
                if not v > 0:
                    raise BadInputError(f"camera {name} must be > 0, got {v!r}")
                setattr(self, name, v)

    def transform(self):
        """(R, t): world -> the camera-aligned world the renderer draws in (camera on +z
        looking at the origin, y up), p' = R p + t; None for the course's camera."""
        from wgpu_tex.scene.camera import look_at
        if self.look_at is not None:
            eye, target, up = (np.asarray(v) for v in self.look_at)
            R = look_at(eye, target, up)[:3, :3]
            return R, -R @ target
        if self.view is not None:
            az, el = np.radians(self.view)
            direction = np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
            return look_at(direction, np.zeros(3), (0.0, 1.0, 0.0))[:3, :3], np.zeros(3)
        return None

    def eye_distance(self) -> float | None:
        """The eye's distance from the origin of the camera-aligned world, when fixed."""
        if self.look_at is not None:
            eye, target, _ = (np.asarray(v) for v in self.look_at)
            return float(np.linalg.norm(eye - target))
        return self.distance


@dataclass(eq=False)
class SceneObject:
    """One object. ``mesh`` is None for generated geometry (the torus); ``texture`` None
    means the technique's built-in default; ``params`` holds technique options (mirror
    ``lookup``, torus ``radii``/``segments``/``tiles``). ``scale`` and ``offset`` place
    the object (centred on its bounding box) in a scene with several objects.
    ``pre_rotation``: the turn (Euler angles, degrees) that puts the model's up axis on
    +y (:mod:`wgpu_tex.scene.orient`; None: none), already included in ``rotation``
    (``rotation`` = ``rotate`` after ``pre_rotation``): code that sets a new ``rotate``
    composes it again with :func:`wgpu_tex.scene.orient.compose`."""

    technique: str
    mesh: Mesh | None = None
    texture: Texture | None = None
    rotation: tuple = (0.0, 0.0, 0.0)
    offset: tuple = (0.0, 0.0, 0.0)
    scale: float = 1.0
    params: dict = field(default_factory=dict)
    visible: bool = True
    pre_rotation: tuple | None = None

    def __post_init__(self):
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise BadInputError(f"object scale must be positive and finite, got {self.scale}")


#: how the default camera frames the scene: ``sphere`` (the objects' bounding spheres:
#: the same distance whatever the rotation) or ``box`` (their rotated bounding boxes,
#: projected: tight, the largest in the frame)
FITS = ("sphere", "box")

#: the quality settings: the k of selective shading each asks for (``Scene.selective``;
#: wgpu_tex.graph.reshade): ``fast``, one shading sample per pixel (and primitive, with
#: MSAA); ``selective``, the pixels the frame under-sampled shaded again at 2 x 2
#: sub-pixel positions; ``selective4`` at 4 x 4 (measured in bench/selective.md)
QUALITIES = {"fast": 0, "selective": 2, "selective4": 4}


@dataclass(eq=False)
class Scene:
    objects: list = field(default_factory=list)
    size: tuple = (512, 512)
    projection: str = "perspective"
    fovy: float = 40.0
    zoom: float = 1.0
    background: tuple = (0.1, 0.1, 0.12)
    light: Light = field(default_factory=Light)
    msaa: int = 4
    camera: CameraSpec | None = None
    fit: str = "sphere"
    # draw only these pixels (x0, y0, width, height; row 0 at the top) of the size x size
    # image, into a target of the tile's size (wgpu_tex.apps.tiles); None: all of it
    tile: tuple | None = None
    # selective shading (wgpu_tex.graph.reshade): 0 off, else the k of the k x k
    # sub-pixel positions the marked pixels are shaded again at; the marking thresholds
    # (8-bit levels: MSAA samples' spread, the colour's departure from its neighbours')
    selective: int = 0
    selective_levels: tuple = (2.0, 1.5)

    def __post_init__(self):
        if self.selective not in (0, 2, 3, 4):
            raise BadInputError(f"selective must be 0 (off), 2, 3 or 4, got {self.selective!r}")
        if self.fit not in FITS:
            raise BadInputError(f"fit must be one of {', '.join(FITS)}, got {self.fit!r}")
        w, h = self.size
        if not (isinstance(w, (int, np.integer)) and isinstance(h, (int, np.integer)) and w > 0 and h > 0):
            raise BadInputError(f"image size must be positive integers, got {self.size}")
        if self.msaa not in (1, 4):
            raise BadInputError(f"msaa must be 1 or 4 (WebGPU supports these), got {self.msaa}")
        bg = tuple(float(c) for c in self.background)
        if len(bg) != 3 or not all(0.0 <= c <= 1.0 for c in bg):
            raise BadInputError(f"background must be three values in [0, 1], got {self.background}")
        self.background = bg
