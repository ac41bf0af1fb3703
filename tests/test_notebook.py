"""Notebooks: examples/wgpu_tex.ipynb executed with nbclient and ipykernel (its PNG outputs
equal the renders of the same calls, one per call of show, in a loop too), inline display
(show displays, inline and RenderResult are displayable), and the viewer through
rendercanvas' jupyter backend drawing one frame without a browser."""
import ast
import base64
import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import frame_after_key, need_module

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "wgpu_tex.ipynb"


def _need(module: str):
    """Import ``module`` (from the test extra); in CI a missing one fails, else skips."""
    return need_module(module)


def _decode_png(data: bytes) -> np.ndarray:
    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(data)))


def _show_args(tree: ast.AST) -> list:
    """The arguments (render calls) of the ``wgpu_tex.show(...)`` calls under ``tree``."""
    return [node.args[0] for node in ast.walk(tree)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and node.func.attr == "show"]


def _shown_calls(source: str) -> list:
    """What a cell shows, in order: (render call, the names it is evaluated with), once per
    ``show(...)``, and once per item for a show in a ``for NAME in (literal, ...)`` loop."""
    shown = []
    for stmt in ast.parse(source).body:
        if isinstance(stmt, ast.For):
            assert isinstance(stmt.target, ast.Name), ast.unparse(stmt)
            calls = [a for s in stmt.body for a in _show_args(s)]
            shown += [(ast.unparse(c), {stmt.target.id: v})
                      for v in ast.literal_eval(stmt.iter) for c in calls]
        else:
            shown += [(ast.unparse(c), {}) for c in _show_args(stmt)]
    return shown


def test_show_and_render_result_give_png_of_the_image(renderer):
    import wgpu_tex
    img = wgpu_tex.render("torus", size=(48, 32), msaa=1, renderer=renderer)
    shown = wgpu_tex.inline(img)
    np.testing.assert_array_equal(_decode_png(shown._repr_png_()), img)
    res = wgpu_tex.render("torus", size=(48, 32), msaa=1, renderer=renderer,
                          outputs=("color", "depth"))
    np.testing.assert_array_equal(_decode_png(res._repr_png_()), img)
    assert wgpu_tex.render("torus", size=8, outputs=("depth",),
                           renderer=renderer)._repr_png_() is None
    grey = np.array([[0.0, 0.5], [1.0, 2.0]])          # floats clipped to [0, 1]
    np.testing.assert_array_equal(_decode_png(wgpu_tex.inline(grey)._repr_png_()),
                                  [[0, 128], [255, 255]])
    for fn in (wgpu_tex.inline, wgpu_tex.show):
        with pytest.raises(wgpu_tex.BadInputError, match=r"shape \(2, 2, 5\)"):
            fn(np.zeros((2, 2, 5)))


SHOW_IN_IPYTHON = """
import numpy as np
from IPython.core.interactiveshell import InteractiveShell
from IPython.utils.capture import capture_output
import wgpu_tex
InteractiveShell.instance()
with capture_output() as cap:
    got = [wgpu_tex.show(np.full((2, 3), k / 4)) for k in range(4)]
print(got, [sorted(o.data) for o in cap.outputs])
"""


def test_show_displays_through_ipython_and_returns_none():
    """In an IPython shell, each call displays its image (so a loop shows them all); outside
    one, nothing is displayed, one note says so, and None is returned all the same."""
    _need("IPython")
    out = subprocess.run([sys.executable, "-c", SHOW_IN_IPYTHON], capture_output=True,
                         text=True, timeout=120, check=True).stdout
    assert out.split("\n")[0] == "[None, None, None, None] " + str(
        [["image/png", "text/plain"]] * 4), out
    plain = subprocess.run([sys.executable, "-c", "import wgpu_tex, numpy as np;"
                            "print([wgpu_tex.show(np.zeros((2, 2))) for _ in range(3)])"],
                           capture_output=True, text=True, timeout=120, check=True)
    assert plain.stdout == "[None, None, None]\n"
    assert plain.stderr.count("show() displays in IPython/Jupyter only") == 1, plain.stderr


@pytest.mark.gpu
@pytest.mark.slow
def test_example_notebook_runs_and_shows_the_three_techniques(renderer, tmp_path):
    nbformat = _need("nbformat")
    nbclient = _need("nbclient")
    _need("ipykernel")
    import wgpu_tex
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    shown, loops = [], 0
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        images = [o for o in cell.outputs if "image/png" in o.get("data", {})]
        calls = _shown_calls(cell.source)
        assert len(images) == len(calls), cell.source        # one image per show() call
        assert all(o["output_type"] == "display_data" for o in images), cell.source
        if any(isinstance(s, ast.For) for s in ast.parse(cell.source).body):
            loops += 1
            assert len(images) == 3, cell.source              # one per loop iteration
        shown += [(call, names, _decode_png(base64.b64decode(o["data"]["image/png"])))
                  for (call, names), o in zip(calls, images)]
    assert loops == 1
    techniques = [eval(ast.unparse(ast.parse(c).body[0].value.args[0]), dict(n))
                  for c, n, _ in shown]
    assert techniques == ["carve", "mirror", "torus"] * 2
    for call, names, got in shown:
        want = eval(call, {"wgpu_tex": wgpu_tex, **names})   # the same call, in this process
        assert got.shape == want.shape, call
        assert want.shape in ((256, 256, 4), (128, 128, 4)), call
        np.testing.assert_array_equal(got, want, err_msg=f"{call} with {names}")
    # the last cell's viewer is a widget (no browser here: it shows its text fallback)
    last = nb.cells[-1]
    assert 'backend="jupyter"' in last.source
    assert any("application/vnd.jupyter.widget-view+json" in o.get("data", {})
               for o in last.outputs), last.outputs


@pytest.mark.gpu
def test_jupyter_viewer_draws_the_offscreen_frame(renderer):
    _need("jupyter_rfb")
    import wgpu_tex
    from wgpu_tex.apps.viewer_state import euler_xyz_degrees
    canvas = wgpu_tex.view("mirror", size=(64, 48), backend="jupyter", msaa=1,
                           rotate=(10, 40, 0), renderer=renderer)
    # what the browser sends when the widget appears; then one frame, without a browser
    canvas.handle_event({"event_type": "resize", "width": 64, "height": 48, "pixel_ratio": 1.0})
    canvas.force_draw()
    frame = np.asarray(canvas.snapshot().data)
    viewer = canvas.viewer
    assert viewer.renderer.counters["window_frames"] == 1
    want = wgpu_tex.render("mirror", size=(64, 48), msaa=1, renderer=renderer,
                           rotate=euler_xyz_degrees(viewer.state.rotation))
    assert frame.shape == (48, 64, 4)
    np.testing.assert_array_equal(frame, want)
    # a key switches technique, and the next frame is that technique's render
    # a key switches technique; the next frame, drawn as in a kernel (jupyter_rfb's
    # get_frame on the event loop, the bitmap downloaded asynchronously), is its render
    np.testing.assert_array_equal(frame_after_key(canvas, "3"),
                                  wgpu_tex.render("torus", size=(64, 48), msaa=1,
                                                  renderer=renderer, rotate=(10, 40, 0)))
    canvas.close()


def test_view_refuses_an_unknown_backend():
    import wgpu_tex
    with pytest.raises(wgpu_tex.BadInputError, match="glfw, qt, jupyter"):
        wgpu_tex.view("carve", backend="tk")
