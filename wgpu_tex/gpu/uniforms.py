"""The bytes of the uniform structs in ``wgsl/common.wgsl``, packed from the scene.

``Frame`` (group 0): the camera and the light, once per frame. ``Object`` (group 2): one
object's placement, unit-box transform, technique parameters, and the eye and the light
in the object's lighting space (where lit techniques evaluate Phong: see common.wgsl).
Everything is computed in float64 and sent as float32, in the structs' member order; the
field comments in common.wgsl are the layout's reference and ``tests/test_lighting.py``
checks the sizes against it. Plain numpy: the renderer writes these bytes.
"""
from __future__ import annotations

import numpy as np

from wgpu_tex.scene.camera import Camera, rotation_matrix


# The structs' fields as (name, byte offset, WGSL type), in member order: what a page
# repacking the bytes (the web export) reads; tests check them against the bytes.
FRAME_FIELDS = (("view_proj", 0, "mat4x4f"), ("eye", 64, "vec4f"), ("view_dir", 80, "vec4f"),
                ("ambient", 96, "vec4f"), ("diffuse", 112, "vec4f"),
                ("specular", 128, "vec4f"))
FRAME_BYTES = 144
OBJECT_FIELDS = (("model", 0, "mat4x4f"), ("normal_mat", 64, "mat4x4f"),
                 ("unit_box", 128, "vec4f"), ("params", 144, "array<vec4f, 4>"),
                 ("lit_eye", 208, "vec4f"), ("lit_light", 224, "vec4f"))
OBJECT_BYTES = 240


def shininess_constant(light) -> int:
    """The SHININESS override for ``light``: its exponent when a whole number 1..255
    (evaluated by repeated squaring), else 0 (pow() with the frame's exponent)."""
    s = float(light.shininess)
    return int(s) if s.is_integer() and 1 <= s <= 255 else 0


def _toward_camera(cam: Camera) -> np.ndarray:
    return cam.view()[2, :3]          # the view's +z row: minus the camera's forward


def frame_bytes(cam: Camera, light) -> bytes:
    """Frame: view_proj, the homogeneous eye ((eye, 1), or (toward the camera, 0) for an
    orthographic view), view_dir, the ambient, diffuse and specular colours (specular's w:
    the shininess).
    """
    back = _toward_camera(cam)
    eye = [*cam.eye, 1.0] if cam.projection == "perspective" else [*back, 0.0]
    return np.concatenate([
        cam.view_proj().T.ravel(), eye, [*-back, 0.0],
        [*light.rgb("ambient"), 0.0], [*light.rgb("diffuse"), 0.0],
        [*light.rgb("specular"), light.shininess]]).astype(np.float32).tobytes()


def lighting_space(tech, unit_box, obj, R, cam: Camera, light, offset=None,
                   scale=None) -> np.ndarray:
    """Object.lit_eye and lit_light (8 floats): the camera and the light in the object's
    lighting space. Object space: p = R^T (world - offset) / scale; the unit box:
    tc = p * unit_box[3] + unit_box[:3]. The eye is homogeneous: (eye, 1) under perspective;
    under ortho (unit vector toward the camera, 0), an eye at infinity (a direction: the
    uniform scales do not touch it)."""
    if cam.projection == "perspective":
        offset = np.asarray(obj.offset if offset is None else offset, float)
        scale = float(obj.scale if scale is None else scale)
        eye = R.T @ ((np.asarray(cam.eye, float) - offset) / scale)
        if tech.lighting_space == "unit_box":
            eye = eye * float(unit_box[3]) + np.asarray(unit_box[:3], float)
        eye_h = [*eye, 1.0]
    else:
        eye_h = [*(R.T @ _toward_camera(cam)), 0.0]
    return np.concatenate([eye_h, R.T @ light.unit_direction(), [0.0]])


PARAM_FLOATS = 16   # Object.params: array<vec4f, 4>


def object_bytes(obj, tech, unit_box, cam: Camera, light, place=None, box=None,
                 plan=None) -> bytes:
    """Object: model (rotation about the centre, uniform scale, then the offset),
    normal_mat (the rotation), unit_box (offset xyz, scale w), params (the technique's, up
    to 16 floats, zero-padded), lit_eye, lit_light. ``place``: the object's (rotation,
    offset, scale) in the GPU's camera-aligned world (the view step's); None: its own
    rotation, offset and scale. ``box``: the uploaded geometry's model-unit bounding box
    (lo, hi), for techniques whose params depend on it (None: unknown); ``plan``: the
    compute stage's plan of generated geometry, likewise."""
    if place is None:
        R, offset, scale = rotation_matrix(*obj.rotation), np.asarray(obj.offset, float), obj.scale
    else:
        R, offset, scale = place
    model = np.eye(4)
    model[:3, :3] = R * float(scale)
    model[:3, 3] = offset
    nmat = np.eye(4)
    nmat[:3, :3] = R
    params = np.zeros(PARAM_FLOATS)
    given = np.asarray(tech.shader_params_for(obj.params, box, plan), float).ravel()
    if given.size > PARAM_FLOATS:
        raise ValueError(f"{tech.name}: {given.size} shader params, at most {PARAM_FLOATS}")
    params[:given.size] = given
    return np.concatenate([model.T.ravel(), nmat.T.ravel(), np.asarray(unit_box, float), params,
                           lighting_space(tech, unit_box, obj, R, cam, light, offset, scale)]
                          ).astype(np.float32).tobytes()
