"""
Mirror: a sphere map, two lookups
=================================

``mirror`` draws a mirror object lit by a spherical environment map (a mirror-ball photo)
sampled as a 2D texture, no cube map. Without a texture it uses the project's ray-traced
"hills" probe; without a model, a built-in sphere.

Two lookups (``lookup=``):

* ``normal``, the course's texture matrix, ``tc = ((1 + nx) / 2, (1 + ny) / 2)``: exact
  only for a parallel view;
* ``reflect`` (the default), the reflected eye ray ``r = u - 2 n (n . u)``,
  ``m = 2 sqrt(rx^2 + ry^2 + (rz + 1)^2)``, ``tc = (rx / m + 1/2, ry / m + 1/2)``: exact
  under perspective too.

Under a wide field of view the difference shows; on the right, the built-in knot as a
mirror.
"""
import matplotlib.pyplot as plt

import wgpu_tex

reflect = wgpu_tex.render("mirror", size=256, fovy=70)
normal = wgpu_tex.render("mirror", size=256, fovy=70, lookup="normal")
knot = wgpu_tex.render("mirror", "builtin:knot", size=256, rotate=(0, 30, 0))

fig, axes = plt.subplots(1, 3, figsize=(10.5, 3.8))
for ax, img, title in zip(axes, (reflect, normal, knot),
                          ("reflect (default), fovy 70", "normal, fovy 70", "the knot, reflect")):
    ax.imshow(img)
    ax.set_title(title)
    ax.axis("off")
fig.tight_layout()
plt.show()
