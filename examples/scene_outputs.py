"""
One render, several outputs: depth, normals, coverage
=====================================================

``render(..., outputs=(...))`` returns a :class:`wgpu_tex.RenderResult` with just the
outputs asked for; the render graph culls the passes nothing reads. ``depth`` is the
linear eye-space depth along the view axis (inf where empty), ``normal`` camera-space
unit normals, ``coverage`` each pixel's covered fraction. The camera here orbits the
centre (``CameraSpec(view=(azimuth, elevation), distance=...)``) and the light comes from
the left.
"""
import matplotlib.pyplot as plt
import numpy as np

import wgpu_tex
from wgpu_tex import CameraSpec, Light

res = wgpu_tex.render("carve", size=256, camera=CameraSpec(view=(35, 20), distance=4),
                      light=Light(direction=(-1, 1, 1), specular=(0.6, 0.6, 0.3)),
                      outputs=("color", "depth", "normal", "coverage"))
print(res.depth.shape, res.normal.shape)          # (256, 256) (256, 256, 3)

depth = np.where(np.isfinite(res.depth), res.depth, np.nan)
fig, axes = plt.subplots(1, 4, figsize=(12, 3.4))
axes[0].imshow(res.color)
axes[1].imshow(depth, cmap="viridis")
axes[2].imshow((res.normal + 1) / 2)
axes[3].imshow(res.coverage, cmap="gray")
for ax, title in zip(axes, ("color", "depth", "normals (n + 1) / 2", "coverage")):
    ax.set_title(title)
    ax.axis("off")
fig.tight_layout()
plt.show()
