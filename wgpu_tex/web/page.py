"""The exported page: a plan document and its blob (``wgpu_tex.gpu.webplan``) with the
JavaScript executor (``executor.js``, next to this file) in one HTML file that needs no
network, no build step and no server (it opens from ``file://``). Plain text work: the
plan is made elsewhere; the file is written atomically."""
from __future__ import annotations

import html
import json
from importlib import resources

TITLE = "wgpu-tex"
HELP = "drag: rotate · wheel or + / -: zoom · r: reset"

_STYLE = """
body { margin: 0; background: #1b1b1e; color: #ddd; font: 14px system-ui, sans-serif; }
main { display: flex; flex-direction: column; align-items: center; padding: 12px; gap: 8px; }
canvas { touch-action: none; cursor: grab; max-width: 100%; }
#wgpu-tex-status { color: #f88; margin: 0; }
.help { color: #999; margin: 0; }
"""


def executor_source() -> str:
    """The JavaScript executor the page inlines."""
    return resources.files("wgpu_tex.web").joinpath("executor.js").read_text("utf-8")


def _script_text(text: str) -> str:
    """``text`` safe inside a <script> element (no "</" to end it early)."""
    return text.replace("</", "<\\/")


def page_html(doc: dict, blob_base64: str, title: str = TITLE) -> str:
    """The whole page for plan ``doc`` and its base64 blob."""
    w, h = doc["size"]
    plan = _script_text(json.dumps(doc, separators=(",", ":"), allow_nan=False))
    return "\n".join([
        "<!doctype html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)}</title>",
        f"<style>{_STYLE}</style>",
        "</head>",
        "<body>",
        "<main>",
        '<p id="wgpu-tex-status" hidden></p>',
        f'<canvas id="wgpu-tex-canvas" width="{int(w)}" height="{int(h)}"></canvas>',
        f'<p class="help">{html.escape(HELP)}</p>',
        "</main>",
        f'<script type="application/json" id="wgpu-tex-plan">{plan}</script>',
        f'<script type="application/octet-stream" id="wgpu-tex-data">{blob_base64}</script>',
        f"<script>{_script_text(executor_source())}</script>",
        "</body>",
        "</html>",
        ""])


def write_page(path, doc: dict, blob_base64: str, title: str = TITLE) -> int:
    """Write the page to ``path`` atomically; returns its size in bytes."""
    from wgpu_tex.io.atomic import write_bytes
    data = page_html(doc, blob_base64, title).encode("utf-8")
    write_bytes(path, data)
    return len(data)
