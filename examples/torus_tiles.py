"""
Torus: generated on the GPU, tiled without a seam
=================================================

``torus`` has no model: a compute shader writes the vertex and index buffers of
``P(psi, phi) = ((R + r cos psi) cos phi, (R + r cos psi) sin phi, r sin psi)`` straight
into what the draw uses. The texture's width runs around the tube, its height around the
ring; ``tiles=(U, V)`` sets the repeats (by default they keep the texture's aspect ratio),
``radii=(R, r)`` the shape. The tessellation follows the view (``segments="auto"``).

Left: the defaults (the project's tileable brick). Middle: a fatter torus with more
tiles. Right: any array is a texture, here a random grey one of floats in [0, 1].
"""
import matplotlib.pyplot as plt
import numpy as np

import wgpu_tex

brick = wgpu_tex.render("torus", size=256)
tiled = wgpu_tex.render("torus", size=256, radii=(1, 0.5), tiles=(3, 8), rotate=(-40, 0, 0))
grey = np.random.default_rng(0).random((64, 128))
noise = wgpu_tex.render("torus", texture=grey, size=256, rotate=(-40, 0, 0))

fig, axes = plt.subplots(1, 3, figsize=(10.5, 3.8))
for ax, img, title in zip(axes, (brick, tiled, noise),
                          ("defaults", "radii 1, 0.5; tiles 3, 8", "a float grey texture")):
    ax.imshow(img)
    ax.set_title(title)
    ax.axis("off")
fig.tight_layout()
plt.show()
