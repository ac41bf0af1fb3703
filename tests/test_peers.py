"""The peers benchmark (``wgpu-tex bench --peers``) runs and gives well-formed results,
and its moderngl program draws the renderer's scenes: same camera, light, texture and
shading, so the frames agree pixel for pixel up to the two rasterizers (no timing asserted).

Tolerance, measured at 64 and 256 px with msaa 1 (llvmpipe GL against lavapipe Vulkan, the
same Mesa build): torus and mirror agree exactly or to 1 level in under 0.01 % of pixels;
carve has at most 2 of 4096 pixels (0.05 %) off by more than one level, silhouette pixels
whose centre one rasterizer covers and the other does not (up to 9 levels there). The test
allows 0.5 % of pixels beyond one level and a mean under 0.05 level: a wrong camera, light,
texture level or constant moves most of the object's pixels by several levels.
"""
import json

import numpy as np
import pytest

from helpers import need_module

pytestmark = pytest.mark.gpu


def _close(a: np.ndarray, b: np.ndarray):
    d = np.abs(a[..., :3].astype(int) - b[..., :3].astype(int))
    return float((d.max(-1) > 1).mean()), float(d.mean())


@pytest.mark.parametrize("technique", ["torus", "carve", "mirror"])
def test_moderngl_port_draws_the_renderers_frame(renderer, technique):
    need_module("moderngl")
    from wgpu_tex.api import make_object, make_scene
    from wgpu_tex.harness.gl_peer import ModernGLPeer, scene_inputs
    obj = make_object(technique, segments=(32, 64)) if technique == "torus" else make_object(technique)
    obj.rotation = (20.0, 30.0, 0.0)
    scene = make_scene([obj], size=64, msaa=1)
    ours = renderer.render(scene)
    peer = ModernGLPeer(scene_inputs(scene))
    theirs = peer.frame()
    assert theirs.shape == ours.shape
    background = np.all(np.abs(ours[..., :3].astype(int) - [26, 26, 31]) <= 1, -1)
    assert 0.1 < 1 - background.mean() < 0.95           # the object fills part of the frame
    over, mean = _close(theirs, ours)
    assert over <= 0.005 and mean < 0.05, (over, mean)
    # a different light moves the shading: the comparison can fail
    scene2 = make_scene([obj], size=64, msaa=1, light=dict(direction=(-1.0, 0.2, 0.3)))
    if technique != "mirror":                    # the mirror is unlit
        other = ModernGLPeer(scene_inputs(scene2)).frame()
        assert _close(other, ours)[0] > 0.05


def test_bench_peers_writes_results_and_contact_sheet(tmp_path):
    need_module("moderngl")
    from PIL import Image
    from wgpu_tex.apps.cli import main
    js, sheet = tmp_path / "peers.json", tmp_path / "peers.png"
    rc = main(["bench", "--peers", "--peer", "moderngl", "--techniques", "torus", "carve",
               "--sizes", "48", "--msaa", "1", "--frames", "1", "--quick",
               "--json", str(js), "--plot", str(sheet)])
    assert rc in (0, None)
    res = json.loads(js.read_text())
    assert [c["technique"] for c in res["cases"]] == ["torus", "carve"]
    for c in res["cases"]:
        r = c["results"]
        assert r["wgpu_tex"]["median_ms"] > 0 and r["moderngl"]["median_ms"] > 0
        assert r["moderngl"]["vs_ours"] > 0
        assert r["moderngl"]["difference"]["over8"] <= 0.005
    assert res["peers_run"] == ["moderngl"]
    assert [cs["technique"] for cs in res["cold_start"]] == ["torus", "carve"]
    for cs in res["cold_start"]:
        cold = cs["results"]
        for who in ("wgpu_tex", "moderngl"):
            assert cold[who]["cold_s"] > 0 and cold[who]["warm_s"] > 0
            assert cold[who]["peak_rss_mb"] > 20             # a Python process with numpy
    img = np.asarray(Image.open(sheet).convert("RGB"))
    px = 256
    assert img.shape == (2 * (px + 14), 2 * px, 3)            # rows: cases; columns: contenders
    for row in range(2):
        y = row * (px + 14) + 14
        ours, theirs = img[y:y + px, :px], img[y:y + px, px:2 * px]
        assert _close(theirs, ours)[1] < 0.5                  # the same frame, side by side
