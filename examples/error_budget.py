"""
Asking for an error bound
=========================

``max_error=E`` renders at the cheapest settings (LOD bias, 2x2 supersampling, the
mirror's tessellation and surface, the torus's grid target and taps) that the shipped,
measured error model predicts within ``E`` levels of 255 RMS against the float64 ground
truth. Here the torus at 128 px with a budget of 2 levels, from the default view and from
one where the brick is seen at grazing angles: the second needs more work to stay within
the bound. (``verify=True`` would measure the candidates on this very scene instead.)
"""
import matplotlib.pyplot as plt

import wgpu_tex

views = [(0, 0, 0), (-35, 70, 20)]
images = [wgpu_tex.render("torus", size=128, rotate=r, max_error=2) for r in views]

fig, axes = plt.subplots(1, 2, figsize=(7, 3.6))
for ax, img, r in zip(axes, images, views):
    ax.imshow(img, interpolation="nearest")
    ax.set_title(f"torus, max_error=2, rotate={r}")
    ax.axis("off")
fig.tight_layout()
plt.show()
