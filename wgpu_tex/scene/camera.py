"""Camera and model transforms (float64 numpy, column vectors: clip = P @ V @ M @ p).

Conventions, fixed once for the GPU path and the CPU reference alike:
- right-handed world, y up; the camera looks down -z of its view space;
- WebGPU clip space: x, y in [-1, 1] (y up), depth z in [0, 1];
- image row 0 is the top of the picture (NDC y = +1);
- the scene is re-centred: the model's bounding-box centre is the world origin, so the
  float32 data sent to the GPU never carries a large offset;
- model rotation ``(rx, ry, rz)`` in degrees is applied about x first, then y, then z.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wgpu_tex.errors import BadInputError


# the farthest eye, in bounding radii: beyond it near and far round together in float32
MAX_DISTANCE_RATIO = 1e9

def rotation_matrix(rx: float = 0.0, ry: float = 0.0, rz: float = 0.0) -> np.ndarray:
    """3x3 rotation: Rz @ Ry @ Rx, angles in degrees."""
    ax, ay, az = np.radians([rx, ry, rz])
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """4x4 view matrix. A degenerate up vector (parallel to the view direction) is replaced
    by the world axis least aligned with the view direction."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    f = target - eye
    fl = np.linalg.norm(f)
    if not np.isfinite(fl) or fl == 0.0:
        raise BadInputError("camera eye and target coincide", position="camera")
    f = f / fl
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-9 * max(np.linalg.norm(up), 1e-300):
        axis = np.eye(3)[np.argmin(np.abs(f))]
        s = np.cross(f, axis)
    # an up vector nearly parallel to f leaves s with a rounding error along f that is
    # large relative to its length: remove it (Gram-Schmidt) before normalising
    s = s - f * (s @ f)
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    V = np.eye(4)
    V[0, :3], V[1, :3], V[2, :3] = s, u, -f
    V[:3, 3] = -V[:3, :3] @ eye
    return V


def perspective(fovy_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """WebGPU perspective projection (depth 0 at near, 1 at far)."""
    f = 1.0 / np.tan(np.radians(fovy_deg) / 2.0)
    P = np.zeros((4, 4))
    P[0, 0] = f / aspect
    P[1, 1] = f
    P[2, 2] = far / (near - far)
    P[2, 3] = near * far / (near - far)
    P[3, 2] = -1.0
    return P


def orthographic(half_w: float, half_h: float, near: float, far: float) -> np.ndarray:
    """WebGPU orthographic projection of the view box [-hw, hw] x [-hh, hh] x [-far, -near]."""
    P = np.eye(4)
    P[0, 0] = 1.0 / half_w
    P[1, 1] = 1.0 / half_h
    P[2, 2] = 1.0 / (near - far)
    P[2, 3] = near / (near - far)
    return P


@dataclass
class Camera:
    """A camera framing a sphere of ``radius`` around the origin (near and far planes
    enclose it); ``frame`` (default: the radius) is the half-height the view must show.

    ``zoom`` > 1 moves closer (perspective) or narrows the view (ortho)."""

    radius: float = 1.0
    projection: str = "perspective"  # or "ortho"
    fovy: float = 40.0
    zoom: float = 1.0
    margin: float = 1.05
    aspect: float = 1.0
    frame: float | None = None   # half-height to fit in view (default: radius)
    eye_distance: float | None = None   # fixed eye distance (before zoom); None: fit
    # a tile of the image: NDC (sx, sy, tx, ty), x' = sx x + tx (tile_window); None: whole
    window: tuple | None = None

    def __post_init__(self):
        if self.projection not in ("perspective", "ortho"):
            raise BadInputError(f"projection must be 'perspective' or 'ortho', not {self.projection!r}")
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise BadInputError(f"camera radius must be positive and finite, got {self.radius}")
        if not (np.isfinite(self.zoom) and self.zoom > 0):
            raise BadInputError(f"zoom must be positive and finite, got {self.zoom}")
        if not (0.1 <= self.fovy <= 170.0):
            raise BadInputError(f"field of view must be in [0.1, 170] degrees, got {self.fovy}")
        if self.eye_distance is not None and not (
                self.eye_distance / self.zoom <= MAX_DISTANCE_RATIO * self.radius):
            raise BadInputError(
                f"the camera is {self.eye_distance / self.zoom:.3g} from the centre, more than "
                f"{MAX_DISTANCE_RATIO:g} times the scene's radius {self.radius:.3g}: its depth "
                "range would round away (a smaller --distance, or --zoom for a smaller image "
                "of the model)")

    @property
    def frame_radius(self) -> float:
        return self.radius if self.frame is None else self.frame

    @property
    def distance(self) -> float:
        """Eye distance from the origin along +z."""
        if self.eye_distance is not None:
            return self.eye_distance / self.zoom
        if self.projection == "ortho":
            return 3.0 * self.radius * self.margin
        d = self.frame_radius * self.margin / np.sin(np.radians(self.fovy) / 2.0)
        return max(d / self.zoom, self.radius * 1.001)

    @property
    def eye(self) -> np.ndarray:
        return np.array([0.0, 0.0, self.distance])

    def view(self) -> np.ndarray:
        """``look_at(eye, origin)`` in closed form: the eye sits on +z looking down -z with
        y up, so the view is a translation by -distance along z (called several times a
        frame; look_at's numpy calls cost more)."""
        V = np.eye(4)
        V[2, 3] = -self.distance
        return V

    def near_far(self) -> tuple[float, float]:
        d, r = self.distance, self.radius
        far = d + 1.5 * r
        near = max(d - 1.5 * r, far * 1e-4)
        return near, far

    def proj(self) -> np.ndarray:
        near, far = self.near_far()
        if self.projection == "ortho":
            hh = self.frame_radius * self.margin / self.zoom
            P = orthographic(hh * self.aspect, hh, near, far)
        else:
            P = perspective(self.fovy, self.aspect, near, far)
        if self.window is not None:
            sx, sy, tx, ty = self.window
            W = np.eye(4)
            W[0, 0], W[1, 1], W[0, 3], W[1, 3] = sx, sy, tx, ty
            P = W @ P
        return P

    def view_proj(self) -> np.ndarray:
        return self.proj() @ self.view()

    def ray(self, ndc_x: np.ndarray, ndc_y: np.ndarray):
        """World-space rays (origins, unit directions) through NDC points: used by the CPU
        reference so both paths share one camera definition."""
        ndc_x, ndc_y = np.broadcast_arrays(np.asarray(ndc_x, float), np.asarray(ndc_y, float))
        inv = np.linalg.inv(self.view_proj())
        pts = np.stack([ndc_x, ndc_y, np.zeros_like(ndc_x), np.ones_like(ndc_x)], -1)
        far = pts.copy()
        far[..., 2] = 1.0
        a = pts @ inv.T
        b = far @ inv.T
        a = a[..., :3] / a[..., 3:]
        b = b[..., :3] / b[..., 3:]
        d = b - a
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        return a, d


def tile_window(size, tile) -> tuple[float, float, float, float]:
    """The NDC scale and offset (sx, sy, tx, ty) that draw the pixels ``tile`` = (x0, y0,
    tw, th) (row 0 at the top) of an image of ``size`` (W, H) into a tw x th target:
    x' = sx x + tx, y' = sy y + ty, with sx = W / tw, sy = H / th."""
    W, H = (int(v) for v in size)
    x0, y0, tw, th = (int(v) for v in tile)
    sx, sy = W / tw, H / th
    return (sx, sy, sx - 1.0 - 2.0 * x0 / tw, 1.0 - sy + 2.0 * y0 / th)


def pixels_per_unit(camera, height: int, centre=(0.0, 0.0, 0.0), radius: float = 0.0) -> float:
    """Screen pixels per world unit for an object of bounding ``radius`` at ``centre``
    seen by ``camera`` in an image ``height`` pixels
    tall: for perspective H / (2 z tan(fovy / 2)) at the nearest depth z the object can
    reach (its centre's distance minus ``radius``, at least the near plane), for ortho
    H / (2 half-height)."""
    if camera.projection == "ortho":
        return height / (2.0 * camera.frame_radius * camera.margin / camera.zoom)
    c = np.asarray(centre, dtype=np.float64)
    z = float(np.linalg.norm(camera.eye - c)) - float(radius)
    z = max(z, camera.near_far()[0])
    return height / (2.0 * z * math.tan(math.radians(camera.fovy) / 2.0))


def pixel_ndc(width: int, height: int):
    """NDC coordinates of pixel centres, shape (H, W); row 0 is the top."""
    x = (np.arange(width) + 0.5) / width * 2.0 - 1.0
    y = 1.0 - (np.arange(height) + 0.5) / height * 2.0
    return np.meshgrid(x, y)
