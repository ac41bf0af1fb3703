"""The view step: everything a frame derives from the scene before the graph runs.

One pure function, :func:`frame_view`: each visible object's framing radius (its bounding
sphere about its centre: the prepared mesh's, or the technique's ``bounding_radius`` for
generated geometry), the camera that frames them all, and per object the screen pixels per
object-space unit at its nearest depth (what automatic tessellation sizes its grid from).
The graph's passes read these; nothing here touches the GPU.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wgpu_tex import techniques
from wgpu_tex.errors import BadInputError
from wgpu_tex.scene import geometry
from wgpu_tex.scene.camera import Camera, pixels_per_unit


@dataclass(frozen=True)
class ObjectView:
    """One object as the frame sees it: its framing radius before its scale, and screen
    pixels per object-space unit (scale included) at its nearest possible depth."""

    radius: float
    pixels_per_unit: float


@dataclass(frozen=True)
class FrameView:
    camera: Camera
    objects: tuple          # ObjectView per scene object; None for a hidden one


def object_radius(obj) -> float:
    """The framing radius of ``obj`` before its scale."""
    tech = techniques.get(obj.technique)
    if tech.compute is not None:
        return float(tech.compute.bounding_radius(obj.params))
    if obj.mesh is None:
        raise BadInputError(f"a {obj.technique} object needs a mesh, and has none")
    return float(geometry.prepared(obj.mesh).radius)


def camera_for(scene, radius: float, extent=None) -> Camera:
    """The camera for ``scene``: encloses a sphere of ``radius``; fits ``extent``
    (half-width, half-height of what is drawn; default: the sphere) in the view."""
    w, h = scene.size
    ex, ey = extent if extent is not None else (radius, radius)
    return Camera(radius=radius, projection=scene.projection, fovy=scene.fovy,
                  zoom=scene.zoom, aspect=w / h, frame=max(ey, ex * h / w))


def frame_view(scene) -> FrameView:
    """The camera framing every visible object of ``scene``, and each object's view."""
    radii = [object_radius(o) if o.visible else None for o in scene.objects]
    radius, ext = 0.0, np.zeros(2)
    for obj, r0 in zip(scene.objects, radii):
        if r0 is None:
            continue
        r = r0 * float(obj.scale)
        radius = max(radius, r + float(np.linalg.norm(obj.offset)))
        ext = np.maximum(ext, np.abs(np.asarray(obj.offset, float)[:2]) + r)
    drawn = any(r is not None for r in radii)
    cam = camera_for(scene, radius, tuple(ext)) if drawn else camera_for(scene, 1.0)
    views = []
    gcam, _ = geometry.gpu_space(cam, ())     # scale-free (exact powers of two)
    w = cam.radius / gcam.radius
    for obj, r0 in zip(scene.objects, radii):
        if r0 is None:
            views.append(None)
            continue
        s = float(obj.scale)
        off = tuple(float(c) / w for c in obj.offset)
        ppu = s * pixels_per_unit(gcam, scene.size[1], off, r0 * s / w) / w
        views.append(ObjectView(radius=r0, pixels_per_unit=ppu))
    return FrameView(camera=cam, objects=tuple(views))
