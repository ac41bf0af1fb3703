"""Renders shown from Python: ``show`` (an image inline in a notebook, as PNG) and
``view`` (the interactive viewer: a desktop window, or a notebook cell through
rendercanvas' jupyter backend). Nothing here is imported by the command line."""
from __future__ import annotations

import io
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from wgpu_tex.errors import BadInputError

if TYPE_CHECKING:
    from wgpu_tex.api import ModelLike, Size, TextureLike
    from wgpu_tex.gpu.renderer import Renderer

VIEW_BACKENDS = ("glfw", "qt", "jupyter")


def as_uint8_image(img: Any) -> np.ndarray:
    """``img`` (an array: grey (H, W), RGB or RGBA; uint8, uint16, or floats in [0, 1],
    clipped; or a result of ``render(outputs=...)``, whose colour is taken) as uint8."""
    if isinstance(img, Mapping):
        if "color" not in img:
            raise BadInputError(f"show: this result has no colour output ({', '.join(img)})")
        img = img["color"]
    arr = np.asarray(img)
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] not in (1, 3, 4)):
        raise BadInputError(f"show: expected an (H, W), (H, W, 3) or (H, W, 4) image, got "
                            f"shape {arr.shape}")
    if arr.dtype == np.uint8:
        return arr
    if arr.dtype == np.uint16:
        return (arr >> 8).astype(np.uint8)
    if arr.dtype.kind in "fb":
        with np.errstate(invalid="ignore"):
            return np.round(np.clip(np.nan_to_num(arr.astype(np.float64)), 0.0, 1.0)
                            * 255).astype(np.uint8)
    raise BadInputError(f"show: unsupported image dtype {arr.dtype}")


def png_bytes(img: Any) -> bytes:
    """``img`` (see :func:`as_uint8_image`) encoded as PNG, row 0 at the top."""
    from PIL import Image
    arr = as_uint8_image(img)
    buf = io.BytesIO()
    Image.fromarray(arr[..., 0] if arr.ndim == 3 and arr.shape[2] == 1 else arr).save(buf, "PNG")
    return buf.getvalue()


class InlineImage:
    """An image that a notebook displays inline (``_repr_png_``); ``.array`` is its
    uint8 pixels."""

    def __init__(self, img: Any):
        self.array = as_uint8_image(img)

    def _repr_png_(self) -> bytes:
        return png_bytes(self.array)

    def __repr__(self) -> str:
        h, w = self.array.shape[:2]
        return f"<wgpu_tex image {w}x{h}>"


def show(img: Any) -> InlineImage:
    """Show a render inline in a notebook: ``show(render("carve"))`` as a cell's last
    line (or ``IPython.display.display(show(...))``). Takes what :func:`as_uint8_image`
    takes."""
    return InlineImage(img)


def view(technique: str = "carve", model: ModelLike = None, texture: TextureLike = None, *,
         backend: str = "glfw", size: Size = 512, projection: str = "perspective",
         fovy: float = 40.0, zoom: float = 1.0, light: bool = True,
         background: tuple[float, ...] = (0.1, 0.1, 0.12), msaa: int = 4,
         rotate: Sequence[float] = (0.0, 0.0, 0.0), speed: float = 45.0, run: bool = False,
         renderer: Renderer | None = None, **options: Any):
    """The viewer of ``wgpu-tex view``, from Python. ``backend="glfw"`` or ``"qt"``
    opens a window and returns when it is closed; ``backend="jupyter"`` returns the
    canvas, an ipywidget that shows the viewer as a cell's output (needs the
    ``notebook`` extra: jupyter_rfb). ``model``/``options`` go to every technique the
    keys switch to, ``texture`` to ``technique`` only; see :func:`wgpu_tex.make_object`."""
    from wgpu_tex.api import make_object, make_scene
    from wgpu_tex.apps.viewer_state import ViewerState
    from wgpu_tex.apps.window import Viewer
    from wgpu_tex.scene.camera import rotation_matrix
    from wgpu_tex import techniques
    if backend not in VIEW_BACKENDS:
        raise BadInputError(f"view: backend must be one of {', '.join(VIEW_BACKENDS)}, "
                            f"not {backend!r}")
    techniques.get(technique)            # an unknown name fails here, naming the choices
    rot = tuple(rotate)
    factories = {t: (lambda t=t: make_object(t, model, texture if t == technique else None,
                                             rotate=rot, **options))
                 for t in ("carve", "mirror", "torus")}
    state = ViewerState(technique=technique, rotation=rotation_matrix(*rot), zoom=zoom,
                        speed=speed, running=run, lookup=options.get("lookup") or "reflect",
                        light=bool(light), projection=projection)
    scene = make_scene([], size=size, projection=projection, fovy=fovy, zoom=zoom,
                       light=light, background=background, msaa=msaa)
    viewer = Viewer(scene, factories, state, renderer=renderer, backend=backend)
    if backend != "jupyter":
        viewer.run()
        return None
    viewer.open()
    canvas: Any = viewer.canvas
    canvas.viewer = viewer               # the state, renderer and scene behind the widget
    return canvas
