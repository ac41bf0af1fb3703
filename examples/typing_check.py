"""What a type checker sees of the public API (checked by ``mypy --strict`` in
tests/test_typing.py; it also runs: ``python examples/typing_check.py``)."""
from __future__ import annotations

import numpy as np

import wgpu_tex
from wgpu_tex import Renderer, RenderResult


def main() -> None:
    img: np.ndarray = wgpu_tex.render("carve", size=32, msaa=1)
    print("render:", img.shape, img.dtype)
    res: RenderResult = wgpu_tex.render("torus", size=32, msaa=1, outputs=("color", "depth"))
    depth: np.ndarray = res.depth
    print("depth:", depth.shape, float(depth.min()))
    obj = wgpu_tex.make_object("mirror", "builtin:sphere", rotate=(0, 30, 0))
    parts = wgpu_tex.make_objects("carve", offset=(1.0, 0.0, 0.0))
    scene = wgpu_tex.make_scene([obj, *parts], size=(48, 32), msaa=1)
    renderer: Renderer = Renderer()
    frame: np.ndarray = renderer.render(scene)
    print("scene:", frame.shape)
    wgpu_tex.show(frame)                    # displays in IPython; outside it, a note
    png: bytes = wgpu_tex.inline(img)._repr_png_()
    print("png:", len(png), "bytes")


if __name__ == "__main__":
    main()
