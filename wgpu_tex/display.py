"""Renders shown from Python: ``show`` (displays an image inline in a notebook, as PNG),
``inline`` (the displayable image itself) and ``view`` (the interactive viewer: a desktop window, or a notebook cell through
rendercanvas' jupyter backend). Nothing here is imported by the command line."""
from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any, Callable, Sequence

from wgpu_tex.errors import BadInputError
from wgpu_tex.io.encode import as_uint8_image, png_bytes  # noqa: F401 (re-exported)

if TYPE_CHECKING:
    from wgpu_tex.api import ModelLike, Size, TextureLike
    from wgpu_tex.gpu.renderer import Renderer
    from wgpu_tex.scene import SceneObject

VIEW_BACKENDS = ("glfw", "qt", "jupyter")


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


def inline(img: Any) -> InlineImage:
    """``img`` as an object a notebook displays inline (as PNG): the value of a cell's
    last line, or given to ``IPython.display.display``. Takes what
    :func:`as_uint8_image` takes."""
    return InlineImage(img)


_noted: list[str] = []


def _ipython_shell() -> Any:
    """The running IPython shell (a notebook kernel, the IPython terminal), else None.
    IPython is not imported when nothing imported it (plain Python)."""
    module = sys.modules.get("IPython")
    get = getattr(module, "get_ipython", None)
    return get() if callable(get) else None


def show(img: Any) -> None:
    """Display a render inline in a notebook (or any IPython frontend), as PNG, through
    IPython's display machinery: anywhere in a cell, in a loop too, like
    ``IPython.display.display``; returns None. Outside IPython nothing is displayed and
    one note on stderr says so. Takes what :func:`as_uint8_image` takes (checked
    either way); :func:`inline` returns the displayable image instead."""
    image = InlineImage(img)
    if _ipython_shell() is None:
        if not _noted:
            _noted.append("show")
            print(f"wgpu-tex: note: show() displays in IPython/Jupyter only; {image!r} not "
                  "shown (save it with imageio.v3.imwrite, or wgpu-tex render -o)",
                  file=sys.stderr)
        return None
    from IPython.display import display
    display(image)
    return None


def view(technique: str | None = None, model: ModelLike = None, texture: TextureLike = None, *,
         backend: str = "glfw", rotate: Sequence[float] = (0.0, 0.0, 0.0),
         speed: float = 45.0, run: bool = False, renderer: Renderer | None = None,
         **options: Any) -> Any:
    """The viewer of ``wgpu-tex view``, from Python. ``backend="glfw"`` or ``"qt"``
    opens a window and returns when it is closed; ``backend="jupyter"`` returns the
    canvas, an ipywidget that shows the viewer as a cell's output (needs the
    ``notebook`` extra: jupyter_rfb). ``technique`` is the one shown first (None: the
    registry's default, :func:`wgpu_tex.techniques.default_name`). ``options``: the scene's
    :class:`~wgpu_tex.api.SceneSettings` (size, projection, fovy, zoom, light,
    background, msaa, camera) and the objects' options, which go to every technique the
    keys switch to (``model`` to those that draw models), ``texture`` to ``technique``
    only; see :func:`wgpu_tex.make_object`."""
    from wgpu_tex.api import SceneSettings, make_objects
    from wgpu_tex.apps.viewer_state import ViewerState
    from wgpu_tex.apps.window import Viewer
    from wgpu_tex.scene.camera import rotation_matrix
    from wgpu_tex import techniques
    if backend not in VIEW_BACKENDS:
        raise BadInputError(f"view: backend must be one of {', '.join(VIEW_BACKENDS)}, "
                            f"not {backend!r}")
    if technique is None:
        technique = techniques.default_name()
    techniques.get(technique)            # an unknown name fails here, naming the choices
    rot = tuple(rotate)
    options = dict(options)
    settings = SceneSettings.pick(options)

    def factory(t: str) -> Callable[[], list[SceneObject]]:
        drawn = model if techniques.get(t).compute is None else None
        return lambda: make_objects(t, drawn, texture if t == technique else None,
                                    rotate=rot, **options)
    factories = {t: factory(t) for t in techniques.names()}
    scene = settings.scene([])
    state = ViewerState(technique=technique, rotation=rotation_matrix(*rot), zoom=settings.zoom,
                        speed=speed, running=run, lookup=options.get("lookup") or "reflect",
                        light=scene.light.enabled, projection=settings.projection)
    viewer = Viewer(scene, factories, state, renderer=renderer, backend=backend)
    if backend != "jupyter":
        viewer.run()
        return None
    viewer.open()
    canvas: Any = viewer.canvas
    canvas.viewer = viewer               # the state, renderer and scene behind the widget
    return canvas
