"""
Carve: cutting the model open
=============================

The marble exists inside the model: cut it and the veins run on through the
cross-section. ``cuts=[(nx, ny, nz, d), ...]`` (up to four planes, in the model's own
coordinates) removes the part where ``n . p > d`` and closes the opening with the
cross-section, carved from the same volume at the same texture coordinates as the uncut
model. It runs in the fragment shader: no mesh boolean, so moving a plane costs nothing.

Here the knot is cut by two planes, as ``wgpu-tex render carve --cut 0,0,1,0
--cut 0.7,0.7,0,0.25 --rotate 20,-30,0`` does, and a sphere is cut in half.
"""
import matplotlib.pyplot as plt
import trimesh

import wgpu_tex

knot = wgpu_tex.render("carve", size=256, rotate=(20, -30, 0),
                       cuts=[(0, 0, 1, 0), (0.7, 0.7, 0, 0.25)])
sphere = trimesh.creation.icosphere(subdivisions=4)
half = wgpu_tex.render("carve", sphere, size=256, rotate=(10, -40, 0),
                       cuts=[(1, 0, 0, 0.1)])          # removes x > 0.1

fig, axes = plt.subplots(1, 2, figsize=(8, 4))
for ax, img, title in zip(axes, (knot, half), ("the knot, two planes", "a sphere, x > 0.1 removed")):
    ax.imshow(img)
    ax.set_title(title)
    ax.axis("off")
fig.tight_layout()
plt.show()
