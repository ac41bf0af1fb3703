"""The engine is generic: a technique defined in this file alone renders; plans for a
window (no readback) and for msaa 1 (no resolve) leave those passes out; a window-style
render into a caller's texture gives the offscreen image; the engine's folders name no
technique and hold every wgpu import."""
import re
from pathlib import Path

import numpy as np
import pytest

from wgpu_tex import make_object, make_scene, techniques
from wgpu_tex.graph import compile_graph
from wgpu_tex.graph.frame import Output, frame_passes
from wgpu_tex.scene.mesh import Mesh
from wgpu_tex.scene.textures import Texture2D
from wgpu_tex.scene.view import frame_view

PACKAGE = Path(__file__).resolve().parents[1] / "wgpu_tex"
ENGINE = ("gpu", "graph")

CHECKER_WGSL = """
@group(1) @binding(0) var<uniform> texp: TexParams;
@group(1) @binding(1) var checker: texture_2d<f32>;
@group(1) @binding(2) var checker_sampler: sampler;

struct VOut { @builtin(position) clip: vec4f, @location(0) uv: vec2f };

@vertex
fn vs_main(@location(0) position: vec3f, @location(1) uv: vec2f) -> VOut {
    var out: VOut;
    out.clip = frame.view_proj * (object.model * vec4f(position, 1.0));
    out.uv = uv;
    return out;
}

@fragment
fn fs_main(in: VOut) -> @location(0) vec4f {
    let tiles = object.params[0].x;
    return vec4f(textureSampleLevel(checker, checker_sampler, in.uv * tiles, 0.0).rgb, 1.0);
}
"""

RED, BLUE = (255, 0, 0), (0, 0, 255)


def checker_texture():
    tex = np.zeros((2, 2, 3), np.uint8)
    tex[0, 0] = tex[1, 1] = RED
    tex[0, 1] = tex[1, 0] = BLUE
    return Texture2D(tex, filter="nearest", wrap="repeat", mipmaps=False, label="checker")


def quad() -> Mesh:
    pos = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    return Mesh(pos, [[0, 1, 2], [0, 2, 3]], uvs=uv, name="quad")


@pytest.fixture
def uv_checker(tmp_path):
    """A fourth technique, declared here: its WGSL beside it, its default texture and its
    one parameter (tiles, packed into Object.params)."""
    shader = tmp_path / "uv_checker.wgsl"
    shader.write_text(CHECKER_WGSL)
    tech = techniques.Technique(
        name="uv_checker", shader=str(shader), attributes=("position", "uv"),
        texture=techniques.TextureSlot("2d", "checker", checker_texture), lit=False,
        default_model="tetrahedron", options=("tiles",),
        shader_params=lambda p: (float(p.get("tiles", 4)), 0.0, 0.0, 0.0))
    techniques.register(tech)
    yield tech
    techniques.unregister(tech.name)


def test_engine_folders_name_no_technique_and_hold_every_wgpu_import():
    named = []
    for folder in ENGINE:
        for path in (PACKAGE / folder).rglob("*.py"):
            for n, line in enumerate(path.read_text().splitlines(), 1):
                if re.search(r"carve|mirror|torus", line, re.I):
                    named.append(f"{path.relative_to(PACKAGE)}:{n}: {line.strip()}")
    assert named == []
    wgpu_imports = []
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] in ENGINE or rel == Path("harness/floor.py"):
            continue
        if re.search(r"^\s*(import wgpu\b|from wgpu\b)", path.read_text(), re.M):
            wgpu_imports.append(str(rel))
    assert wgpu_imports == []


def test_no_layer_above_the_engine_compares_a_technique_name():
    """Outside techniques/ no code compares with a technique's name: the layers (the
    benchmark harness too) ask the registry what a technique does (generates its
    geometry, is lit, samples a 3D texture, takes an option)."""
    from wgpu_tex import techniques
    names = "|".join(techniques.names())
    compare = re.compile(rf"""(==|!=|\bin\b)\s*["']({names})["']|["']({names})["']\s*(==|!=)""")
    found = []
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] == "techniques":
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if compare.search(line) and "wrap" not in line:   # "mirror" is also a wrap mode
                found.append(f"{rel}:{n}: {line.strip()}")
    assert found == []


@pytest.mark.gpu
def test_a_technique_registered_from_a_test_file_renders(renderer, uv_checker):
    obj = make_object("uv_checker", quad(), tiles=4)
    assert obj.params == {"tiles": 4}
    scene = make_scene([obj], size=64, projection="ortho", msaa=1, light=False)
    img = renderer.render(scene)
    plan = renderer.last_plan
    assert "make:checker" in plan.names and "draw:0:uv_checker" in plan.names
    assert renderer.counters["pipelines_created.uv_checker"] == 1
    # the expected colour per pixel centre: the quad's uv there, times the tiles, into
    # the 2x2 checker (texel (0, 0) at the top-left, nearest filtering, repeat)
    cam = frame_view(scene).camera
    vp = cam.view_proj()
    h = w = 64
    ndc_x = (np.arange(w) + 0.5) / w * 2 - 1
    ndc_y = 1 - (np.arange(h) + 0.5) / h * 2
    X, Y = np.meshgrid(ndc_x, ndc_y)
    a = vp[:2, :2]                                   # ortho: affine in the z = 0 plane
    xy = np.linalg.solve(a, np.stack([X.ravel() - vp[0, 3], Y.ravel() - vp[1, 3]]))
    u, v = (xy[0] + 1) / 2, (xy[1] + 1) / 2
    tu, tv = u * 4 * 2, v * 4 * 2                    # texel coordinates of the 2x2 tile
    inside = (u > 0) & (u < 1) & (v > 0) & (v < 1)
    clear = (np.abs(tu - np.round(tu)) > 0.05) & (np.abs(tv - np.round(tv)) > 0.05)
    keep = inside & clear
    assert keep.sum() > 1000
    parity = (np.floor(tu).astype(int) + np.floor(tv).astype(int)) % 2
    want = np.where(parity[:, None] == 0, RED, BLUE)
    got = img.reshape(-1, 4)[:, :3]
    assert np.array_equal(got[keep], want[keep])
    outside = (np.abs(u - 0.5) > 0.55) | (np.abs(v - 0.5) > 0.55)
    assert outside.sum() > 100
    bg = np.round(np.array(scene.background) * 255)
    assert np.abs(got[outside] - bg).max() <= 1


def test_window_plan_has_no_readback_and_msaa_1_no_resolve():
    carve = make_object("carve")
    window, outputs = frame_passes(make_scene([carve], size=32, msaa=4),
                                   Output("bgra8unorm", readback=False))
    plan = compile_graph(window, outputs)
    assert "readback" not in plan.kinds() and plan.kinds()[-1] == "resolve"
    assert [o.name for o in plan.outputs] == ["color"]
    assert plan.outputs[0].format == "bgra8unorm"
    single = compile_graph(*frame_passes(make_scene([carve], size=32, msaa=1)))
    assert "resolve" not in single.kinds() and single.kinds()[-1] == "readback"
    draw = single.find("draw")[0]
    assert {r.name: getattr(r, "samples", None) for r in draw.writes} == {"color": 1, "depth": 1}
    text = single.explain()
    assert "writes color (rgba8unorm 32x32), depth (depth32float 32x32)" in text
    assert "default:marble (3d texture)" in text


def test_empty_scene_compiles_to_a_clear():
    plan = compile_graph(*frame_passes(make_scene([], size=8, msaa=4)))
    assert plan.kinds() == ["clear", "resolve", "readback"]


@pytest.mark.gpu
@pytest.mark.parametrize("msaa", [1, 4])
def test_render_into_a_callers_texture_equals_the_offscreen_image(renderer, msaa):
    import wgpu
    objs = [make_object("carve", rotate=(20, -30, 0)), make_object("torus")]
    objs[1].offset, objs[1].scale = (1.2, 0.0, 0.0), 0.5
    scene = make_scene(objs, size=(48, 40), msaa=msaa)
    want = renderer.render(scene)
    dev = renderer.device
    tex = dev.create_texture(size=(48, 40, 1), format="rgba8unorm",
                             usage=wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.COPY_SRC)
    plan = renderer.render_to(scene, tex.create_view(), "rgba8unorm")
    assert "readback" not in plan.kinds() and ("resolve" in plan.kinds()) == (msaa > 1)
    data = dev.queue.read_texture({"texture": tex, "mip_level": 0, "origin": (0, 0, 0)},
                                  {"offset": 0, "bytes_per_row": 48 * 4, "rows_per_image": 40},
                                  (48, 40, 1))
    got = np.frombuffer(data, np.uint8).reshape(40, 48, 4)
    assert np.array_equal(got, want)
