"""Notebooks: examples/wgpu_tex.ipynb executed with nbclient and ipykernel (its PNG outputs
equal the renders of the same calls), inline display (show, RenderResult), and the viewer
through rendercanvas' jupyter backend drawing one frame without a browser."""
import ast
import asyncio
import base64
import io
import os
from pathlib import Path

import numpy as np
import pytest

from helpers import need_module

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "wgpu_tex.ipynb"


def _need(module: str):
    """Import ``module`` (from the test extra); in CI a missing one fails, else skips."""
    return need_module(module)


def _decode_png(data: bytes) -> np.ndarray:
    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(data)))


def _shown_call(source: str):
    """The argument of ``wgpu_tex.show(...)`` in a cell (the render call), or None."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr == "show"):
            return ast.unparse(node.args[0])
    return None


def test_show_and_render_result_give_png_of_the_image(renderer):
    import wgpu_tex
    img = wgpu_tex.render("torus", size=(48, 32), msaa=1, renderer=renderer)
    shown = wgpu_tex.show(img)
    np.testing.assert_array_equal(_decode_png(shown._repr_png_()), img)
    res = wgpu_tex.render("torus", size=(48, 32), msaa=1, renderer=renderer,
                          outputs=("color", "depth"))
    np.testing.assert_array_equal(_decode_png(res._repr_png_()), img)
    assert wgpu_tex.render("torus", size=8, outputs=("depth",),
                           renderer=renderer)._repr_png_() is None
    grey = np.array([[0.0, 0.5], [1.0, 2.0]])          # floats clipped to [0, 1]
    np.testing.assert_array_equal(_decode_png(wgpu_tex.show(grey)._repr_png_()),
                                  [[0, 128], [255, 255]])
    with pytest.raises(wgpu_tex.BadInputError, match=r"shape \(2, 2, 5\)"):
        wgpu_tex.show(np.zeros((2, 2, 5)))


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
    shown = []
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        pngs = [o["data"]["image/png"] for o in cell.outputs if "image/png" in o.get("data", {})]
        call = _shown_call(cell.source)
        assert len(pngs) == (call is not None), cell.source
        if call:
            shown.append((call, _decode_png(base64.b64decode(pngs[0]))))
    assert [ast.parse(c).body[0].value.args[0].value for c, _ in shown] == [
        "carve", "mirror", "torus"]
    for call, got in shown:
        want = eval(call, {"wgpu_tex": wgpu_tex})       # the same call, in this process
        assert got.shape == want.shape == (256, 256, 4), call
        np.testing.assert_array_equal(got, want, err_msg=call)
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
    before = canvas.snapshot().data

    async def next_frame():
        canvas.handle_event({"event_type": "key_down", "key": "3", "modifiers": [],
                             "time_stamp": 0.0})
        canvas.get_frame()
        for _ in range(3000):            # a guard, not a timing: the download lands first
            if canvas.snapshot().data is not before:
                return np.asarray(canvas.snapshot().data)
            await asyncio.sleep(0.01)
        raise AssertionError("no frame was presented")

    np.testing.assert_array_equal(asyncio.run(next_frame()),
                                  wgpu_tex.render("torus", size=(64, 48), msaa=1,
                                                  renderer=renderer, rotate=(10, 40, 0)))
    canvas.close()


def test_view_refuses_an_unknown_backend():
    import wgpu_tex
    with pytest.raises(wgpu_tex.BadInputError, match="glfw, qt, jupyter"):
        wgpu_tex.view("carve", backend="tk")
