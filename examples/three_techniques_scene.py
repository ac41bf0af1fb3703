"""
A scene: the four techniques side by side
=========================================

:func:`wgpu_tex.make_object` makes one scene object per technique (with its model,
texture and options), :func:`wgpu_tex.make_scene` puts them in a scene with the
:class:`~wgpu_tex.api.SceneSettings` keywords, and a
:class:`wgpu_tex.Renderer` draws it. The camera frames every object's bounding sphere.
``wgpu_tex.api.layout_row`` scales every object to unit radius and places them side by
side along x, as ``wgpu-tex scene`` does. A renderer keeps its GPU state (pipelines, textures, buffers) across frames: render it
again and only what changed is redone.
"""
import matplotlib.pyplot as plt

import wgpu_tex
from wgpu_tex.api import layout_row

objects = layout_row([
    wgpu_tex.make_object("carve", rotate=(0, 30, 0)),
    wgpu_tex.make_object("mirror"),
    wgpu_tex.make_object("torus", rotate=(-50, 0, 0)),
    wgpu_tex.make_object("uv", rotate=(20, -30, 0)),
])
scene = wgpu_tex.make_scene(objects, size=(512, 150), background=(0.95, 0.95, 0.97))
renderer = wgpu_tex.Renderer()
img = renderer.render(scene)

fig, ax = plt.subplots(figsize=(10, 3.2))
ax.imshow(img)
ax.axis("off")
fig.tight_layout()
plt.show()
