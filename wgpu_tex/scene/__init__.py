"""What is drawn, as plain data: scenes and their objects and light (``objects``),
meshes, textures (data and sampling options), the camera, CPU geometry (boxes, normals,
framing), the per-frame view step (``view``) and the procedural built-in resources."""
from wgpu_tex.scene.objects import CameraSpec, Light, Scene, SceneObject

__all__ = ["CameraSpec", "Light", "Scene", "SceneObject"]
