"""The example notebook in a real browser against a real Jupyter server: JupyterLab started
by the test on 127.0.0.1 (its own config, runtime and workspace folders), opened in
Debian's headless Chromium driven by playwright, every cell run from the page.

The inline images appear in the page and are the renders of the same calls; the viewer
widget (jupyter_rfb) shows its first frame, equal to the frame the same viewer draws in
this process at the size the page gave it; a key pressed on the widget switches the
technique and the next lossless frame is that technique's. The server stops at the end.
"""
import base64
import io
import os
import secrets
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import frame_after_key, need_module
from test_web import _launch

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "examples" / "wgpu_tex.ipynb"
GUARD = 1200        # polls of 0.1 s: a guard against a hang, not a timing

# the shown calls of the notebook, in page order
SHOWN = [("carve", dict(size=256, rotate=(0, 30, 0))), ("mirror", dict(size=256)),
         ("torus", dict(size=256, tiles=(3, 8)))] + [
    (t, dict(size=128, rotate=(0, 30, 0))) for t in ("carve", "mirror", "torus")]

RUN_ALL = """async () => {
  const w = jupyterapp.shell.currentWidget;
  await w.context.ready; await w.sessionContext.ready;
  while (!w.sessionContext.session || !w.sessionContext.session.kernel)
    await new Promise((r) => setTimeout(r, 100));
  await jupyterapp.commands.execute("notebook:run-all-cells");
}"""
INLINE = """() => Array.from(document.querySelectorAll(
  '.jp-RenderedImage img[src^="data:image/png"]')).map((i) => i.src.split(",")[1])"""
WIDGET = ".renderview-wrapper img"
# the widget's frame when it is a lossless one (PNG) other than ``prev``, else null
LOSSLESS = """async (prev) => {
  const i = document.querySelector('.renderview-wrapper img');
  if (!i || i.naturalWidth <= 1 || i.src === prev || !i.src.startsWith("blob:")) return null;
  const src = i.src, blob = await (await fetch(src)).blob();
  if (blob.type !== "image/png" || i.src !== src) return null;
  await i.decode();
  const c = document.createElement("canvas");
  c.width = i.naturalWidth; c.height = i.naturalHeight;
  const g = c.getContext("2d");
  g.drawImage(i, 0, 0);
  const d = g.getImageData(0, 0, c.width, c.height).data;
  let s = "";
  for (let k = 0; k < d.length; k += 0x8000) s += String.fromCharCode.apply(null, d.subarray(k, k + 0x8000));
  return { src, width: c.width, height: c.height, rgba: btoa(s) };
}"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def jupyter(tmp_path):
    """JupyterLab on 127.0.0.1 serving a copy of the example notebook; stopped after."""
    need_module("jupyterlab")
    need_module("jupyter_rfb")
    shutil.copy(NOTEBOOK, tmp_path / NOTEBOOK.name)
    port, token = _free_port(), secrets.token_hex(16)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
           **{name: str(tmp_path / sub) for name, sub in (
               ("JUPYTER_RUNTIME_DIR", "runtime"), ("JUPYTER_CONFIG_DIR", "config"),
               ("JUPYTERLAB_WORKSPACES_DIR", "workspaces"), ("IPYTHONDIR", "ipython"))}}
    cmd = [sys.executable, "-m", "jupyter", "lab", "--no-browser", "--ip=127.0.0.1",
           f"--port={port}", "--ServerApp.port_retries=0", f"--IdentityProvider.token={token}",
           f"--ServerApp.root_dir={tmp_path}", "--LabApp.expose_app_in_browser=True"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-root")
    log = open(tmp_path / "server.log", "w")
    server = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        for _ in range(GUARD):
            assert server.poll() is None, (tmp_path / "server.log").read_text()[-3000:]
            try:
                socket.create_connection(("127.0.0.1", port), 0.5).close()
                break
            except OSError:
                time.sleep(0.1)
        else:
            raise AssertionError("the Jupyter server did not start")
        yield f"http://127.0.0.1:{port}/lab/tree/{NOTEBOOK.name}?token={token}", port
    finally:
        server.terminate()
        try:
            server.wait(60)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
        log.close()
    with pytest.raises(OSError):          # stopped: nothing listens there any more
        socket.create_connection(("127.0.0.1", port), 0.5).close()


def _png(data: str) -> np.ndarray:
    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(data))))


def _next_lossless(page, prev: str = "") -> dict:
    for _ in range(GUARD):
        got = page.evaluate(LOSSLESS, prev)
        if got is not None:
            return got
        page.wait_for_timeout(100)
    raise AssertionError("the widget showed no new lossless frame")


def _rgba(frame: dict) -> np.ndarray:
    return np.frombuffer(base64.b64decode(frame["rgba"]), np.uint8).reshape(
        frame["height"], frame["width"], 4)


@pytest.mark.gpu
@pytest.mark.slow
def test_example_notebook_in_a_browser(gpu, jupyter):
    import wgpu_tex
    url, port = jupyter
    pw, browser = _launch()
    try:
        page = browser.new_page(viewport={"width": 1200, "height": 1600})
        page.goto(url)
        page.wait_for_function("window.jupyterapp && jupyterapp.shell.currentWidget && "
                               "jupyterapp.shell.currentWidget.sessionContext", timeout=180_000)
        page.evaluate(RUN_ALL)
        page.wait_for_function(f"({INLINE})().length >= {len(SHOWN)}", timeout=300_000)
        shown = page.evaluate(INLINE)
        assert len(shown) == len(SHOWN)
        for (technique, options), data in zip(SHOWN, shown):
            np.testing.assert_array_equal(_png(data), wgpu_tex.render(technique, **options),
                                          err_msg=f"{technique} {options}")
        page.wait_for_selector(WIDGET, timeout=300_000)
        page.locator(WIDGET).scroll_into_view_if_needed()     # a hidden widget draws nothing
        first = _next_lossless(page)
        page.click(WIDGET)
        page.keyboard.press("3")                              # torus
        frame = _next_lossless(page, first["src"])
        page.close()
    finally:
        browser.close()
        pw.stop()          # (its event loop ends: the viewer below runs its own)
    # the same viewer in this process, at the size the page gave the widget
    canvas = wgpu_tex.view("carve", size=(384, 256), backend="jupyter")
    canvas.handle_event({"event_type": "resize", "width": first["width"],
                         "height": first["height"], "pixel_ratio": 1.0})
    canvas.force_draw()
    np.testing.assert_array_equal(_rgba(first), np.asarray(canvas.snapshot().data))
    want = frame_after_key(canvas, "3")
    canvas.close()
    assert np.abs(want.astype(int) - _rgba(first).astype(int)).mean() > 5   # it switched
    np.testing.assert_array_equal(_rgba(frame), want)
