"""Window surfaces as Windows and macOS adapters report them: an sRGB-only surface is
drawn through a linear view, so the window shows the offscreen render's bytes."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from test_viewer import xvfb  # noqa: F401 (the fixture)
from wgpu_tex.gpu import surface

REPO = Path(__file__).resolve().parents[1]


class SrgbOnlyContext:
    """A canvas context that prefers bgra8unorm-srgb and refuses every linear format."""

    def __init__(self):
        self.calls = []

    def get_preferred_format(self, adapter):
        return "bgra8unorm-srgb"

    def configure(self, **kw):
        self.calls.append(kw)
        if not kw["format"].endswith("-srgb"):
            raise ValueError(f"unsupported format {kw['format']}")


def test_an_srgb_only_surface_is_configured_with_a_linear_view_format(gpu):
    ctx = SrgbOnlyContext()
    s = surface.configure(ctx, gpu)
    assert (s.format, s.draw_format) == ("bgra8unorm-srgb", "bgra8unorm")
    assert ctx.calls[-1]["view_formats"] == ["bgra8unorm"]
    assert [c["format"] for c in ctx.calls[:2]] == ["bgra8unorm", "bgra8unorm"]  # linear tried first
    assert surface.linear_format("rgba8unorm") == "rgba8unorm"


@pytest.mark.gpu
def test_an_srgb_surface_window_shows_the_offscreen_bytes(xvfb, tmp_path):
    """A real window (Xvfb, lavapipe's surface) configured bgra8unorm-srgb, as Windows and
    macOS adapters prefer: each technique's window frame equals its offscreen render.
    (wgpu-py 0.32 cannot create textures with view formats, so a window is the test.)"""
    out = tmp_path / "window_fps.json"
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env.update(DISPLAY=xvfb, PYTHONPATH=str(REPO))
    res = subprocess.run([sys.executable, "bench/window_fps.py", "--seconds", "0.3", "--size", "64",
                          "--surface-format", "bgra8unorm-srgb", "--json", str(out)],
                         cwd=REPO, env=env, capture_output=True, text=True, timeout=180)
    assert res.returncode == 0, res.stdout + res.stderr
    data = json.loads(out.read_text())
    assert (data["surface_format"], data["draw_format"]) == ("bgra8unorm-srgb", "bgra8unorm")
    for tech, r in data["techniques"].items():
        assert r["window_vs_offscreen_max"] == 0, (tech, r)
