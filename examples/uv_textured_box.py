"""
uv: a model's own texture, made with trimesh
============================================

``uv`` draws what the model's file says: its base-colour texture at its texture
coordinates, times the base-colour factor and the vertex colours, lit by Phong.

This script builds a textured box with trimesh (an image made with numpy: red grows to
the right, blue downward, a checkerboard over it), exports it as Wavefront OBJ + MTL and
as binary glTF, and renders both. A glTF's v runs down its image and an OBJ's up; the
reader converts, so the two renders are identical, the image's top row at the top.
"""
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import trimesh
from PIL import Image

import wgpu_tex

y, x = np.mgrid[0:64, 0:64]
image = np.zeros((64, 64, 3), np.uint8)
image[..., 0] = 40 + 3 * x                                  # red grows to the right
image[..., 2] = 40 + 3 * y                                  # blue grows downward
image[(x // 16 + y // 16) % 2 == 0] //= 2                  # a checkerboard over it
material = trimesh.visual.material.SimpleMaterial(image=Image.fromarray(image),
                                                  diffuse=(255, 255, 255, 255))
box = trimesh.creation.box()
corners = box.vertices[:, :2] + 0.5                         # uv from x, y (v up)
box.visual = trimesh.visual.TextureVisuals(uv=corners, material=material)

with tempfile.TemporaryDirectory() as folder:
    obj, glb = Path(folder, "box.obj"), Path(folder, "box.glb")
    box.export(obj)
    box.export(glb)
    a = wgpu_tex.render("uv", obj, size=256, rotate=(20, -30, 0))
    b = wgpu_tex.render("uv", glb, size=256, rotate=(20, -30, 0))
    nearest = wgpu_tex.render("uv", obj, size=256, rotate=(20, -30, 0), filter="nearest")
print("OBJ and GLB identical:", np.array_equal(a, b))
crate = wgpu_tex.render("uv", size=256, rotate=(20, -30, 0))    # the built-in crate

fig, axes = plt.subplots(1, 3, figsize=(10.5, 3.8))
for ax, img, title in zip(axes, (a, nearest, crate),
                          ("box.obj (= box.glb)", "filter nearest", "builtin:crate")):
    ax.imshow(img)
    ax.set_title(title)
    ax.axis("off")
fig.tight_layout()
plt.show()
