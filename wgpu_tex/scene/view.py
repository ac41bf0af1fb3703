"""The view step: everything a frame derives from the scene before the graph runs.

One pure function, :func:`frame_view`: each visible object's placement in the
camera-aligned world the renderer draws in (its rotation and offset, composed with the
scene's :class:`~wgpu_tex.scene.objects.CameraSpec` when it has one), its framing radius
(its bounding sphere about its centre: the prepared mesh's, or the technique's
``bounding_radius`` for generated geometry), the camera that frames them all, and per
object the screen pixels per object-space unit at its nearest depth (what automatic
tessellation sizes its grid from).
The graph's passes read these; nothing here touches the GPU.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wgpu_tex import techniques
from wgpu_tex.errors import BadInputError
from wgpu_tex.scene import geometry
from wgpu_tex.scene.camera import Camera, pixels_per_unit, rotation_matrix, tile_window


@dataclass(frozen=True, eq=False)
class ObjectView:
    """One object as the GPU draws it: its rotation (3x3), offset and scale in the GPU's
    camera-aligned world (the scale includes its mesh's upload unit); its framing radius
    before its scale, model units; and screen pixels per object-space unit (scale
    included) at its nearest possible depth."""

    rotation: np.ndarray
    offset: np.ndarray
    scale: float
    radius: float
    pixels_per_unit: float
    # its surface closed (Technique.surface_closed) and its bounding sphere wholly beyond
    # the near plane: no back face can show, so the draw culls them (images unchanged)
    cull_back_faces: bool = False


@dataclass(frozen=True)
class FrameView:
    """``camera`` frames the scene in world units; ``gpu_camera`` is the same camera in
    the GPU's world, which is the world divided by ``unit`` (a power of two near the
    camera's radius: exact, so ordinary scenes are unchanged, and any finite extent from
    1e-300 to 1e300 reaches float32 near 1)."""

    camera: Camera
    objects: tuple          # ObjectView per scene object; None for a hidden one
    gpu_camera: Camera = None
    unit: float = 1.0


def gpu_camera(cam: Camera) -> Camera:
    """``cam`` in the GPU's world: lengths divided by a power of two near its radius."""
    from dataclasses import replace
    w = geometry.pow2_near(cam.radius)
    return replace(cam, radius=cam.radius / w,
                   frame=None if cam.frame is None else cam.frame / w,
                   eye_distance=None if cam.eye_distance is None else cam.eye_distance / w)


def object_unit(obj) -> float:
    """Model units per uploaded unit of ``obj``'s geometry (its prepared mesh's power of
    two; 1 for generated geometry)."""
    tech = techniques.get(obj.technique)
    if tech.compute is not None or obj.mesh is None:
        return 1.0
    return float(geometry.prepared(obj.mesh).unit)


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
    (half-width, half-height of what is drawn; default: the sphere) in the view, or the
    scene camera's explicit ``radius``; its distance fixed where the scene camera fixes it."""
    w, h = scene.size
    ex, ey = extent if extent is not None else (radius, radius)
    frame = max(ey, ex * h / w)
    spec = getattr(scene, "camera", None)
    eye_distance = None
    if spec is not None:
        if spec.radius is not None:
            frame = spec.radius
            radius = max(radius, spec.radius)
        eye_distance = spec.eye_distance()
    return Camera(radius=radius, projection=scene.projection, fovy=scene.fovy,
                  zoom=scene.zoom, aspect=w / h, frame=frame, eye_distance=eye_distance)


def object_corners(obj, radius: float, place) -> np.ndarray:
    """The 8 corners (8, 3) of ``obj``'s bounding box in the camera-aligned world, placed
    by ``place`` (rotation, offset) and scaled: its mesh's box about the box centre (the
    point the renderer centres), or the cube about its bounding sphere of ``radius`` for
    generated geometry."""
    rot, offset = place
    tech = techniques.get(obj.technique)
    if tech.compute is None and obj.mesh is not None:
        pm = geometry.prepared(obj.mesh)
        half = (np.asarray(pm.hi, np.float64) - np.asarray(pm.lo, np.float64)) / 2
    else:
        half = np.full(3, float(radius))
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)],
                     np.float64)
    return (signs * half * float(obj.scale)) @ rot.T + offset


def box_fit(cam: Camera, scene, corners) -> Camera:
    """``cam`` moved (perspective) or narrowed (ortho) so that the projected ``corners``
    (a list of (8, 3) arrays: the objects' rotated bounding boxes) just fit the view,
    with the camera's margin (5 %) on the tighter side: ``fit="box"``. Perspective: the
    nearest eye distance d at which every corner (x, y, z) has |y| * margin <=
    (d - z) tan(fovy / 2) and |x| * margin <= (d - z) tan(fovy / 2) * aspect; ortho: the
    half-height max(|y|, |x| / aspect). The near and far planes still enclose the
    bounding sphere; an explicit ``radius`` or a fixed distance of the scene camera
    (CameraSpec) is kept as it is."""
    from dataclasses import replace
    spec = getattr(scene, "camera", None)
    if spec is not None and spec.radius is not None:
        return cam
    pts = np.concatenate(corners)
    ax = np.abs(pts[:, 0]) / cam.aspect
    ay = np.abs(pts[:, 1])
    if cam.projection == "ortho":
        return replace(cam, frame=float(max(ax.max(), ay.max())) or cam.frame_radius)
    if cam.eye_distance is not None:
        return cam
    t = np.tan(np.radians(cam.fovy) / 2.0)
    d = float(np.max(pts[:, 2] + cam.margin * np.maximum(ax, ay) / t))
    return replace(cam, eye_distance=max(d, cam.radius * 1e-6))


def placement(obj, transform=None) -> tuple[np.ndarray, np.ndarray]:
    """``obj``'s rotation and offset in the camera-aligned world (``transform``: the scene
    camera's (R, t), or None)."""
    rot = rotation_matrix(*obj.rotation)
    offset = np.asarray(obj.offset, dtype=np.float64)
    if transform is None:
        return rot, offset
    R, t = transform
    return R @ rot, R @ offset + t


def _outside(cam: Camera, centre, radius: float) -> bool:
    """Whether the sphere (``centre``, ``radius``, GPU units) lies wholly beyond ``cam``'s
    near plane (a clipped closed surface shows its inside), with 1 % to spare."""
    near = cam.near_far()[0]
    return bool(cam.distance - float(centre[2]) - 1.01 * radius > near)


def frame_view(scene) -> FrameView:
    """The camera framing every visible object of ``scene``, and each object's view."""
    spec = getattr(scene, "camera", None)
    transform = spec.transform() if spec is not None else None
    radii = [object_radius(o) if o.visible else None for o in scene.objects]
    places = [placement(o, transform) for o in scene.objects]
    radius, ext = 0.0, np.zeros(2)
    for obj, r0, (_, offset) in zip(scene.objects, radii, places):
        if r0 is None:
            continue
        r = r0 * float(obj.scale)
        radius = max(radius, r + float(np.linalg.norm(offset)))
        ext = np.maximum(ext, np.abs(offset[:2]) + r)
    drawn = any(r is not None for r in radii)
    cam = camera_for(scene, radius, tuple(ext)) if drawn else camera_for(scene, 1.0)
    if drawn and getattr(scene, "fit", "sphere") == "box":
        cam = box_fit(cam, scene, [object_corners(o, r0, place) for o, r0, place
                                   in zip(scene.objects, radii, places) if r0 is not None])
    tile = getattr(scene, "tile", None)
    if tile is not None:        # the same camera, its projection narrowed to the tile
        from dataclasses import replace
        cam = replace(cam, window=tile_window(scene.size, tile))
    views = []
    gcam = gpu_camera(cam)
    w = cam.radius / gcam.radius               # world units per GPU unit (a power of two)
    for obj, r0, (rot, offset) in zip(scene.objects, radii, places):
        if r0 is None:
            views.append(None)
            continue
        s = float(obj.scale)
        ppu = s * pixels_per_unit(gcam, scene.size[1], offset / w, r0 * s / w) / w
        views.append(ObjectView(rotation=rot, offset=offset / w,
                                scale=s * object_unit(obj) / w, radius=r0, pixels_per_unit=ppu,
                                cull_back_faces=_outside(gcam, offset / w, r0 * s / w)
                                and techniques.get(obj.technique).surface_closed(obj.params, obj.mesh)))
    return FrameView(camera=cam, objects=tuple(views), gpu_camera=gcam, unit=w)
