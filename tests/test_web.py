"""The web export in a real browser: Debian's Chromium, headless, driven by playwright
(no browser download), on SwiftShader's WebGPU.

The exported page of each technique, opened from file://, draws the frame the offscreen
render draws on lavapipe: a mean difference of at most 1 level everywhere, and 99.9 % of
the pixels within 8 levels away from edges (within 1 px of a silhouette or depth jump).
On the edges the two rasterisers differ measurably (see ``EDGES`` below): the full image
meets the 99.9 % bound for mirror, torus and uv, and for carve every pixel over 8 levels
is an edge pixel. The page's uniforms repacked for a turned and zoomed view equal
the Python packing; a turned view's frame matches the render of the model turned so; a
technique registered here (no JavaScript of its own) and a row of objects work; a
browser without WebGPU gets the one-line message; the page asks for nothing from the
network. Without a browser: a scene too big for a page and bad options are refused.
"""
import base64
import json
import os
import re
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import wgpu_tex
from wgpu_tex import techniques
from wgpu_tex.errors import BadInputError

SIZE = 256
ROOT = Path(__file__).resolve().parents[1]
SCREENSHOT_ENV = "WGPU_TEX_WEB_SCREENSHOT"   # a path: the row page's screenshot goes there
CHROMIUM_ARGS = ["--no-sandbox", "--enable-unsafe-webgpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
MEAN_LEVELS, NEAR_LEVELS, NEAR_SHARE = 1.0, 8, 0.999

# SwiftShader against lavapipe on the edges, measured (bench/web_raster.py): both place
# the 4 samples at the standard positions and shade at the pixel centre, with per-sample
# depth, but SwiftShader snaps vertices to 1/16 px where lavapipe keeps 1/256 (a sample
# within 1/32 px of an edge can land on the other side: one sample of four, up to a
# quarter of the edge's contrast). Where a face met an edge-on back face drawn behind it
# (the uv crate's sides, when its seam-split mesh was not found closed), SwiftShader let
# the back face win samples at the silhouette; the crate is now closed by position, its
# back faces culled, and within 2 levels everywhere (test_uv_crate_is_culled_and_matches).
EDGES = {"carve": "subpixel snapping on the silhouettes"}


def _launch():
    """A headless Chromium from the system (in CI a missing one fails, else skips)."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        chromium = None
    if chromium is None:
        why = "the system's chromium and the playwright package (the test extra)"
        if os.environ.get("CI"):
            pytest.fail(f"CI: the real-browser test needs {why}")
        pytest.skip(f"needs {why}")
    pw = sync_playwright().start()
    return pw, pw.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_ARGS)


@pytest.fixture(scope="module")
def browser():
    pw, b = _launch()
    yield b
    b.close()
    pw.stop()


# headless Chromium's GPU process now and then gives a page no adapter (seen once in a
# CI run beside another test run, on a loaded machine): the page then says so, and is
# opened again, at most twice
NO_ADAPTER = "no GPU adapter is available"


def _open(browser, path, init_script: str | None = None, viewport=None, tries: int = 3):
    """The page at ``path`` once it says it is ready ("1") or failed ("error"), and the
    URLs it asked for."""
    for attempt in range(tries):
        page = browser.new_page(viewport=viewport) if viewport else browser.new_page()
        asked = []
        page.on("request", lambda req: asked.append(req.url))
        if init_script:
            page.add_init_script(init_script)
        page.goto(Path(path).resolve().as_uri())
        page.wait_for_function("document.documentElement.dataset.ready !== undefined",
                               timeout=120_000)
        error = page.evaluate("typeof wgpuTex === 'undefined' ? null : wgpuTex.error")
        if attempt + 1 < tries and NO_ADAPTER in str(error):
            page.close()
            continue
        return page, asked


def _frame(page, call: str = "wgpuTex.firstFrame()") -> np.ndarray:
    w, h = page.evaluate("wgpuTex.plan.size")
    data = base64.b64decode(page.evaluate(call))
    return np.frombuffer(data, np.uint8).reshape(h, w, 4)


def _ready(page) -> None:
    state = page.evaluate("[document.documentElement.dataset.ready, wgpuTex.error]")
    assert state == ["1", None], state


def _edges(technique: str, **options) -> np.ndarray:
    """Pixels within 1 px of a silhouette (partial coverage) or of a depth jump of over
    2 % between neighbours, from the native render's coverage and depth."""
    cov = wgpu_tex.render(technique, size=SIZE, msaa=4, outputs=("coverage",),
                          **options)["coverage"]
    depth = wgpu_tex.render(technique, size=SIZE, msaa=1, outputs=("depth",), **options)["depth"]
    z = np.where(np.isfinite(depth), depth, 1e9)
    edge = (cov > 0) & (cov < 1)
    for axis in (0, 1):
        a, b = np.split(z, [1], axis)[1], np.split(z, [z.shape[axis] - 1], axis)[0]
        jump = np.abs(a - b) > 0.02 * np.minimum(np.minimum(a, b), 1e8)
        pad = [(0, 0), (0, 0)]
        pad[axis] = (1, 0)
        edge |= np.pad(jump, pad)
        pad[axis] = (0, 1)
        edge |= np.pad(jump, pad)
    grown = edge.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            grown |= np.roll(np.roll(edge, dy, 0), dx, 1)
    return grown


def _diff(page_img, ref) -> np.ndarray:
    return np.abs(page_img[..., :3].astype(int) - ref[..., :3].astype(int))


@pytest.mark.gpu
@pytest.mark.parametrize("technique", ["carve", "mirror", "torus", "uv"])
def test_page_draws_the_offscreen_frame(browser, gpu, tmp_path, technique):
    path = tmp_path / f"{technique}.html"
    wgpu_tex.export_html(path, technique, size=SIZE, msaa=4)
    page, asked = _open(browser, path)
    _ready(page)
    got = _frame(page)
    ref = wgpu_tex.render(technique, size=SIZE, msaa=4)
    d = _diff(got, ref)
    worst = d.max(-1)
    edges = _edges(technique)
    assert d.mean() <= MEAN_LEVELS, d.mean()
    assert (worst[~edges] <= NEAR_LEVELS).mean() >= NEAR_SHARE
    if technique in EDGES:   # measured: SwiftShader and lavapipe differ on edges (EDGES)
        assert not np.any((worst > NEAR_LEVELS) & ~edges)
    else:
        assert (worst <= NEAR_LEVELS).mean() >= NEAR_SHARE
    assert [u for u in asked if not u.startswith("file://")] == []     # no network
    page.close()


@pytest.mark.gpu
def test_uv_crate_is_culled_and_matches(browser, gpu, tmp_path):
    """The crate, split at its UV seams, is closed by position: the export culls its back
    faces (SwiftShader let edge-on back faces win samples on the silhouette while they
    were drawn), and the page then matches the offscreen render within 2 levels
    everywhere (measured: max 2, mean 0.07, against 99.5 % within 8 while drawn)."""
    path = tmp_path / "uv.html"
    wgpu_tex.export_html(path, "uv", size=SIZE, msaa=4)
    text = path.read_text()
    assert '"cullMode":"back"' in text and '"cullMode":"none"' not in text
    page, _ = _open(browser, path)
    _ready(page)
    d = _diff(_frame(page), wgpu_tex.render("uv", size=SIZE, msaa=4))
    assert d.max() <= 2, d.max()
    page.close()


def _rotation(rx, ry, rz):
    from wgpu_tex.scene.camera import rotation_matrix
    return rotation_matrix(rx, ry, rz)


@pytest.mark.gpu
@pytest.mark.parametrize("camera", [{}, {"projection": "ortho"}, {"camera": {"distance": 4.0}},
                                    {"zoom": 0.5}], ids=["fit", "ortho", "fixed", "far"])
def test_repacked_uniforms_follow_the_layout(browser, gpu, tmp_path, camera):
    """The page's uniforms for a turned and zoomed view, repacked from the layouts the
    export describes, equal the Python packing of that view (the camera fitted, ortho, at
    a fixed distance, zoomed out to where zooming in stops at the bounding sphere);
    unturned, the export's."""
    from wgpu_tex.api import SceneSettings, make_objects
    from wgpu_tex.gpu import uniforms
    from wgpu_tex.scene import geometry
    from wgpu_tex.scene.view import frame_view
    path = tmp_path / "carve.html"
    options = dict(size=SIZE, msaa=4, rotate=(20.0, -30.0, 0.0), **camera)
    wgpu_tex.export_html(path, "carve", **options)
    page, _ = _open(browser, path)
    _ready(page)
    exported = page.evaluate("wgpuTex.uniforms()")
    Q, zoom = _rotation(0.0, 35.0, 10.0), 1.3 if "zoom" not in camera else 40.0
    page.evaluate(f"wgpuTex.setView({json.dumps(Q.tolist())}, {zoom})")
    turned = {u["pass"]: np.frombuffer(base64.b64decode(u["bytes"]), np.float32)
              for u in page.evaluate("wgpuTex.uniforms()")}
    rest = dict(options)
    settings = SceneSettings.pick(rest)
    scene = settings.scene(make_objects("carve", **rest))
    view = frame_view(scene)
    obj, ov = scene.objects[0], view.objects[0]
    prep = geometry.prepared(obj.mesh)
    unit_box = np.array([*prep.box_offset, prep.box_scale], np.float32)
    cam = replace(view.gpu_camera, zoom=view.gpu_camera.zoom * zoom)
    want_frame = np.frombuffer(uniforms.frame_bytes(cam, scene.light), np.float32)
    want_obj = np.frombuffer(uniforms.object_bytes(
        obj, techniques.get("carve"), unit_box, cam, scene.light,
        (Q @ ov.rotation, ov.offset, ov.scale), (prep.lo, prep.hi)), np.float32)
    np.testing.assert_allclose(turned["frame-uniforms"], want_frame, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(turned["draw:0:carve"], want_obj, rtol=1e-5, atol=1e-6)
    assert not np.allclose(turned["draw:0:carve"], np.frombuffer(base64.b64decode(
        exported[-1]["bytes"]), np.float32))
    page.evaluate("wgpuTex.setView([[1, 0, 0], [0, 1, 0], [0, 0, 1]], 1)")
    again = page.evaluate("wgpuTex.uniforms()")
    for a, b in zip(exported, again):
        np.testing.assert_allclose(np.frombuffer(base64.b64decode(a["bytes"]), np.float32),
                                   np.frombuffer(base64.b64decode(b["bytes"]), np.float32),
                                   rtol=1e-6, atol=1e-7)
    page.close()


@pytest.mark.gpu
def test_turned_view_matches_the_turned_render(browser, gpu, tmp_path):
    """The page turned by the trackball's rotation Q draws the model rendered with the
    rotation Q R (the camera frames the bounding sphere: it does not move)."""
    from wgpu_tex.apps.viewer_state import euler_xyz_degrees
    path = tmp_path / "carve.html"
    start = (20.0, -30.0, 0.0)
    wgpu_tex.export_html(path, "carve", size=SIZE, msaa=4, rotate=start)
    page, _ = _open(browser, path)
    _ready(page)
    Q = _rotation(10.0, 40.0, 0.0)
    page.evaluate(f"wgpuTex.setView({json.dumps(Q.tolist())}, 1)")
    got = _frame(page, "wgpuTex.readFrame()")
    turned = euler_xyz_degrees(Q @ _rotation(*start))
    ref = wgpu_tex.render("carve", size=SIZE, msaa=4, rotate=turned)
    d = _diff(got, ref)
    edges = _edges("carve", rotate=turned)
    assert d.mean() <= MEAN_LEVELS
    assert (d.max(-1)[~edges] <= NEAR_LEVELS).mean() >= NEAR_SHARE
    assert _diff(got, _frame(page)).mean() > 5      # it did turn
    page.close()


CHECKER_WGSL = """
@group(1) @binding(0) var<uniform> texp: TexParams;
@group(1) @binding(1) var tex: texture_2d<f32>;
@group(1) @binding(2) var samp: sampler;
struct Out { @builtin(position) clip: vec4f, @location(0) uv: vec2f };
@vertex fn vs_main(@location(0) position: vec3f, @location(1) uv: vec2f) -> Out {
    var o: Out;
    o.clip = frame.view_proj * (object.model * vec4f(position, 1.0));
    o.uv = uv * object.params[0].x;
    return o;
}
@fragment fn fs_main(v: Out) -> @location(0) vec4f {
    return vec4f(textureSample(tex, samp, v.uv).rgb, 1.0);
}
"""


@pytest.fixture
def checker(tmp_path):
    """A technique declared here, with its WGSL beside it: no JavaScript of its own."""
    from wgpu_tex.scene.textures import Texture2D
    shader = tmp_path / "web_checker.wgsl"
    shader.write_text(CHECKER_WGSL)
    ij = np.indices((64, 64)).sum(0) // 8 % 2
    texels = np.where(ij[..., None] == 1, [230, 200, 40, 255], [30, 60, 160, 255]).astype(np.uint8)
    tech = techniques.Technique(
        name="web_checker", shader=str(shader), attributes=("position", "uv"),
        texture=techniques.TextureSlot("2d", "web_checker", lambda: Texture2D(
            texels, wrap="repeat", label="checker")),
        lit=False, default_model="crate", options=("tiles",),
        shader_params=lambda p: (float(p.get("tiles", 3)), 0.0, 0.0, 0.0))
    techniques.register(tech)
    yield tech
    techniques.unregister(tech.name)


@pytest.mark.gpu
def test_a_new_technique_needs_no_javascript(browser, gpu, tmp_path, checker):
    path = tmp_path / "checker.html"
    wgpu_tex.export_html(path, checker.name, size=SIZE, msaa=4, rotate=(25.0, 35.0, 0.0),
                         tiles=2)
    page, _ = _open(browser, path)
    _ready(page)
    ref = wgpu_tex.render(checker.name, size=SIZE, msaa=4, rotate=(25.0, 35.0, 0.0), tiles=2)
    d = _diff(_frame(page), ref)
    assert d.mean() <= MEAN_LEVELS
    assert (d.max(-1) <= NEAR_LEVELS).mean() >= 0.99
    assert len(np.unique(ref[..., :3].reshape(-1, 3), axis=0)) > 50   # not a blank frame
    page.close()


@pytest.mark.gpu
def test_a_row_of_objects(browser, gpu, tmp_path):
    from wgpu_tex.api import layout_row, make_object
    objs = layout_row([make_object("torus"), make_object("mirror")])
    path = tmp_path / "row.html"
    wgpu_tex.export_html(path, objs, size=(2 * SIZE, SIZE), msaa=4)
    page, _ = _open(browser, path)
    _ready(page)
    got = _frame(page)
    assert got.shape == (SIZE, 2 * SIZE, 4)
    from wgpu_tex.gpu.renderer import default_renderer
    ref = default_renderer().render(wgpu_tex.make_scene(objs, size=(2 * SIZE, SIZE), msaa=4))
    d = _diff(got, ref)
    assert d.mean() <= MEAN_LEVELS
    assert (d.max(-1) <= NEAR_LEVELS).mean() >= NEAR_SHARE
    page.close()


@pytest.mark.gpu
def test_the_three_in_a_row(browser, gpu, tmp_path):
    """The documentation's page: carve, mirror and torus side by side (its screenshot,
    with WGPU_TEX_WEB_SCREENSHOT=docs/img/export_html.png, is the one docs/web.md shows)."""
    from wgpu_tex.api import layout_row, make_object
    objs = layout_row([make_object(t) for t in ("carve", "mirror", "torus")])
    path = tmp_path / "row.html"
    wgpu_tex.export_html(path, objs, size=(600, 220), msaa=4)
    page, asked = _open(browser, path, viewport=dict(width=700, height=300))
    _ready(page)
    from wgpu_tex.gpu.renderer import default_renderer
    ref = default_renderer().render(wgpu_tex.make_scene(objs, size=(600, 220), msaa=4))
    d = _diff(_frame(page), ref)
    assert d.mean() <= MEAN_LEVELS
    assert [u for u in asked if not u.startswith("file://")] == []
    if os.environ.get(SCREENSHOT_ENV):
        page.screenshot(path=os.environ[SCREENSHOT_ENV])
    page.close()


@pytest.mark.gpu
def test_without_webgpu_the_page_says_so(browser, gpu, tmp_path):
    path = tmp_path / "torus.html"
    wgpu_tex.export_html(path, "torus", size=64, msaa=1)
    page, _ = _open(browser, path, "Object.defineProperty(Navigator.prototype, 'gpu', "
                                   "{get: () => undefined});")
    assert page.evaluate("document.documentElement.dataset.ready") == "error"
    line = page.inner_text("#wgpu-tex-status")
    assert "WebGPU" in line and "\n" not in line.strip()
    assert page.is_visible("#wgpu-tex-status")
    page.close()


# -- without a browser -------------------------------------------------------------------
@pytest.mark.gpu
def test_a_scene_too_big_for_a_page_is_refused(gpu, tmp_path):
    path = tmp_path / "carve.html"
    with pytest.raises(BadInputError, match=r"would embed 9\.\d MiB .* limit of 2 MiB"):
        wgpu_tex.export_html(path, "carve", size=64, max_mb=2)
    assert not path.exists() and list(tmp_path.iterdir()) == []


def test_bad_options_are_refused(tmp_path):
    with pytest.raises(BadInputError, match="unknown keyword 'sise'"):
        wgpu_tex.export_html(tmp_path / "a.html", "carve", sise=64)
    with pytest.raises(BadInputError, match="output page must end in one of .html"):
        wgpu_tex.export_html(tmp_path / "a.png", "carve")
    with pytest.raises(BadInputError, match="max_mb"):
        wgpu_tex.export_html(tmp_path / "a.html", "carve", max_mb=0)
    assert list(tmp_path.iterdir()) == []


def test_cli_refuses_what_a_page_cannot_show(tmp_path):
    import subprocess
    import sys
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-m", "wgpu_tex", "export-html", "carve", "-o",
                          str(tmp_path / "a.html"), "--depth", str(tmp_path / "d.npy")],
                         capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode != 0
    assert out.stderr.strip().count("\n") == 0 and "--depth" in out.stderr
    assert "Traceback" not in out.stderr and list(tmp_path.iterdir()) == []


def test_the_web_executor_names_no_technique():
    """The page's executor and the export read the plan only: no technique named (a new
    one needs no JavaScript; test_a_new_technique_needs_no_javascript draws one)."""
    files = [ROOT / "wgpu_tex" / "web" / "executor.js", ROOT / "wgpu_tex" / "web" / "page.py",
             ROOT / "wgpu_tex" / "gpu" / "webplan.py", ROOT / "wgpu_tex" / "gpu" / "descriptors.py"]
    from wgpu_tex.techniques import ATTRIBUTE_FORMATS
    names = "|".join(n for n in techniques.names() if n not in ATTRIBUTE_FORMATS)
    for path in files:
        for n, line in enumerate(path.read_text().splitlines(), 1):
            assert not re.search(rf"\b({names})\b", line, re.I), f"{path.name}:{n}: {line}"


@pytest.mark.gpu
def test_drag_turns_wheel_zooms_r_resets(browser, gpu, tmp_path):
    """The pointer and keys drive the page's view: a drag turns the model, the wheel
    zooms, r brings back the exported frame exactly."""
    path = tmp_path / "torus.html"
    wgpu_tex.export_html(path, "torus", size=128, msaa=1)
    page, _ = _open(browser, path)
    _ready(page)
    first = _frame(page)
    box = page.locator("#wgpu-tex-canvas").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 30, y + 10, steps=3)
    page.mouse.up()
    turned = _frame(page, "wgpuTex.readFrame()")
    assert _diff(turned, first).mean() > 2
    page.mouse.wheel(0, -300)
    page.wait_for_timeout(100)
    zoomed = _frame(page, "wgpuTex.readFrame()")
    covered = lambda img: (_diff(img, np.full_like(img, first[0, 0])).max(-1) > 8).mean()  # noqa: E731
    assert covered(zoomed) > covered(turned) * 1.2       # closer: the torus covers more
    page.keyboard.press("r")
    assert np.array_equal(_frame(page, "wgpuTex.readFrame()"), first)
    page.close()


@pytest.mark.gpu
def test_the_page_shows_the_frame_it_read_back(browser, gpu, tmp_path):
    """What is on screen (the canvas's screenshot) is the first frame, pixel for pixel,
    whichever way the page displays it (here: headless, the 2D canvas fallback)."""
    import io
    from PIL import Image
    path = tmp_path / "mirror.html"
    wgpu_tex.export_html(path, "mirror", size=(160, 120), msaa=4)
    page, _ = _open(browser, path)
    _ready(page)
    assert page.evaluate("wgpuTex.display") in ("2d-canvas", "webgpu-canvas")
    shot = np.asarray(Image.open(io.BytesIO(page.locator("#wgpu-tex-canvas").screenshot()))
                      .convert("RGBA"))
    first = _frame(page)
    assert shot.shape == first.shape == (120, 160, 4)
    np.testing.assert_array_equal(shot[..., :3], first[..., :3])
    page.close()
