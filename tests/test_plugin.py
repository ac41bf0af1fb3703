"""A fourth-party technique, installed the way a package adds one (a ``wgpu_tex.techniques``
entry point), made of one Python module and one WGSL file: it shows up in ``render
--help``, renders from ``render``, ``batch``, the viewer and ``--verify``, and no file of
the project is edited for it."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from test_engine import CHECKER_WGSL

pytestmark = pytest.mark.gpu
REPO = Path(__file__).resolve().parents[1]

PLUGIN = '''
"""checker: a 2x2 red and blue checkerboard at the model's uv, unlit (a plugin)."""
from pathlib import Path

import numpy as np

from wgpu_tex.techniques import Option, Technique, TextureSlot


def checker_texture():
    from wgpu_tex.scene.textures import Texture2D
    tex = np.zeros((2, 2, 3), np.uint8)
    tex[0, 0] = tex[1, 1] = (255, 0, 0)
    tex[0, 1] = tex[1, 0] = (0, 0, 255)
    return Texture2D(tex, filter="nearest", wrap="repeat", mipmaps=False, label="checker")


def truth_shade(hits, shape, cam, light, texture, params, obj=None):
    from wgpu_tex.truth.sampling import sample_texture
    corners = shape.triangles[hits.face]
    uv = np.einsum("nk,nkj->nj", hits.bary, obj.mesh.uvs[corners].astype(np.float64))
    return np.clip(sample_texture(texture, uv * params.get("tiles", 4.0)), 0, 1)


TECHNIQUE = Technique(
    name="checker", shader=str(Path(__file__).with_name("wgt_checker.wgsl")),
    attributes=("position", "uv"),
    texture=TextureSlot("2d", "checker", checker_texture, flag="--checker-image",
                        help="an image instead of the checkerboard"),
    lit=False, default_model="crate", options=("tiles",),
    cli_options=(Option("tiles", "checker repeats across the uv square (default 4)",
                        flag="--checker-tiles", type=float),),
    shader_params=lambda p: (float(p.get("tiles", 4.0)), 0.0, 0.0, 0.0),
    summary="a checkerboard at the model's uv (a plugin)", label="checkerboard (plugin)",
    keys=("9",), truth_shade=truth_shade, budget_models=True)
'''


@pytest.fixture
def plugin(tmp_path):
    """The plugin as an installed distribution: its module and shader, and the
    dist-info whose entry point names it."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "wgt_checker.py").write_text(textwrap.dedent(PLUGIN))
    (site / "wgt_checker.wgsl").write_text(CHECKER_WGSL)
    info = site / "wgt_checker-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: wgt-checker\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[wgpu_tex.techniques]\nchecker = wgt_checker:TECHNIQUE\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(REPO)])}
    return site, env


def _run(env, *args, cwd=None):
    res = subprocess.run([sys.executable, "-m", "wgpu_tex", *args], capture_output=True,
                         text=True, env=env, cwd=cwd, timeout=600)
    assert res.returncode == 0, res.stderr
    return res


def _checker_pixels(path) -> tuple[int, int]:
    import imageio.v3 as iio
    img = iio.imread(path)[..., :3].astype(int)
    red = np.all(img == (255, 0, 0), axis=-1).sum()
    blue = np.all(img == (0, 0, 255), axis=-1).sum()
    return int(red), int(blue)


def test_the_technique_is_one_module_and_one_wgsl_file(plugin):
    site, _ = plugin
    files = sorted(p.name for p in site.iterdir() if p.is_file())
    assert files == ["wgt_checker.py", "wgt_checker.wgsl"]
    tracked = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                             cwd=REPO, capture_output=True, text=True).stdout
    assert "wgt_checker" not in tracked


def test_the_plugin_is_in_the_help_and_renders_from_render(plugin, tmp_path):
    _, env = plugin
    help_text = _run(env, "render", "--help").stdout
    assert "checker" in help_text and "--checker-tiles" in help_text
    assert "checker: checker repeats" in help_text
    out = tmp_path / "c.png"
    _run(env, "render", "checker", "-o", str(out), "--size", "48", "--checker-tiles", "2")
    red, blue = _checker_pixels(out)
    assert red > 100 and blue > 100
    # an option the plugin does not take is warned about, naming who takes it
    res = _run(env, "render", "checker", "-o", str(out), "--size", "16", "--radii", "1,0.3")
    assert "--radii has no effect with checker (only torus)" in res.stderr


def test_the_plugin_renders_from_batch_and_verify(plugin, tmp_path):
    _, env = plugin
    _run(env, "batch", "checker", "--views", "2", "-o", str(tmp_path / "b" / "{technique}_{view}.png"),
         "--set", "size=32")
    for k in (0, 1):
        red, blue = _checker_pixels(tmp_path / "b" / f"checker_{k}.png")
        assert red > 20 and blue > 20
    res = _run(env, "render", "checker", "-o", str(tmp_path / "v.png"), "--size", "48",
               "--max-error", "40", "--verify", "--explain")
    assert "measured against the float64 truth" in res.stdout
    assert "within E (chosen)" in res.stdout


VIEW = '''
import numpy as np
from wgpu_tex.apps import cli, window
args = cli.build_parser().parse_args(["view", "--size", "48"])
viewer = window.viewer_for(args)
assert "checkerboard (plugin)" in window.__dict__["Viewer"].key_map(viewer)
assert viewer.state.handle_key("9") == "technique"
obj = viewer.object(viewer.state.technique)
viewer.state.apply(viewer.scene, obj)
img = viewer.renderer.render(viewer.scene)[..., :3].astype(int)
print(viewer.state.technique, int(np.all(img == (255, 0, 0), -1).sum()),
      int(np.all(img == (0, 0, 255), -1).sum()))
'''


def test_the_plugin_is_in_the_viewers_menu_and_draws(plugin):
    _, env = plugin
    res = subprocess.run([sys.executable, "-c", VIEW], capture_output=True, text=True,
                         env=env, timeout=600)
    assert res.returncode == 0, res.stderr
    name, red, blue = res.stdout.split()
    assert name == "checker" and int(red) > 50 and int(blue) > 50
