"""Each image's camera, for datasets (pose estimation, NeRF, Gaussian splatting): its
intrinsics and its pose in the model FILE's own frame, whatever ``rotate``, ``up``, the
orbit / look-at camera or the framing did.

The renderer draws in a camera-aligned world (the eye on +z looking down -z, y up: see
:mod:`wgpu_tex.scene.camera` and :mod:`wgpu_tex.scene.view`); it puts the model there
with its *model matrix*: the mesh's bounding-box centre ``c`` moved to the origin, the
object's scale ``s``, its rotation ``R`` (``--rotate`` after the ``--up`` turn, then the
orbit / look-at turn) and offset ``o``::

    model_to_world = [[s R, o - s R c], [0, 0, 0, 1]]      (model file -> renderer world)
    view           = translation by -distance along z       (renderer world -> OpenGL eye)

so the pose of the camera in the model's own frame, OpenCV convention (x right, y down, z
forward), is ``world_to_camera = diag(1, -1, -1, 1) @ view @ model_to_world``, and the
same pose as OpenGL / nerfstudio want it (x right, y up, z backward, camera to world) is
``camera_to_world_gl = inv(view @ model_to_world)``. The "world" of a pose is the model
file's frame: a depth pixel reprojected with ``K`` and ``world_to_camera`` lands on the
mesh as stored in the file. With an object ``scale`` other than 1 (scene files) the pose
is a similarity, not a rigid motion (camera units are the renderer's world units).

Pixels: the top-left corner of the image is (0, 0) and pixel (column i, row j) has its
centre at (i + 0.5, j + 0.5), as in COLMAP, nerfstudio and instant-ngp; ``cx = W / 2``,
``cy = H / 2``. (OpenCV's own functions put pixel centres at integers: subtract 0.5 from
``cx`` and ``cy`` for them.) A camera-space point (OpenCV) X, Y, Z projects to
``u = fx X / Z + cx``, ``v = fy Y / Z + cy`` (perspective) or ``u = s X + cx``,
``v = s Y + cy`` (orthographic, ``ortho_scale`` s pixels per unit). ``--depth`` is Z.

:func:`camera_of` gives the dict; :func:`transforms` and :func:`write_transforms` make a
batch's ``transforms.json`` (the layout nerfstudio and instant-ngp read).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from wgpu_tex.errors import BadInputError

#: OpenGL eye space (x right, y up, z backward) -> OpenCV camera space (x right, y down,
#: z forward), and back (its own inverse)
CV_FROM_GL = np.diag([1.0, -1.0, -1.0, 1.0])

#: what the camera dict says about its conventions (kept in every file)
CONVENTIONS = {
    "world": "the model file's own coordinates (before centring, --rotate, --up, --view)",
    "world_to_camera": "4x4, model file -> camera, OpenCV axes (x right, y down, z forward)",
    "camera_to_world_gl": "4x4, camera -> model file, OpenGL axes (x right, y up, z back)",
    "model_to_world": "4x4, model file -> the renderer's camera-aligned world (centring, "
                      "scale, rotation, orbit); view @ model_to_world = "
                      "diag(1,-1,-1,1) @ world_to_camera",
    "view": "4x4, the renderer's world -> OpenGL eye space",
    "pixels": "top-left image corner (0, 0); pixel (i, j) centred at (i + 0.5, j + 0.5)",
    "depth": "--depth is the camera-space Z (OpenCV), along the view axis",
}


def _visible_index(scene, index) -> int:
    n = len(scene.objects)
    if index is None:
        index = next((i for i, o in enumerate(scene.objects) if o.visible), None)
        if index is None:
            raise BadInputError("the scene has no visible object: no model frame to give "
                                "the camera in")
    if not 0 <= int(index) < n:
        raise BadInputError(f"object {index} is not in the scene (it has {n})")
    if not scene.objects[int(index)].visible:
        raise BadInputError(f"object {index} is hidden: the renderer does not place it")
    return int(index)


def model_matrix(scene, index: int | None = None, fv=None) -> np.ndarray:
    """4x4 float64: the model file's coordinates of ``scene.objects[index]`` (default:
    the first visible one) -> the renderer's camera-aligned world, in world units (what
    the GPU draws, scaled back from its power-of-two unit): centring on the mesh's
    bounding-box centre (generated geometry: its own origin), scale, rotation, offset."""
    from wgpu_tex import techniques
    from wgpu_tex.scene import geometry
    from wgpu_tex.scene.view import frame_view
    index = _visible_index(scene, index)
    fv = frame_view(scene) if fv is None else fv
    obj, ov = scene.objects[index], fv.objects[index]
    tech = techniques.get(obj.technique)
    centre = (np.zeros(3) if tech.compute is not None or obj.mesh is None
              else np.asarray(geometry.prepared(obj.mesh).center, np.float64))
    A = np.asarray(ov.rotation, np.float64) * float(obj.scale)
    M = np.eye(4)
    M[:3, :3] = A
    M[:3, 3] = np.asarray(ov.offset, np.float64) * float(fv.unit) - A @ centre
    return M


def _rows(m) -> list:
    return [[float(x) for x in row] for row in np.asarray(m)]


def camera_of(scene, index: int | None = None) -> dict:
    """The camera of ``scene``'s image as plain JSON-able data: ``width``, ``height``,
    ``projection``; ``K`` (3x3, pixels; perspective) or ``ortho_scale`` (pixels per
    camera-space unit), ``cx``, ``cy``; ``fovy_deg``; ``near``, ``far``;
    ``world_to_camera`` (OpenCV), ``camera_to_world_gl`` (OpenGL), ``model_to_world``
    and ``view`` (4x4 row lists; see the module's text). The pose is in the frame of
    ``scene.objects[index]``'s model file (default: the first visible object); a scene
    of several objects also lists each one's ``model_to_world`` and ``world_to_camera``
    under ``objects``. Nothing is rendered."""
    from wgpu_tex.scene.view import frame_view
    fv = frame_view(scene)
    index = _visible_index(scene, index)
    cam = fv.camera
    W, H = (int(v) for v in scene.size)
    P = cam.proj()
    V = cam.view()
    near, far = cam.near_far()
    M = model_matrix(scene, index, fv)
    gl = V @ M
    doc = {"width": W, "height": H, "projection": cam.projection}
    cx, cy = W / 2.0, H / 2.0
    if cam.projection == "perspective":
        fx, fy = float(P[0, 0]) * W / 2.0, float(P[1, 1]) * H / 2.0
        doc["K"] = [[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]
        doc["fovy_deg"] = float(cam.fovy)
    else:
        doc["ortho_scale"] = float(P[1, 1]) * H / 2.0     # P[0, 0] W / 2: the same
        doc["cx"], doc["cy"] = cx, cy
    doc.update({"near": float(near), "far": float(far),
                "world_to_camera": _rows(CV_FROM_GL @ gl),
                "camera_to_world_gl": _rows(np.linalg.inv(gl)),
                "model_to_world": _rows(M), "view": _rows(V),
                "object": index})
    visible = [i for i, o in enumerate(scene.objects) if o.visible]
    if len(visible) > 1:
        doc["objects"] = [{"object": i, "model_to_world": _rows(model_matrix(scene, i, fv)),
                           "world_to_camera": _rows(CV_FROM_GL @ V @ model_matrix(scene, i, fv))}
                          for i in visible]
    doc["conventions"] = CONVENTIONS
    return doc


def camera_json(camera: dict) -> bytes:
    """The camera dict as the ``--camera`` file holds it (UTF-8 JSON, one key a line)."""
    return (json.dumps(camera, indent=1) + "\n").encode("utf-8")


# -- transforms.json (nerfstudio, instant-ngp) ------------------------------------------
def _intrinsics(camera: dict) -> tuple:
    if camera.get("projection") != "perspective":
        raise BadInputError("--transforms: transforms.json describes pinhole (perspective) "
                            "cameras; these rows render with --projection ortho")
    K = camera["K"]
    return (int(camera["width"]), int(camera["height"]), float(K[0][0]), float(K[1][1]),
            float(K[0][2]), float(K[1][2]))


def transforms(frames, folder) -> dict:
    """The transforms.json document of ``frames`` ((image path, camera dict) each, in
    order): the shared intrinsics ``fl_x``, ``fl_y``, ``cx``, ``cy``, ``w``, ``h``,
    ``camera_model: OPENCV`` (no distortion), and per frame its ``file_path`` (relative
    to ``folder``, where transforms.json goes) and ``transform_matrix`` (camera to world,
    OpenGL axes, in the model file's frame: the camera dict's ``camera_to_world_gl``).
    Refused (one line): no frame, or frames whose size or intrinsics differ."""
    frames = list(frames)
    if not frames:
        raise BadInputError("--transforms: no image to describe")
    first = _intrinsics(frames[0][1])
    for path, cam in frames[1:]:
        if _intrinsics(cam) != first:
            raise BadInputError(f"--transforms: {path} has another size or intrinsics "
                                f"({cam['width']}x{cam['height']}) than {frames[0][0]} "
                                f"({first[0]}x{first[1]}): one transforms.json is for "
                                "images of one size and one camera")
    w, h, fx, fy, cx, cy = first
    folder = os.path.abspath(folder)
    out = []
    for path, cam in frames:
        try:
            rel = os.path.relpath(os.path.abspath(path), folder)
        except ValueError:                       # another drive: an absolute path
            rel = os.path.abspath(path)
        out.append({"file_path": Path(rel).as_posix(),
                    "transform_matrix": cam["camera_to_world_gl"]})
    return {"camera_model": "OPENCV", "fl_x": fx, "fl_y": fy, "cx": cx, "cy": cy,
            "w": w, "h": h, "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0,
            "frames": out}


def write_transforms(path, frames) -> dict:
    """Write :func:`transforms` of ``frames`` to ``path`` atomically (file paths relative
    to its folder); returns the document."""
    from wgpu_tex.io.atomic import write_bytes
    doc = transforms(frames, Path(os.path.abspath(path)).parent)
    write_bytes(path, (json.dumps(doc, indent=1) + "\n").encode("utf-8"))
    return doc
