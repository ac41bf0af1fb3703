"""Every WGSL file compiles; a broken one fails with a clear error that shows the line."""
import pytest

from wgpu_tex.errors import GPUError
from wgpu_tex.gpu.renderer import Renderer, wgsl_dir

pytestmark = pytest.mark.gpu

SHADERS = sorted(p.name for p in wgsl_dir().glob("*.wgsl") if p.name != "common.wgsl")


def test_there_are_shaders_for_each_technique():
    from wgpu_tex import techniques
    for tech in techniques.registry().values():
        assert tech.shader in SHADERS
        if tech.compute:
            assert tech.compute.shader in SHADERS


@pytest.mark.parametrize("name", SHADERS)
def test_compiles(renderer, name):
    with_common = not name.endswith("_gen.wgsl")
    module = renderer.shader_module(name, with_common)
    assert module is not None


def test_broken_shader_names_file_and_line(gpu, tmp_path, monkeypatch):
    (tmp_path / "common.wgsl").write_text((wgsl_dir() / "common.wgsl").read_text())
    (tmp_path / "broken.wgsl").write_text("fn f() -> f32 {\n    return undefined_name;\n}\n")
    monkeypatch.setattr("wgpu_tex.gpu.shaders.wgsl_dir", lambda: tmp_path)
    r = Renderer(gpu)
    with pytest.raises(GPUError) as info:
        r.shader_module("broken.wgsl", with_common=False)
    msg = str(info.value)
    assert "broken.wgsl" in msg and "undefined_name" in msg and ":2:" in msg
