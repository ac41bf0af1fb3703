"""
Carve: a knot cut from marble, and from wood
============================================

``carve`` gives each point of the surface the colour of a solid (3D) texture at that
point, so the model looks carved from a block: the texture coordinate is the position
mapped uniformly into the bounding box, ``tc = (p - bbox_min) / max(bbox_max - bbox_min)``.

Without a model, carve draws its built-in torus knot; without a texture, the procedural
marble volume (128^3, made once on the CPU and cached). ``volume="wood"`` asks for the
other procedural volume instead, generated on the GPU by a compute shader from ``seed``.
"""
import matplotlib.pyplot as plt

import wgpu_tex

marble = wgpu_tex.render("carve", size=256, rotate=(0, 30, 0))
wood = wgpu_tex.render("carve", size=256, rotate=(0, 30, 0), volume="wood",
                       volume_size=(64, 64, 64), seed=2)
print(marble.shape, marble.dtype)          # (256, 256, 4) uint8, row 0 at the top

fig, axes = plt.subplots(1, 2, figsize=(8, 4))
for ax, img, title in zip(axes, (marble, wood), ("marble (default)", "wood, 64^3, seed 2")):
    ax.imshow(img)
    ax.set_title(title)
    ax.axis("off")
fig.tight_layout()
plt.show()
